"""The generated fixed-point C: integer-only step, declared flags and formats, determinism."""

from __future__ import annotations

import re

from sdpgen import load_model
from sdpgen.pipeline import generate

from tests.conftest import EXAMPLES


def test_generated_step_has_no_floating_point_and_one_division():
    source = generate(load_model(EXAMPLES / "paper_example_q.toml")).source
    core = source[: source.index("/* value * scale rounded half away from zero")]
    assert not re.search(r"\b(double|float)\b", core)
    assert "math.h" not in source
    step = core[core.index("paper_example_q_int paper_example_q_step("):]
    step = step[: step.index("\n}\n")]
    assert step.count("_divide(") == 1
    assert "atan" in source and "paper_example_q_lookup(" in core  # the table, not libm


def test_status_flag_is_declared(workdir):
    header = generate(load_model(EXAMPLES / "paper_example_q.toml")).header
    assert "#define PAPER_EXAMPLE_Q_STATUS_SATURATED 32u" in header
    assert "#define PAPER_EXAMPLE_Q_Y_FRAC_BITS" in header and "paper_example_q_u_to_real" in header
    assert re.search(r"atan\(x\) on \[[-0-9.e]+, [-0-9.e]+\]: max error [0-9.e-]+", header)


def test_output_is_deterministic():
    spec = load_model(EXAMPLES / "paper_example_q.toml")
    first, second = generate(spec), generate(spec)
    assert first.source == second.source and first.header == second.header
