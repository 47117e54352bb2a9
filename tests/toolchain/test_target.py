"""Processor in the loop: firmware images on emulated Cortex-M cores (sdpgen.target, verify --target)."""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import json
import os
from collections import Counter

import numpy as np
import pytest

import sdpgen
from sdpgen.cli import main
from sdpgen.fixedpoint import FixedTwin
from sdpgen.sim import Plant, closed_loop
from sdpgen.spec import spec_from_mapping, with_real
from sdpgen.target import CORES, TargetController, build_firmware, count_instructions, non_v6m, target_controllers
from sdpgen.target.emulator import Emulator
from sdpgen.verify import HOST_TOLERANCE, target_verification, verify, verify_on_target

from tests.conftest import EXAMPLES, ROOT, require
from tests.helpers.models import b_crossing_model, stable_model


def require_module(name: str):
    """The module ``name`` of the extra sdpgen[target]; in CI its absence is a failure, not a skip."""
    try:
        return importlib.import_module(name)
    except ImportError:
        message = f"{name} not installed (pip install 'sdpgen[target]'; make venv installs it)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)


@pytest.fixture(autouse=True)
def _tools():
    require("arm-none-eabi-gcc")
    require_module("unicorn")
    require_module("elftools")


def test_the_extra_is_installed():
    # the suite's venv installs the target extra: these imports must work (and fail the run in CI if not)
    assert require_module("unicorn").__version__ >= "2"
    assert require_module("elftools")


def _synthetic(name: str, **codegen):
    """A model of no example: two SDPs with a tanh and an atan, delay 2."""
    return spec_from_mapping({
        "name": name,
        "model": {"n": 2, "delay": 2, "a": ["0.2*tanh(y[k-2]) - 0.9", "0.15"], "b": "1.2 + 0.2*atan(u[k-3])"},
        "design": {"poles": [0.3, 0.4, 0.5, 0.2]},
        "codegen": codegen,
        "simulation": {"steps": 90, "reference": [[0, 0.0], [10, 0.8], [50, -0.4]]},
    })


# ---------------------------------------------------------------- counting on a hand-written step

TINY_HEADER = """\
typedef float tiny_real;
typedef struct tiny_state { tiny_real u[1]; unsigned status; } tiny_state;
void tiny_init(tiny_state *s);
void tiny_init_at(tiny_state *s, tiny_real y0, tiny_real u0);
tiny_real tiny_step(tiny_state *s, tiny_real y, tiny_real r);
void tiny_track(tiny_state *s, tiny_real y, tiny_real r, tiny_real u);
unsigned tiny_status(const tiny_state *s);
"""

TINY_COMMON = """\
#include "tiny.h"
void tiny_init(tiny_state *s) { s->u[0] = 0.0f; s->status = 0u; }
void tiny_init_at(tiny_state *s, tiny_real y0, tiny_real u0) { (void)y0; s->u[0] = u0; s->status = 0u; }
void tiny_track(tiny_state *s, tiny_real y, tiny_real r, tiny_real u) { (void)y; (void)r; s->u[0] = u; }
unsigned tiny_status(const tiny_state *s) { return s->status; }
"""

# nine instructions; the ITE's "then" is skipped (r1 == 0), so Unicorn's hook fires for eight
TINY_IT_STEP = """\
__attribute__((naked)) tiny_real tiny_step(tiny_state *s, tiny_real y, tiny_real r)
{
    __asm__ volatile(
        ".syntax unified\\n\\t"
        "movs r1, #0\\n\\t"
        "cmp r1, #0\\n\\t"
        "ite ne\\n\\t"
        "movne r2, #1\\n\\t"
        "moveq r2, #2\\n\\t"
        "itt eq\\n\\t"
        "addeq r2, r2, #1\\n\\t"
        "addeq r2, r2, #1\\n\\t"
        "bx lr\\n\\t");
}
"""

# on ARMv6-M: a MOVW (ARMv7-M) sneaked in by the assembler, which Unicorn's M0 executes anyway
TINY_V7_STEP = """\
__attribute__((naked)) tiny_real tiny_step(tiny_state *s, tiny_real y, tiny_real r)
{
    __asm__ volatile(
        ".syntax unified\\n\\t"
        ".cpu cortex-m3\\n\\t"
        "movw r2, #1000\\n\\t"
        "movs r3, #1\\n\\t"
        "bx lr\\n\\t"
        ".cpu cortex-m0plus\\n\\t");
}
"""


def _tiny(tmp_path, step: str, core: str):
    firmware = build_firmware(TINY_HEADER, TINY_COMMON + step, "tiny", "float", 0, CORES[core], "-Os", tmp_path / core)
    emulator = Emulator(firmware)
    emulator.reset()
    return firmware, emulator


@pytest.mark.parametrize("core", ["cortex-m4f", "cortex-m7"])
def test_a_known_step_counts_its_it_skipped_instruction(tmp_path, core):
    firmware, emulator = _tiny(tmp_path, TINY_IT_STEP, core)
    assert len(firmware.disassembly.it_blocks) == 2
    for _ in range(3):
        _, count = emulator.step([0.0, 0.0])
        assert count.total == 9 and count.it_skipped == 1
        assert count.by_library == (("controller", 9),) and count.by_function == (("tiny_step", 9),)
    # without the IT correction the raw hook count is one short
    executed = emulator.call("pil_step")
    assert sum(count for address, count in executed.items() if firmware.library_of(address) == "controller") == 8
    assert count_instructions(firmware, executed).total == 9


def test_an_armv7m_instruction_on_cortex_m0plus_is_found(tmp_path):
    firmware, emulator = _tiny(tmp_path, TINY_V7_STEP, "cortex-m0plus")
    _, count = emulator.step([0.0, 0.0])
    assert count.total == 3
    assert [mnemonic for _, mnemonic in non_v6m(firmware, emulator.total_executed)] == ["movw"]


def test_attribution_by_library_and_function(tmp_path):
    model = with_real(sdpgen.load_model(EXAMPLES / "paper_example.toml"), "float")
    emulated, _ = target_controllers(model, "cortex-m0plus", "-Os", tmp_path)
    firmware = emulated.firmware
    symbols = firmware.symbols
    assert firmware.library_of(symbols["paper_example_step"][0]) == "controller"
    assert firmware.library_of(symbols["pil_step"][0]) == "driver"
    assert firmware.library_of(symbols["__aeabi_fmul"][0]) == "libgcc"
    assert firmware.library_of(symbols["atanf"][0]) == "libm"
    assert firmware.library_of(symbols["memset"][0]) == "libc"
    trace = closed_loop(emulated, Plant.from_model(model), steps=40)
    assert len(emulated.counts) == len(trace.u) == 40
    for count in emulated.counts:
        libraries = dict(count.by_library)
        assert sum(libraries.values()) == count.total == sum(value for _, value in count.by_function)
        assert libraries["libgcc"] > libraries["controller"] > 0  # every float operation is a call on M0+
        in_libm = {name for name, _ in count.by_function if firmware.library_of(symbols[name][0]) == "libm"}
        assert "atanf" in in_libm and libraries["libm"] == sum(count.function(name) for name in in_libm)
        assert libraries.get("libc", 0) == count.function("memset") == 0  # the step calls no C library routine
    assert non_v6m(firmware, emulated.backend.total_executed) == []


# ---------------------------------------------------------------- the closed loop on the target


CASES = [
    ("cortex-m0plus", lambda: sdpgen.load_model(EXAMPLES / "paper_example_q.toml")),
    ("cortex-m0plus", lambda: with_real(stable_model(), "float")),
    ("cortex-m4f", lambda: _synthetic("synthetic_float", real="float")),
    ("cortex-m4f", lambda: _synthetic("synthetic_fixed", real="fixed")),
    ("cortex-m7", lambda: _synthetic("synthetic_double")),
    ("cortex-m7", lambda: b_crossing_model(real="fixed")),
]


@pytest.mark.parametrize("target, make", CASES, ids=[f"{target}-{index}" for index, (target, _) in enumerate(CASES)])
def test_pil_verify_reports_what_verify_reports(tmp_path, target, make):
    model = make()
    on_target, trace = verify_on_target(model, target, "-Os", tmp_path)
    on_host, host_trace = verify(model, tmp_path / "host")
    assert on_target.target == target and on_target.passed == on_host.passed
    assert on_target.instructions_mean > 0 and on_target.instructions_max >= on_target.instructions_mean
    split = dict(on_target.instructions_by_library)
    assert sum(split.values()) == pytest.approx(on_target.instructions_mean)
    assert on_target.target_problems == ()
    if model.codegen.real == "fixed":
        # bit for bit: the target, the host C and the twin; so the figures are the host verify's exactly
        assert on_target.host_u_difference == 0.0 and on_target.max_u_error == 0.0
        assert np.array_equal(trace.u, host_trace.u) and np.array_equal(trace.status, host_trace.status)
        assert on_target.max_y_error == on_host.max_y_error
        assert "libm" not in split
    else:
        assert on_target.host_u_difference <= HOST_TOLERANCE
        assert on_target.max_y_error == pytest.approx(on_host.max_y_error, rel=1e-3, abs=1e-9)
    if target == "cortex-m0plus":
        assert split["libgcc"] > 0  # soft float, or 64-bit multiply and divide helpers
    else:
        assert split.get("libgcc", 0) < split["controller"]


def test_fixed_target_is_bit_exact_with_the_twin_in_closed_loop(tmp_path):
    model = b_crossing_model(real="fixed")
    emulated, _ = target_controllers(model, "cortex-m0plus", "-O2", tmp_path)
    trace = closed_loop(emulated, Plant.from_model(model))
    twin_trace = closed_loop(FixedTwin(model, emulated.program), Plant.from_model(model))
    assert np.array_equal(trace.u, twin_trace.u) and np.array_equal(trace.status, twin_trace.status)
    assert np.any(trace.status & 4) and np.any(trace.status & 1)  # held gains and the u limit were exercised


def test_a_target_that_differs_from_the_host_fails(tmp_path):
    model = _synthetic("synthetic_compare", real="float")
    verification, trace = verify_on_target(model, "cortex-m4f", "-Os", tmp_path)
    plain = dataclasses.replace(verification, target="", failures=())
    moved = dataclasses.replace(trace, u=trace.u + np.where(np.arange(len(trace.u)) == 30, 1e-3, 0.0))
    judged = target_verification(plain, trace, moved, [], "cortex-m4f", "-Os", ())
    assert not judged.passed and "max |u_target - u_host|" in judged.verdict
    assert [failure.first_sample for failure in judged.failures if failure.bound == "host"] == [30]


@pytest.mark.parametrize("step", [1e-300, 1e-3])
def test_a_diverging_loop_fails_on_the_target_whatever_the_reference_size(tmp_path, step):
    # issue 22, item 4: model b = 1, the plant's b = -0.1; a small step used to PASS on the target too
    model = spec_from_mapping({
        "name": "flip", "model": {"n": 1, "delay": 1, "a": [-0.5], "b": 1}, "design": {"poles": [0.5, 0.5]},
        "plant": {"n": 1, "delay": 1, "a": [-0.5], "b": -0.1},
        "simulation": {"steps": 200, "reference": [[0, 0.0], [10, step]]},
    })
    verification, trace = verify_on_target(model, "cortex-m4f", "-Os", tmp_path)
    assert abs(trace.y[-1]) > 1e3 * step
    assert verification.verdict == "FAIL (diverged at sample 59)" and verification.as_dict()["diverged"] is True


def test_cli_verify_target_shows_progress_on_a_terminal_only(tmp_path, monkeypatch, capsys):
    # issue 22: --target ran for minutes without a word; every stage now shows on a terminal (a fake one here,
    # the delay 0), the builds too, and nothing reaches a stderr that is not one
    from sdpgen.cli import progress

    model = tmp_path / "m.toml"
    text = (EXAMPLES / "paper_example.toml").read_text()
    assert "\nsteps = 200\n" in text
    model.write_text(text.replace("\nsteps = 200\n", "\nsteps = 130\n"))
    assert main(["verify", str(model), "--target", "cortex-m0plus"]) == 0
    assert capsys.readouterr().err == ""
    monkeypatch.setattr(progress, "_is_terminal", lambda stream: True)
    monkeypatch.setattr(progress, "PROGRESS_DELAY", 0.0)
    assert main(["verify", str(model), "--target", "cortex-m0plus", "--json"]) == 0
    captured = capsys.readouterr()
    for line in ("sdpgen: verify: cross-compiling for cortex-m0plus (-Os) and building the host driver",
                 "sdpgen: verify: closed loop on the emulated cortex-m0plus 130/130 samples (100 %)",
                 "sdpgen: verify: closed loop of the host build 130/130 samples (100 %)",
                 "sdpgen: verify: replaying the run on the reference controller"):
        assert line in captured.err, captured.err
    assert captured.err.endswith("\n") and json.loads(captured.out)["steps"] == 130  # the steps the file asks for


def test_cli_verify_target_json_has_the_verify_keys_and_the_counts(tmp_path, capsys):
    model_file = EXAMPLES / "paper_example_float.toml"
    assert main(["verify", str(model_file), "--json"]) == 0
    plain = json.loads(capsys.readouterr().out)
    assert main(["verify", str(model_file), "--target", "cortex-m4f", "--target-opt", "O2", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(plain) <= set(report)
    assert report["target"] == "cortex-m4f" and report["optimization"] == "-O2"
    assert report["instructions_max"] >= report["instructions_mean"] > 0
    assert main(["verify", str(EXAMPLES / "paper_example_q.toml"), "--target", "cortex-m7"]) == 0
    text = capsys.readouterr().out
    assert "target           = cortex-m7 (-Os" in text and "target = host C  : bit for bit" in text
    assert "instructions     =" in text and "C = Python twin  : bit for bit" in text


def test_executed_counter_is_per_call(tmp_path):
    firmware, emulator = _tiny(tmp_path, TINY_IT_STEP, "cortex-m4f")
    first = emulator.call("pil_step")
    second = emulator.call("pil_step")
    assert first == second and isinstance(first, Counter) and first is not second


def test_bench_worst_case_run_goes_through_the_limit_hold_and_fault_branches(tmp_path):
    spec = importlib.util.spec_from_file_location("bench_target", ROOT / "bench" / "target.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    row = bench.measure_row("float", "cortex-m4f", "-Os", tmp_path)
    assert all(row["flags"][name] > 0 for name in ("U_LIMIT", "RATE_LIMIT", "GAINS_HELD", "INPUT_FAULT")), row["flags"]
    assert row["worst_max"] >= row["worst_mean"] > 0 and row["verification"].passed
    lines = bench.report_lines({"rows": {(core, real, opt): row for core in CORES for real in bench.MODELS for opt in ("-Os", "-O2")},
                                "flash": {(real, opt): 1000 for real in bench.MODELS for opt in ("-Os", "-O2")}})
    assert sum(line.startswith("| Cortex-") for line in lines) == 18


@pytest.mark.parametrize("core, model", [
    ("cortex-m0plus", "paper_example_float"), ("cortex-m4f", "paper_example_q"), ("cortex-m7", "higher_order"),
])
def test_counting_by_blocks_gives_the_per_instruction_counts(tmp_path, core, model):
    # the fast block count (every instruction of a translated block, IT-skipped ones included) and the
    # per-instruction count with the IT correction must agree step by step, function by function
    spec = sdpgen.load_model(EXAMPLES / f"{model}.toml")
    emulated, _ = target_controllers(spec, core, "-O2", tmp_path, per_instruction=True)
    by_block = TargetController(spec, Emulator(emulated.firmware, per_instruction=False), emulated.program)
    first = closed_loop(emulated, Plant.from_model(spec), steps=60)
    second = closed_loop(by_block, Plant.from_model(spec), steps=60)
    assert np.array_equal(first.u, second.u)
    for exact, fast in zip(emulated.counts, by_block.counts, strict=True):
        assert (exact.total, exact.by_library, exact.by_function) == (fast.total, fast.by_library, fast.by_function)
        assert fast.it_skipped is None and exact.it_skipped >= 0
    if core != "cortex-m0plus":
        assert sum(count.it_skipped for count in emulated.counts) > 0  # the correction was needed


def test_a_fault_of_the_emulated_core_is_a_build_error(tmp_path):
    step = TINY_IT_STEP.replace('"movs r1, #0\\n\\t"', '"udf #0\\n\\t"')
    assert "udf" in step
    _, emulator = _tiny(tmp_path, step, "cortex-m4f")
    with pytest.raises(sdpgen.BuildError, match=r"pil\.elf: pil_step: the emulated cortex-m4f stopped at 0x[0-9a-f]+ \("):
        emulator.step([0.0, 0.0])
