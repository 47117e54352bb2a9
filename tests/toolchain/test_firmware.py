"""Cortex-M builds and a run on an emulated target (qemu-system-arm, semihosting)."""

from __future__ import annotations

import importlib.util
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import sdpgen
from tests.conftest import EXAMPLES, GENERATED, ROOT, require

FIRMWARE = EXAMPLES / "firmware"


def report_module():
    spec = importlib.util.spec_from_file_location("firmware_report", FIRMWARE / "report.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while the file runs
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def report():
    require("arm-none-eabi-gcc")
    return report_module()


@pytest.mark.parametrize("name, real", [("paper_example", "double"), ("paper_example_float", "float"), ("paper_deadbeat", "double")])
def test_cross_builds_for_every_target(report, name, real, tmp_path):
    for target, (_, reals) in report.TARGETS.items():
        build = report.cross_compile(GENERATED / f"{name}.h", GENERATED / f"{name}.c", target, real, tmp_path / target.split()[0])
        assert build.text > 0
        assert build.data == 0 and build.bss == 0  # no globals
        assert build.state_size >= 8 * (4 if real == "float" else 8)
        assert build.step_stack >= build.worst_frame[1] > 0 or build.worst_frame[0].endswith(("_init", "_status"))
        assert build.libm == (("atanf",) if real == "float" else ("atan",))


def test_report_renders_every_build(report, tmp_path):
    builds = report.build_all(tmp_path, [ROOT / "examples" / "paper_example.toml"])
    text = report.render(builds)
    assert text.count("| paper_example | Cortex-") == sum(len(reals) for _, reals in report.TARGETS.values())
    assert "## Targets (paper example, Cortex-M4F, float)" in text and "sizeof(state)" in text
    assert "## Fixed point on a core without an FPU (Cortex-M0+)" in text
    assert len(re.findall(r"^\| paper_example \| (fixed|float|double) \| \d+ B \| \d+ B \|", text, re.M)) == 3


def test_fixed_point_needs_no_floating_point_on_cortex_m0plus(report, tmp_path):
    target = "Cortex-M0+ (soft float)"
    fixed = report.cross_compile(GENERATED / "paper_example_q.h", GENERATED / "paper_example_q.c", target, "fixed", tmp_path / "fixed")
    float_build = report.cross_compile(GENERATED / "paper_example_float.h", GENERATED / "paper_example_float.c", target, "float", tmp_path / "float")
    assert fixed.libm == () and fixed.data == 0 and fixed.bss == 0
    assert fixed.core_runtime and not any(re.match(r"__aeabi_[fd]", helper) for helper in fixed.core_runtime)
    assert any(re.match(r"__aeabi_f", helper) for helper in float_build.core_runtime)
    entries = int(re.search(r"paper_example_q_table\d+\[(\d+)\]", (GENERATED / "paper_example_q.c").read_text()).group(1))
    assert fixed.rodata == 4 * entries and entries <= 257  # the atan table, at most table_size entries
    assert 0 < fixed.image < float_build.image  # no soft-float library, no atanf


@pytest.mark.parametrize("cpu_flags", [
    ["-mcpu=cortex-m0plus", "-mthumb"],
    ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"],
])
def test_example_control_loop_compiles_for_cortex_m(cpu_flags, tmp_path):
    gcc = require("arm-none-eabi-gcc")
    for source in (FIRMWARE / "main.c", GENERATED / "paper_example_float.c", FIRMWARE / "main_fixed.c", GENERATED / "paper_example_q.c"):
        result = subprocess.run(
            [gcc, *cpu_flags, "-std=c99", "-Os", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Werror",
             f"-I{GENERATED}", "-c", str(source), "-o", str(tmp_path / (source.stem + ".o"))],
            capture_output=True, text=True,
        )
        assert result.returncode == 0, result.stderr


def c_literal(value: float, real: str) -> str:
    if math.isnan(value):
        return "NAN"
    if math.isinf(value):
        return "INFINITY" if value > 0 else "-INFINITY"
    text = repr(float(value))
    return text + ("f" if real == "float" else "")


def write_recording(folder: Path, name: str, real: str, y, r, u) -> None:
    def array(label, values):
        value_type = "double" if real == "fixed" else f"{name}_real"  # fixed point: converted on the target
        return f"static const {value_type} recorded_{label}[{len(values)}] = {{{', '.join(c_literal(v, real) for v in values)}}};\n"

    (folder / "recording.h").write_text(
        "#include <math.h>\n"
        f'#include "{name}.h"\n'
        f"#define MODEL {name}\n"
        f'#define MODEL_HEADER "{name}.h"\n'
        f"#define RECORDED_STEPS {len(y)}\n" + array("y", y) + array("r", r) + array("u", u)
    )


@pytest.mark.parametrize(
    "name, real, machine, cpu_flags, epsilon",
    [
        ("paper_example_float", "float", ["-M", "mps2-an386", "-cpu", "cortex-m4"],
         ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"], 1e-5),
        ("paper_example", "double", ["-M", "mps2-an385", "-cpu", "cortex-m3"], ["-mcpu=cortex-m3", "-mthumb"], 1e-12),
        # integers: the target must agree bit for bit (the conversions are exact on both sides)
        ("paper_example_q", "fixed", ["-M", "mps2-an385", "-cpu", "cortex-m3"], ["-mcpu=cortex-m3", "-mthumb", "-DFIXED_POINT"], 0.0),
    ],
)
def test_emulated_target_replays_the_host_history(name, real, machine, cpu_flags, epsilon, tmp_path):
    gcc = require("arm-none-eabi-gcc")
    qemu = require("qemu-system-arm")
    model = sdpgen.load_model(ROOT / "examples" / f"{name}.toml")
    controller = sdpgen.build(model)
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(model))
    y = trace.y.copy()
    y[[25, 26, 120]] = [math.nan, math.inf, -math.inf]  # sensor faults exercise the fault path too
    if real == "fixed":
        y[[25, 26, 120]] = [0.5, 1e9, -1e9]  # integers have no NaN: out-of-range values saturate instead
    u_host, status_host = controller.replay(y, trace.r, trace.u, with_status=True)
    for suffix in (".h", ".c"):
        (tmp_path / f"{name}{suffix}").write_text((GENERATED / f"{name}{suffix}").read_text())
    write_recording(tmp_path, name, real, y, trace.r, trace.u)
    build = subprocess.run(
        [gcc, *cpu_flags, "-std=c99", "-O2", "--specs=rdimon.specs", "-T", str(FIRMWARE / "qemu" / "mps2.ld"),
         f"-I{tmp_path}", str(FIRMWARE / "qemu" / "startup.c"), str(FIRMWARE / "qemu" / "replay_main.c"),
         str(tmp_path / f"{name}.c"), "-lm", "-o", str(tmp_path / "replay.elf")],
        capture_output=True, text=True,
    )
    assert build.returncode == 0, build.stderr
    result = subprocess.run(
        [qemu, *machine, "-nographic", "-semihosting", "-kernel", str(tmp_path / "replay.elf")],
        capture_output=True, text=True, timeout=120,
    )
    assert result.returncode == 0, result.stderr
    lines = result.stdout.split("\n")
    assert "done" in lines, result.stdout[-500:]
    rows = [line.split() for line in lines if line and line != "done"]
    assert [int(k) for k, _, _ in rows] == list(range(len(y)))
    u_target = np.array([float(u) for _, u, _ in rows])
    scale = max(1.0, float(np.max(np.abs(u_host))))
    assert np.max(np.abs(u_target - u_host)) <= epsilon * scale
    assert [int(s) for _, _, s in rows] == list(status_host)
