"""Firmware-grade behaviour at the edges, step by step: limits, held gains, faults, status, init_at; C against the Python twin."""

from __future__ import annotations

import math

import pytest

import sdpgen
from sdpgen.spec import spec_from_mapping

from tests.conftest import EXAMPLES
from tests.helpers.models import GAINS_HELD, INPUT_FAULT, NUMERIC_FAULT, RATE_LIMIT, U_LIMIT, b_crossing_model, sdpgen_d, stable_model


def test_magnitude_limit_wins_over_the_rate_limit():
    model = stable_model(du_max=0.5, u_max=0.3)
    controller = sdpgen.build(model)
    controller.reset()
    u = controller.step(0.0, 1.0)  # wants a jump, rate allows 0.5, magnitude 0.3
    assert u == 0.3 and controller.status == U_LIMIT | RATE_LIMIT


def test_held_step_uses_the_previous_gains_and_divisor():
    # A held step equals the position form (5) with the previous gains applied to the current state.
    model = b_crossing_model()
    controller = sdpgen.build(model)
    controller.reset()
    for y, r in [(0.0, 0.5), (0.1, 0.5), (0.2, 0.5)]:
        controller.step(y, r)
    state = controller._state
    before = {"fbar": list(state.previous.fbar), "y": list(state.y), "u": list(state.u)}
    divisor_before = float(state.previous.divisor)
    # force |b| < b_min: b_tau = 0.2 + 0.6 sin(u_{k-1}), so set u_{k-1} with sin(u) = -1/3
    u_prev = math.asin(-1.0 / 3.0)
    state.u[0] = u_prev
    y, r = 0.25, 0.5
    u = controller.step(y, r)
    assert controller.status & GAINS_HELD
    f0 = before["fbar"][0]
    expected = (divisor_before * u_prev - f0 * (y - before["y"][0]) + (1 + sum(sdpgen_d(model))) * (r - y)) / divisor_before
    assert u == pytest.approx(expected, rel=1e-12)
    assert float(state.previous.divisor) == divisor_before and float(state.previous.fbar[0]) == f0


def test_numeric_fault_returns_the_last_input_and_keeps_the_state_finite():
    model = spec_from_mapping(
        {
            "name": "log_model",
            "model": {"n": 1, "delay": 1, "a": ["-0.5 + 0.1*log(1 + y[k-1])"], "b": 1.0},
            "design": {"poles": [0.2, 0.2]},
        }
    )
    controller = sdpgen.build(model)
    twin = sdpgen.reference_controller(model)
    for ctl in (controller, twin):
        ctl.reset()
        first = ctl.step(0.5, 1.0)
        assert ctl.status == 0
        u = ctl.step(-3.0, 1.0)  # log(1 + y) of a negative number: NaN gains
        assert u == first and ctl.status & NUMERIC_FAULT
        assert math.isfinite(ctl.step(0.4, 1.0)) and ctl.status == 0  # and it runs on
    state = controller._state
    assert all(math.isfinite(v) for v in [*state.sdp[0], *state.previous.fbar, *state.y, *state.u, state.previous.divisor])


def test_status_is_not_sticky_and_init_clears_it():
    model = sdpgen.load_model(EXAMPLES / "paper_example.toml")
    controller = sdpgen.build(model)
    controller.reset()
    controller.step(math.nan, 1.0)
    assert controller.status == INPUT_FAULT
    controller.step(0.0, 1.0)
    assert controller.status == 0
    controller.step(math.nan, math.nan)
    controller.reset()
    assert controller.status == 0


def test_init_at_with_non_finite_arguments_falls_back_to_zero_history():
    model = sdpgen.load_model(EXAMPLES / "paper_example.toml")
    for ctl in (sdpgen.build(model), sdpgen.reference_controller(model)):
        ctl.init_at(math.nan, 0.0)
        assert ctl.status == INPUT_FAULT
        zero = sdpgen.build(model)
        zero.reset()
        assert ctl.step(0.1, 1.0) == pytest.approx(zero.step(0.1, 1.0), rel=1e-12)
