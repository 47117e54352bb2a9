"""The generated C on its own: strict toolchains, sanitizers, math-library calls."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import sdpgen
from sdpgen.spec import spec_from_mapping

from tests.conftest import C_SOURCES, EXAMPLES, STRICT_FLAGS, require
from tests.helpers.c_harness import models, run, write
from tests.helpers.models import ATAN2, B_CROSSING, SEVERAL_FUNCTIONS


HARNESS = C_SOURCES / "harness.c"


# The build's strict flags and the warnings this test adds to them.
STRICT = [
    *STRICT_FLAGS, "-Wconversion", "-Wdouble-promotion", "-Wshadow", "-Wstrict-prototypes", "-Wmissing-prototypes", "-Wcast-qual",
]


@pytest.mark.parametrize("compiler", ["gcc", pytest.param("clang", marks=pytest.mark.toolchain)])
@pytest.mark.parametrize("real", ["double", "float", "fixed"])
def test_strict_warning_free(compiler, real, tmp_path):
    cc = require(compiler)
    for model in models():
        source = write(model, tmp_path, real)
        result = run([cc, *STRICT, "-O2", "-c", source.name, "-o", source.with_suffix(".o").name], tmp_path)
        assert result.stderr == ""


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


@pytest.mark.slow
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


FIXED_FUZZ = C_SOURCES / "fixed_fuzz.c"


@pytest.mark.slow
@pytest.mark.parametrize("word", [32, 16])
@pytest.mark.parametrize("model_name", ["paper_example", "b_crosses_zero", "several", "angle", "identified_tables", "short_lag_prediction", "scheduled_fan"])
def test_fixed_point_sanitizers_fuzz_100k_steps(word, model_name, tmp_path):
    """Extreme integer inputs: saturation, never signed overflow or an out-of-range shift (UBSan)."""
    model = {
        "b_crosses_zero": lambda: spec_from_mapping(B_CROSSING),
        "several": lambda: spec_from_mapping(SEVERAL_FUNCTIONS),
        "angle": lambda: spec_from_mapping(ATAN2),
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
