"""Divergence judged relative to the run (issue 22, item 4): one rule, ``sdpgen.contract.divergence``.

A loop whose |y - y_d| grows without bound fails whatever the reference's size, in verify (here through
``verify_trace``, the judgement without a compiler), Monte Carlo and ``sdpgen.testing``; a loop that is
stable, or whose error is large but settles (an operating point, clamped output or input, held gains,
a slow design, a perturbed plant not at rest), never counts as diverged. Whether a design diverges is
decided here independently of the rule: by the closed-loop poles of the linear loop, from
``sdpgen.linear.pipcl``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sdpgen.analysis import monte_carlo
from sdpgen.contract import DIVERGENCE_FACTOR, divergence
from sdpgen.linear import pip, pipcl
from sdpgen.sim import Plant, closed_loop, diverged_runs, reference_controller
from sdpgen.spec import spec_from_mapping
from sdpgen.testing import assert_follows_design
from sdpgen.verify import report_text, verify_trace

from tests.helpers.models import B_CROSSING

SIZES = (1e-300, 1e-12, 1e-3, 1.0, 1e6)


def flipped(step, plant_b=-0.1, steps=200):
    """The issue's loop: model b = 1, the plant's b of the opposite sign, a reference step at sample 10."""
    return {
        "name": "flip",
        "model": {"n": 1, "delay": 1, "a": [-0.5], "b": 1},
        "design": {"poles": [0.5, 0.5]},
        "plant": {"n": 1, "delay": 1, "a": [-0.5], "b": plant_b},
        "simulation": {"steps": steps, "reference": [[0, 0.0], [10, step]]},
    }


def matched(step, steps=200):
    """The same loop with the model as plant (Theorem 2 holds)."""
    return {key: value for key, value in flipped(step, steps=steps).items() if key != "plant"}


def run(data):
    spec = spec_from_mapping(data, "m.toml")
    return closed_loop(reference_controller(spec), Plant.from_model(spec))


def judged(data):
    trace = run(data)
    u_reference = reference_controller(trace.spec).replay(trace.y, trace.r, trace.u, signals=trace.signals)
    return verify_trace(trace, u_reference), trace


# ---------------------------------------------------------------- item 4: a diverging loop fails at any reference size


@pytest.mark.parametrize("step", SIZES)
def test_a_sign_reversed_plant_fails_whatever_the_reference_size(step):
    verification, trace = judged(flipped(step))
    error = np.abs(trace.y - trace.y_design) / step
    assert np.all(np.isfinite(trace.y)) and error[199] > 1e3 and error[199] > 8 * error[150]  # it really diverges
    assert report_text(verification).splitlines()[0] == "flip (double, 200 samples): FAIL (diverged at sample 59)"
    data = verification.as_dict()
    assert data["diverged"] is True and data["diverged_at"] == 59 and data["passed"] is False
    (failure,) = [f for f in data["failures"] if f["bound"] == "divergence"]
    assert failure["first_sample"] == 59 and failure["worst_sample"] == 199


def test_the_issues_small_step_names_the_run_scale_it_crossed():
    verification, _ = judged(flipped(0.001))
    (failure,) = verification.failures
    assert failure.limit == pytest.approx(DIVERGENCE_FACTOR * 0.001) and failure.detail == "growing"
    assert "10 x the run's scale, and still growing" in failure.text()
    assert verification.warnings == ()  # a step of 0.001 excites the loop: no excuse, a plain FAIL


def test_testing_fails_a_diverging_trace_whatever_atol():
    trace = run(flipped(0.001))
    with pytest.raises(AssertionError, match="diverged .* first at sample 59"):
        assert_follows_design(trace, atol=math.inf)
    stable = run({**flipped(0.001), "plant": {"n": 1, "delay": 1, "a": [-0.5], "b": 1.5}})
    assert_follows_design(stable, atol=math.inf)  # stable, only off the design: atol decides
    with pytest.raises(AssertionError, match="left the design response"):
        assert_follows_design(stable, atol=1e-9)


def test_testing_fails_a_non_finite_output_whatever_atol():
    trace = run(matched(1.0))
    assert_follows_design(trace, atol=1e-9)
    for value in (math.inf, -math.inf, math.nan):
        y = trace.y.copy()
        y[120] = value
        bad = type(trace)(**{**trace.__dict__, "y": y})
        with pytest.raises(AssertionError, match="not finite, first at sample 120"):
            assert_follows_design(bad, atol=math.inf)


def test_monte_carlo_counts_the_diverging_runs_of_a_small_reference():
    spec = spec_from_mapping(flipped(0.001), "m.toml")
    result = monte_carlo(spec, lambda: reference_controller(spec), runs=8, spread=0.05, seed=3, progress=None)
    assert result.diverged_fraction == 1.0
    model = spec_from_mapping(matched(0.001), "m.toml")
    result = monte_carlo(model, lambda: reference_controller(model), runs=8, spread=0.05, seed=3, progress=None)
    assert result.diverged_fraction == 0.0


def test_one_rule_for_a_run_and_a_batch():
    diverging, settling = run(flipped(1e-6)), run({**flipped(1e-6), "plant": {"n": 1, "delay": 1, "a": [-0.5], "b": 2.0}})
    spec = diverging.spec
    assert diverged_runs(spec, np.vstack([diverging.y, settling.y])).tolist() == [True, False]
    single = divergence(diverging.y, diverging.u, diverging.y_design, diverging.r)
    batch = divergence(np.vstack([diverging.y, settling.y]), np.vstack([diverging.u, settling.u]), diverging.y_design, diverging.r)
    assert np.array_equal(batch.samples[0], single.samples) and single.first() == 59 and not np.any(batch.samples[1])


# ---------------------------------------------------------------- excitation below what y resolves


def test_a_matched_loop_with_a_step_within_the_y_bound_passes_with_a_warning():
    verification, _ = judged(matched(1e-300))
    assert verification.passed and not verification.diverged
    (warning,) = verification.warnings
    assert "moves by at most 1e-300" in warning and "within the y bound" in warning


def test_a_step_below_the_resolution_of_y_at_the_operating_point_warns():
    data = {
        "name": "offset", "model": {"n": 1, "delay": 1, "a": [-0.5], "b": 1}, "design": {"poles": [0.5, 0.5]},
        "operating_point": {"y": 1e6},
        "simulation": {"steps": 60, "reference": [[0, 1e6], [10, 1e6 + 1e-9]]},
    }
    verification, _ = judged(data)
    (warning,) = verification.warnings
    assert "within the numeric resolution of y" in warning, warning
    assert not verification.diverged


def test_a_step_of_a_usable_size_gives_no_warning():
    verification, _ = judged(matched(1e-6))
    assert verification.passed and verification.warnings == ()


# ---------------------------------------------------------------- no false FAIL: large but bounded errors


SINGULAR_LAG = {  # an operating point, a measured signal stepping late, a plant that is not the model
    "name": "singular_lag",
    "model": {"n": 2, "delay": 2, "a": ["-1.3 + 0.2/sqrt(y[k-2])", "0.4 - 0.05*w[k-2]"],
              "b": "0.3 + 0.1*tanh(u[k-3]) + 0.02*w[k-2]", "signals": ["w"]},
    "design": {"poles": [0.5, 0.5, 0.6, 0.6]},
    "operating_point": {"y": 2.0, "w": 1.0},
    "plant": {"n": 2, "delay": 2, "a": ["-1.3 + 0.22/sqrt(y[k-2])", "0.42 - 0.06*w[k-2]"], "b": "0.33 + 0.1*tanh(u[k-3]) + 0.03*w[k-2]"},
}
STABLE = {"n": 1, "delay": 1, "a": ["-0.7 + 0.1*tanh(y[k-1])"], "b": "0.5 + 0.1*atan(u[k-2])"}


def bounded_cases():
    """(label, model file) of loops whose error is large against the reference but does not grow."""
    for delta in (1e-9, 1e-3):
        for w in ([[0, 1.0], [60, 1.5]], [[0, 1.0], [140, 0.5]]):
            yield f"operating point, plant off the model, w steps, delta {delta:g}", {
                **SINGULAR_LAG, "simulation": {"steps": 150, "reference": [[0, 2.0], [10, 2.0 + delta]], "signals": {"w": w}}}
    for step in (1e-6, 1.0):
        base = {"name": "s", "model": STABLE, "design": {"poles": ["0.5+0.3j", "0.5-0.3j"]},
                "simulation": {"steps": 120, "reference": [[0, 0.0], [5, step], [70, -step]]}}
        yield f"output clamped at a fifth of the step {step:g}", {**base, "plant": {**STABLE, "y_max": 0.2 * step, "y_min": -0.2 * step}}
        yield f"input clamped, step {step:g}", {**base, "codegen": {"u_max": 0.3 * step, "u_min": -0.3 * step}}
        yield f"rate limited, step {step:g}", {**base, "codegen": {"du_max": 0.01 * step}}
        yield f"slow design (poles 0.99), plant gain 0.7 x, step {step:g}", {
            **base, "design": {"poles": [0.99, 0.99]}, "simulation": {"steps": 400, "reference": [[0, 0.0], [5, step]]},
            "plant": {**STABLE, "b": "0.35 + 0.07*atan(u[k-2])"}}
    yield "held gains: b crosses zero (b_min), rate and input limits", {
        **B_CROSSING, "simulation": {"steps": 120, "reference": [[0, 0.0], [5, 0.5], [40, -0.3], [80, 0.4]]}}


@pytest.mark.parametrize("label, data", list(bounded_cases()), ids=[label for label, _ in bounded_cases()])
def test_a_large_error_that_does_not_grow_is_not_divergence(label, data):
    verification, trace = judged(data)
    assert np.all(np.isfinite(trace.y))
    assert not verification.diverged, (label, verification.failures)


def test_a_perturbed_plant_not_at_rest_at_the_operating_point_is_not_divergence():
    data = {k: v for k, v in SINGULAR_LAG.items() if k != "plant"}
    data["simulation"] = {"steps": 150, "reference": [[0, 2.0], [10, 2.0 + 1e-9]], "signals": {"w": [[0, 1.0], [60, 1.5]]}}
    spec = spec_from_mapping(data, "m.toml")
    result = monte_carlo(spec, lambda: reference_controller(spec), runs=20, spread=0.05, seed=1, progress=None)
    assert result.diverged_fraction == 0.0
    assert np.max(np.abs(result.y - result.y_design)) > 1e3 * 1e-9  # far beyond the tiny step, and bounded


# ---------------------------------------------------------------- properties over random linear designs


def _poles(draw, count):
    poles = []
    while len(poles) < count:
        if count - len(poles) >= 2 and draw(st.booleans()):
            radius, angle = draw(st.floats(0.0, 0.99)), draw(st.floats(0.01, 3.1))
            pole = complex(radius * math.cos(angle), radius * math.sin(angle))
            poles += [pole, pole.conjugate()]
        else:
            poles.append(draw(st.floats(-0.95, 0.99)))
    return poles


@st.composite
def linear_loops(draw):
    """A linear model, its design, a plant that is the model with another gain (possibly of the other
    sign), and the spectral radius of that closed loop (from sdpgen.linear, not from the rule)."""
    n, delay = draw(st.integers(1, 2)), draw(st.integers(1, 3))
    a = [draw(st.floats(-1.2, 1.2)) for _ in range(n)]
    b = draw(st.sampled_from([-1.0, 1.0])) * draw(st.floats(0.2, 2.0))
    poles = _poles(draw, n + delay)
    factor = draw(st.sampled_from([-1.0, -0.3, 0.3, 0.7, 1.0, 1.5, 2.5, 4.0]))
    lags = [0.0] * (delay - 1)
    gains = pip(a, lags + [b], poles)
    radius = max(abs(np.roots(pipcl(a, lags + [b * factor], gains)[1])))
    data = {
        "name": "lin", "model": {"n": n, "delay": delay, "a": a, "b": b},
        "design": {"poles": [f"{p.real!r}{p.imag:+}j" if isinstance(p, complex) else p for p in poles]},
        "plant": {"n": n, "delay": delay, "a": a, "b": b * factor},
    }
    return data, radius, factor


@settings(max_examples=60, deadline=None)
@given(linear_loops(), st.sampled_from(SIZES))
def test_stable_loops_never_diverge_and_unstable_ones_always_do(loop, size):
    data, radius, factor = loop
    data = {**data, "simulation": {"steps": 200, "reference": [[0, 0.0], [10, size]]}}
    if factor == 1.0:
        data = {k: v for k, v in data.items() if k != "plant"}
    verification, trace = judged(data)
    found = divergence(trace.y, trace.u, trace.y_design, trace.r)
    if radius < 0.98:
        # stable: the relative test never fires (a transient beyond 10 max(1, max|r|) is the absolute test's,
        # as it always was), and with the model as plant the verdict is Theorem 2's and the C's alone
        assert not found.growing, (radius, verification.failures)
        if factor == 1.0:
            assert not verification.diverged
            assert verification.passed == (verification.max_y_error <= verification.y_bound
                                           and verification.max_u_error <= verification.u_bound)
    elif radius > 1.1:  # unstable: |y - y_d| grows without bound, at any reference size
        assert verification.diverged and not verification.passed, (radius, np.abs(trace.y - trace.y_design)[::20])


# ---------------------------------------------------------------- the rule itself, on hand-made runs


def _run(error, steps=200, step=1.0, start=0.0):
    """A reference stepping to start + step at sample 10, a design response equal to it, y = y_d + error."""
    r = np.full(steps, start)
    r[10:] = start + step
    return r + error, np.zeros(steps), r.copy(), r


def test_a_geometric_error_diverges_at_every_scale_and_a_bounded_one_never():
    k = np.arange(200)
    for scale in SIZES:
        growing = scale * 0.01 * 1.05 ** np.maximum(k - 10, 0)  # x 3.4 per 25 samples, 10 x the step at 152
        y, u, y_design, r = _run(growing, step=scale)
        found = divergence(y, u, y_design, r)
        assert found.first() == 152 and bool(found.growing) and found.by_growth() is (scale < 1.0)
        ringing = scale * 1e4 * np.exp(-k / 40.0) * np.sin(k / 3.0)  # up to 10 000 x the step, decaying
        if scale <= 1e-3:  # (beyond that it passes 10 max(1, max|r|): the absolute test's far gone)
            assert not np.any(divergence(*_run(ringing, step=scale)).samples)
        steady = scale * 50 * np.sin(k / 2.0)  # 50 x the step to the end: large, but not growing
        # not divergence by the relative test; past 10 max(1, max|r|) it is, by the absolute one (steps of 1 and more)
        assert bool(divergence(*_run(steady, step=scale)).diverged) is (scale >= 1.0)


def test_the_scale_is_the_excursion_about_the_operating_point_with_a_tolerance_floor():
    from sdpgen.contract import run_scale

    r = np.array([2.0, 2.0, 2.1, 2.1])
    y_design = np.array([2.0, 2.0, 2.0, 2.13])  # overshoot to 0.13
    assert run_scale(r, y_design, start=2.0) == pytest.approx(0.13)
    assert run_scale(np.full(4, 1e6), np.full(4, 1e6), start=1e6, relative_tolerance=1e-9) == pytest.approx(1e-3)


def test_runs_too_short_for_the_growth_windows_get_the_absolute_test_alone():
    for steps, expected in ((31, False), (32, True)):  # windows of floor(N/8) >= 4 samples: N >= 32
        error = 1e-5 * 2.0 ** (np.arange(steps) / 2)  # x 4 per 4 samples, to 0.46: past 10 x the step of 1e-3, below 10
        y, u, y_design, r = _run(error, steps=steps, step=1e-3)
        assert bool(divergence(y, u, y_design, r).diverged) is expected, steps


def test_a_non_finite_value_diverges_there():
    y, u, y_design, r = _run(np.zeros(200), step=1e-3)
    u[150] = math.nan
    found = divergence(y, u, y_design, r)
    assert found.first() == 150 and not found.by_growth() and found.limit() == found.absolute_limit
