"""The generated C on its own: strict toolchains, cppcheck, sanitizers, math-library calls."""

from __future__ import annotations

import math
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import sdpgen
from sdpgen.pipeline import generate
from sdpgen.spec import spec_from_mapping, with_real
from tests.conftest import require

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
HARNESS = Path(__file__).resolve().parent / "c" / "harness.c"
STRICT = [
    "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wdouble-promotion", "-Wshadow",
    "-Wstrict-prototypes", "-Wmissing-prototypes", "-Wcast-qual", "-Werror",
]
B_CROSSING = {
    "name": "b_crosses_zero",
    "model": {"n": 1, "delay": 1, "a": ["-0.5"], "b": "0.2 + 0.6*sin(u[k-2])"},
    "design": {"poles": [0.5, 0.4]},
    "codegen": {"b_min": 0.05, "u_min": -3.0, "u_max": 3.0, "du_max": 0.5},
}
SEVERAL_FUNCTIONS = {
    "name": "several",
    "model": {"n": 2, "delay": 2, "a": ["0.1*sin(y[k-2])", "0.1*tanh(u[k-3])"], "b": "1 + 0.1*atan(u[k-3])*exp(-y[k-3]**2)"},
    "design": {"poles": [0.1, 0.2, 0.3, 0.4]},
}


def models():
    yield sdpgen.load_model(EXAMPLES / "paper_example.toml")
    yield sdpgen.load_model(EXAMPLES / "paper_deadbeat.toml")
    yield spec_from_mapping(B_CROSSING)
    yield spec_from_mapping(SEVERAL_FUNCTIONS)
    # lookup tables, predicted outputs and a measured signal
    for name in ("identified_tables", "short_lag_prediction", "scheduled_fan"):
        yield sdpgen.load_model(EXAMPLES / f"{name}.toml")


def write(model, folder: Path, real: str) -> Path:
    sources = generate(with_real(model, real))
    (folder / sources.header_name).write_text(sources.header)
    (folder / sources.source_name).write_text(sources.source)
    return folder / sources.source_name


def run(command, cwd, **kwargs):
    result = subprocess.run(command, cwd=cwd, capture_output=True, text=True, **kwargs)
    assert result.returncode == 0, f"{' '.join(map(str, command))}\n{result.stdout}\n{result.stderr}"
    return result


@pytest.mark.parametrize("compiler", ["gcc", "clang"])
@pytest.mark.parametrize("real", ["double", "float", "fixed"])
def test_strict_warning_free(compiler, real, tmp_path):
    cc = require(compiler)
    for model in models():
        source = write(model, tmp_path, real)
        result = run([cc, *STRICT, "-O2", "-c", source.name, "-o", source.with_suffix(".o").name], tmp_path)
        assert result.stderr == ""


@pytest.mark.parametrize("real", ["double", "float", "fixed"])
def test_cppcheck_clean(real, tmp_path):
    cppcheck = require("cppcheck")
    for model in models():
        source = write(model, tmp_path, real)
        run([cppcheck, "--enable=warning,style,portability", "--error-exitcode=1", "--quiet", "--std=c99",
             "--suppress=missingIncludeSystem", f"-I{tmp_path}", source.name], tmp_path)


def build_harness(model, folder: Path, real: str, flags: list[str], extra_defines: list[str] = ()) -> Path:
    source = write(model, folder, real)
    name = model.name
    binary = folder / f"harness_{name}_{real}"
    run([require("gcc"), "-std=c99", *flags, f"-DMODEL={name}", f'-DMODEL_HEADER="{name}.h"', *extra_defines,
         f"-I{folder}", str(HARNESS), source.name, "-o", binary.name, "-lm"], folder)
    return binary


SANITIZE = ["-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"]


@pytest.mark.parametrize("real", ["double", "float"])
def test_sanitizers_replay_a_recorded_closed_loop(real, tmp_path):
    model = sdpgen.load_model(EXAMPLES / "paper_example.toml")
    controller = sdpgen.build(model, real=real)
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(model))
    y = trace.y.copy()
    y[[20, 21, 90]] = [math.nan, math.inf, -math.inf]  # sensor faults in the recording
    u_expected, status_expected = controller.replay(y, trace.r, trace.u, with_status=True)
    recording = tmp_path / "trace.txt"
    recording.write_text("".join(f"{float(a)!r} {float(b)!r} {float(c)!r}\n" for a, b, c in zip(y, trace.r, trace.u)))
    binary = build_harness(model, tmp_path, real, SANITIZE)
    result = run([str(binary), "replay", str(recording)], tmp_path)
    assert "runtime error" not in result.stderr and "Sanitizer" not in result.stderr
    rows = [line.split() for line in result.stdout.splitlines()]
    u_harness = np.array([float(u) for u, _ in rows])
    epsilon = 1e-12 if real == "double" else 1e-5
    assert np.max(np.abs(u_harness - u_expected)) <= epsilon * max(1.0, float(np.max(np.abs(u_expected))))
    assert [int(s) for _, s in rows] == list(status_expected)


@pytest.mark.parametrize("real", ["double", "float"])
@pytest.mark.parametrize("model_name", ["b_crosses_zero", "paper_example", "several", "identified_tables", "short_lag_prediction"])
def test_sanitizers_fuzz_100k_steps(real, model_name, tmp_path):
    model = {
        "b_crosses_zero": lambda: spec_from_mapping(B_CROSSING),
        "paper_example": lambda: sdpgen.load_model(EXAMPLES / "paper_example.toml"),
        "several": lambda: spec_from_mapping(SEVERAL_FUNCTIONS),
        "identified_tables": lambda: sdpgen.load_model(EXAMPLES / "identified_tables.toml"),
        "short_lag_prediction": lambda: sdpgen.load_model(EXAMPLES / "short_lag_prediction.toml"),
    }[model_name]()
    limits = []
    if model.codegen.u_min is not None:
        limits = [f"-DU_MIN={model.codegen.u_min!r}", f"-DU_MAX={model.codegen.u_max!r}"]
    binary = build_harness(model, tmp_path, real, SANITIZE, limits)
    result = run([str(binary), "fuzz", "100000", "12345"], tmp_path)
    assert "fuzzed 100000 steps" in result.stdout
    assert "runtime error" not in result.stderr and "Sanitizer" not in result.stderr


@pytest.mark.parametrize(
    "model, expected",
    [
        (lambda: sdpgen.load_model(EXAMPLES / "paper_example.toml"), 1.0),  # atan in b only; tau = 3 shifts reuse it
        (lambda: spec_from_mapping(SEVERAL_FUNCTIONS), 4.0),  # sin, tanh, atan, exp: each once, not once per shift
    ],
)
def test_math_library_calls_per_step(model, expected, tmp_path):
    wrapped = ["sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "exp", "log", "sqrt", "cbrt", "atan2", "pow"]
    wrap = "-Wl," + ",".join(f"--wrap={name},--wrap={name}f" for name in wrapped)
    binary = build_harness(model(), tmp_path, "double", ["-O2", wrap], ["-DCOUNT_CALLS"])
    result = run([str(binary), "count", "1000"], tmp_path)
    assert float(result.stdout) == expected


FIXED_FUZZ = Path(__file__).resolve().parent / "c" / "fixed_fuzz.c"


@pytest.mark.parametrize("word", [32, 16])
@pytest.mark.parametrize("model_name", ["paper_example", "b_crosses_zero", "several", "identified_tables", "short_lag_prediction", "scheduled_fan"])
def test_fixed_point_sanitizers_fuzz_100k_steps(word, model_name, tmp_path):
    """Extreme integer inputs: saturation, never signed overflow or an out-of-range shift (UBSan)."""
    model = {
        "b_crosses_zero": lambda: spec_from_mapping(B_CROSSING),
        "several": lambda: spec_from_mapping(SEVERAL_FUNCTIONS),
    }.get(model_name, lambda: sdpgen.load_model(EXAMPLES / f"{model_name}.toml"))()
    model = replace(model, codegen=replace(model.codegen, real="fixed", fixed=replace(model.codegen.fixed, word=word)))
    source = write(model, tmp_path, "fixed")
    signals = "".join(", pick()" for _ in model.model.signals)
    binary = tmp_path / "fixed_fuzz"
    run([require("gcc"), "-std=c99", *SANITIZE, f"-DMODEL={model.name}", f'-DMODEL_HEADER="{model.name}.h"', f"-DWORD={word}",
         f"-DSIGNAL_ARGS={signals}", f"-I{tmp_path}", str(FIXED_FUZZ), source.name, "-o", binary.name], tmp_path)
    result = run([str(binary), "100000", "2024"], tmp_path)
    assert "fuzzed 100000 steps" in result.stdout
    assert "runtime error" not in result.stderr and "Sanitizer" not in result.stderr
    assert int(result.stdout.split()[-1]) & 32  # the extremes did saturate, and said so
