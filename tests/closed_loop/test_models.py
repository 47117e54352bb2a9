"""Identified models in closed loop: lookup tables, predicted outputs for short lags, measured scheduling signals, [plant]."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import sdpgen
from sdpgen.pipeline import generate
from sdpgen.verify import verify
from sdpgen.sim import sdp_series
from sdpgen.spec import spec_from_mapping

from tests.conftest import EXAMPLES
from tests.helpers.models import short_lag_mapping, table_model


@pytest.mark.parametrize("real", ["double", "float"])
def test_table_example_follows_the_design_through_c(real):
    verification, trace = verify(table_model(real))
    assert verification.passed, verification
    # the run leaves the breakpoint ranges: b's table ends at y = 3, a1's starts at y = -2
    assert np.max(trace.y) > 2.0 and np.min(trace.y) < -1.0


def test_c_and_python_tables_agree_to_1e_12():
    model = sdpgen.load_model(EXAMPLES / "identified_tables.toml")
    controller = sdpgen.build(model)
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(model))
    python = sdp_series(model, trace.y, trace.u, shift=model.model.delay)
    controller.reset()
    for k in range(len(trace.y)):
        controller.step(trace.y[k], trace.r[k])
        stored = [row[0] for row in controller._state.sdp]  # each SDP at chi_{k+tau}, computed in C
        assert stored == pytest.approx(list(python[k]), rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("mode", ["design", "model"])
@pytest.mark.parametrize("real", ["double", "float"])
def test_both_modes_give_theorem_2_with_zero_mismatch(mode, real):
    verification, _ = verify(spec_from_mapping(short_lag_mapping(mode, real)))
    assert verification.passed and verification.theorem2, verification


@st.composite
def short_lag_models(draw):
    n = draw(st.integers(1, 3))
    tau = draw(st.integers(2, 4))
    a = []
    for _ in range(n):
        lag = draw(st.integers(1, tau - 1))
        coefficient = round(draw(st.floats(-0.3, 0.3)), 3)
        constant = round(draw(st.floats(-0.5, 0.5)), 3)
        body = draw(st.sampled_from(["tanh(y[k-{L}])", "sin(y[k-{L}])", "y[k-{L}]/(1 + y[k-{L}]**2)"])).format(L=lag)
        a.append(f"{constant} + {coefficient}*{body}")
    b_lag = draw(st.integers(1, tau))
    b = f"{round(draw(st.floats(1.0, 2.0)), 3)} + 0.2*atan(y[k-{b_lag}])"
    # Non-oscillatory designs (real poles in [0, 0.8]): with negative poles and large input
    # swings the "design" mode amplifies round-off beyond the bound (see the test below).
    poles = [round(draw(st.floats(0.0, 0.8)), 3) for _ in range(n + tau)]
    mode = draw(st.sampled_from(["design", "model"]))
    return {
        "name": "short_lag_random",
        "model": {"n": n, "delay": tau, "a": a, "b": b},
        "design": {"poles": poles, "future_outputs": mode},
        "simulation": {"steps": 60, "reference": [[0, 0.0], [5, 1.0], [35, -0.5]]},
    }


@pytest.mark.slow
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mapping=short_lag_models())
def test_random_short_lag_models_meet_the_double_bounds(mapping):
    verification, _ = verify(spec_from_mapping(mapping, "random.toml"))
    assert verification.passed, (mapping, verification)


def test_design_mode_amplifies_round_off_where_model_mode_does_not():
    # Found by the property test with poles down to -0.8: the design response is an open-loop
    # guess of the future outputs, so round-off in y is not corrected by the prediction, and on
    # this oscillatory design with large inputs it grows during the transient before it decays.
    mapping = {
        "name": "round_off",
        "model": {"n": 3, "delay": 2, "a": ["0.0", "0.25*sin(y[k-1])", "0.0"], "b": "1.0 + 0.2*atan(y[k-1])"},
        "design": {"poles": [0.0, 0.0, -0.5, -0.75, -0.75]},
        "simulation": {"steps": 200, "reference": [[0, 0.0], [5, 1.0], [35, -0.5]]},
    }
    results = {}
    for mode in ("design", "model"):
        mapping["design"]["future_outputs"] = mode
        verification, trace = verify(spec_from_mapping(mapping))
        assert verification.max_u_error <= verification.u_bound  # the C matches its twin either way
        results[mode] = np.abs(trace.y - trace.y_design)
    assert np.max(results["model"]) < 1e-12
    assert 1e-9 < np.max(results["design"]) < 1e-5  # beyond the double bound, but bounded
    assert np.max(results["design"][-50:]) < 1e-12  # and it decays again


def test_mismatched_plant_both_modes_still_control():
    plant = {"n": 2, "delay": 3, "a": ["-0.65 + 0.2*tanh(y[k-1])", "0.1*y[k-2]*sin(u[k-4])"], "b": "1.1 + 0.2*sin(y[k-1])"}
    errors = {}
    for mode in ("design", "model"):
        verification, trace = verify(spec_from_mapping(short_lag_mapping(mode, plant=plant)))
        assert not verification.theorem2
        assert verification.passed  # C and twin agree; the deviation is only reported
        assert verification.max_y_error > 1e-3  # the mismatch shows
        assert abs(trace.y[-1] - trace.r[-1]) < 1e-3  # integral action still reaches the set point
        errors[mode] = float(np.sqrt(np.mean((trace.y - trace.y_design) ** 2)))
    # On this example (README): the model prediction tracks the design response a little better.
    assert errors["model"] < errors["design"]


# ---------------------------------------------------------------- measured scheduling signals


def test_signal_example_through_c_and_the_api():
    model = sdpgen.load_model(EXAMPLES / "scheduled_fan.toml")
    verification, trace = verify(model)
    assert verification.passed, verification
    assert set(trace.signals) == {"w"} and trace.signals["w"][60] == 2.0
    header = generate(model).header
    assert "scheduled_fan_real scheduled_fan_step(scheduled_fan_state *s, scheduled_fan_real y, scheduled_fan_real r, scheduled_fan_real w);" in header
    assert "void scheduled_fan_track(scheduled_fan_state *s, scheduled_fan_real y, scheduled_fan_real r, scheduled_fan_real w, scheduled_fan_real u_applied);" in header
    controller = sdpgen.build(model)
    with pytest.raises(TypeError, match=r"scheduled_fan.step\(\) takes y, r, w \(signals w\), got 2 values"):
        controller.step(0.0, 1.0)
    # the signal changes the gain: the same y, r with another w gives another u
    controller.reset()
    first = controller.step(0.2, 1.0, 0.0)
    controller.reset()
    assert controller.step(0.2, 1.0, 2.0) != first


def test_signal_replay_and_track_agree_between_c_and_twin():
    model = sdpgen.load_model(EXAMPLES / "scheduled_fan.toml")
    controller = sdpgen.build(model)
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(model))
    u_c = controller.replay(trace.y, trace.r, trace.u, signals=trace.signals)
    u_py = sdpgen.reference_controller(model).replay(trace.y, trace.r, trace.u, signals=trace.signals)
    assert np.array_equal(u_c, trace.u) and np.max(np.abs(u_c - u_py)) < 1e-12
    twin = sdpgen.reference_controller(model)
    controller.init_at(1.0, 0.5, 2.0)
    twin.init_at(1.0, 0.5, 2.0)
    controller.track(1.0, 1.0, 0.5, 2.0)
    twin.track(1.0, 1.0, 0.5, 2.0)
    assert controller.step(1.0, 1.0, 2.0) == pytest.approx(twin.step(1.0, 1.0, 2.0), rel=1e-12)
