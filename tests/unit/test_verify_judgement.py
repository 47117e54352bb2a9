"""verify's judgement without a compiler: the reference controller in closed loop, judged by verify_trace.

Divergence (item 9 of "Hardening"), the excitation warnings (item 10), and
why a run fails: the bound, its first and worst sample, the status flags then
and their counts over the run (item 11).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sdpgen.contract import DIVERGENCE_FACTOR, GAINS_HELD, U_LIMIT
from sdpgen.sim import Plant, closed_loop, diverged_runs, reference_controller
from sdpgen.spec import spec_from_mapping
from sdpgen.verify import report_text, verify_trace

MODEL = {"n": 1, "delay": 1, "a": ["-0.7 + 0.1*tanh(y[k-1])"], "b": "0.5 + 0.1*atan(u[k-2])"}


def mapping(steps=80, reference=((0, 0.0), (5, 1.0)), plant=None, codegen=None):
    data = {
        "name": "stable",
        "model": dict(MODEL),
        "design": {"poles": ["0.5+0.3j", "0.5-0.3j"]},
        "simulation": {"steps": steps, "reference": [list(pair) for pair in reference]},
    }
    if plant is not None:
        data["plant"] = plant
    if codegen is not None:
        data["codegen"] = codegen
    return data


def judged(data):
    spec = spec_from_mapping(data, "m.toml")
    controller = reference_controller(spec)
    trace = closed_loop(controller, Plant.from_model(spec))
    u_reference = reference_controller(spec).replay(trace.y, trace.r, trace.u, signals=trace.signals)
    return verify_trace(trace, u_reference), trace


FLIPPED = dict(MODEL, b="-0.5 - 0.1*atan(u[k-2])")  # the plant's gain of the opposite sign


# ---------------------------------------------------------------- item 9: divergence


def test_a_diverging_loop_with_a_mismatched_plant_fails():
    verification, trace = judged(mapping(steps=120, plant=FLIPPED))
    assert np.all(np.isfinite(trace.y)) and np.min(trace.y) < -1e30  # finite, but far gone
    assert not verification.theorem2
    assert verification.diverged and not verification.passed
    limit = DIVERGENCE_FACTOR * 1.0
    first = int(np.argmax(np.abs(trace.y - trace.y_design) > limit))
    assert verification.diverged_at == first
    assert report_text(verification).splitlines()[0] == f"stable (double, 120 samples): FAIL (diverged at sample {first})"
    data = verification.as_dict()
    assert data["diverged"] is True and data["passed"] is False
    (failure,) = [f for f in data["failures"] if f["bound"] == "divergence"]
    assert failure["first_sample"] == first and failure["limit"] == pytest.approx(limit)


def test_a_matched_loop_does_not_diverge():
    verification, _ = judged(mapping())
    assert verification.passed and not verification.diverged and verification.diverged_at is None
    assert verification.as_dict()["diverged"] is False and verification.as_dict()["failures"] == []


def test_one_divergence_rule_per_sample_and_per_run():
    from sdpgen.sim import diverged_samples

    y_design = np.array([0.0, 0.5, 1.0, 1.0])
    r = np.array([0.0, 1.0, 1.0, 1.0])
    u = np.zeros(4)
    y = np.array([0.0, 0.5, 11.5, 1.0])  # |y - y_d| = 10.5 > 10 max(1, max|r|) at sample 2
    assert diverged_samples(y, u, y_design, r).tolist() == [False, False, True, False]
    u_bad = np.array([0.0, math.nan, 0.0, 0.0])  # a non-finite u diverges too
    assert diverged_samples(y_design, u_bad, y_design, r).tolist() == [False, True, False, False]
    assert diverged_samples(y_design, u, y_design, r).tolist() == [False] * 4
    spec = spec_from_mapping(mapping(steps=120, plant=FLIPPED), "m.toml")
    _, trace = judged(mapping(steps=120, plant=FLIPPED))
    runs = np.vstack([trace.y, trace.y_design])
    assert diverged_runs(spec, runs).tolist() == [True, False]


# ---------------------------------------------------------------- item 10: excitation


@pytest.mark.parametrize("steps", [1, 5])
def test_a_run_before_the_reference_moves_warns(steps):
    verification, _ = judged(mapping(steps=steps))
    assert verification.passed  # the verdict is the verdict; the warning says it means little
    assert any("never changes" in warning for warning in verification.warnings), verification.warnings
    assert verification.as_dict()["warnings"] == list(verification.warnings)


def test_a_run_that_ends_before_the_design_settles_warns():
    verification, _ = judged(mapping(steps=8))  # the step at 5, the design takes longer than 3 samples
    assert verification.passed
    assert any("settled" in warning and "2 %" in warning for warning in verification.warnings), verification.warnings


def test_a_step_at_sample_0_excites():
    verification, _ = judged(mapping(steps=60, reference=((0, 1.0),)))
    assert verification.warnings == ()


def test_a_settled_run_has_no_warnings():
    verification, _ = judged(mapping())
    assert verification.warnings == () and verification.as_dict()["warnings"] == []


# ---------------------------------------------------------------- item 11: why it fails


def test_the_trace_records_every_samples_status():
    spec = spec_from_mapping(mapping(codegen={"u_max": 0.3}), "m.toml")
    controller = reference_controller(spec)
    trace = closed_loop(controller, Plant.from_model(spec))
    _, flags = reference_controller(spec).replay(trace.y, trace.r, trace.u, with_status=True)
    assert trace.status.dtype.kind == "i" and trace.status.shape == trace.y.shape
    assert np.array_equal(trace.status, flags) and np.any(trace.status & U_LIMIT)


def test_a_loop_stuck_at_u_max_says_which_bound_when_and_that_u_was_limited():
    verification, trace = judged(mapping(codegen={"u_max": 0.3}))
    assert not verification.passed and not verification.diverged
    text = report_text(verification)
    assert text.splitlines()[0] == "stable (double, 80 samples): FAIL (out of tolerance: max |y - y_d|)"
    error = np.abs(trace.y - trace.y_design)
    first, worst = int(np.argmax(error > verification.y_bound)), int(np.argmax(error))
    data = verification.as_dict()
    (failure,) = data["failures"]
    assert failure["bound"] == "y" and failure["first_sample"] == first and failure["worst_sample"] == worst
    assert failure["value"] == pytest.approx(verification.max_y_error) and failure["limit"] == verification.y_bound
    assert "U_LIMIT" in failure["flags_at_worst"]
    assert failure["flags_at_first"] == [name for name in ("U_LIMIT",) if trace.status[first] & U_LIMIT]
    count = int(np.sum((trace.status & U_LIMIT) != 0))
    assert count > 0 and data["flag_counts"]["U_LIMIT"] == count and data["flag_counts"]["GAINS_HELD"] == 0
    assert set(data["flag_counts"]) == {"U_LIMIT", "RATE_LIMIT", "GAINS_HELD", "INPUT_FAULT", "NUMERIC_FAULT"}
    assert f"first at sample {first}" in text and f"worst at sample {worst}" in text
    assert f"U_LIMIT {count} samples, RATE_LIMIT 0, GAINS_HELD 0" in text
    assert "max |y - y_d|    = " in text and "max |u_C - u_Py| = " in text  # the figures stay


def test_a_pass_counts_the_flags_too():
    verification, _ = judged(mapping())
    text = report_text(verification)
    assert text.splitlines()[0] == "stable (double, 80 samples): PASS"
    assert "U_LIMIT 0 samples" in text
    assert verification.as_dict()["flag_counts"]["U_LIMIT"] == 0
    assert GAINS_HELD == 4
