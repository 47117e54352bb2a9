"""Firmware-grade behaviour at the edges, in closed loop, C against the Python twin."""

from __future__ import annotations

import math

import numpy as np
import pytest

import sdpgen
from sdpgen.analysis import equilibrium_input

from tests.conftest import EXAMPLES
from tests.helpers.models import GAINS_HELD, INPUT_FAULT, RATE_LIMIT, U_LIMIT, b_crossing_model, sdpgen_d, stable_model


class ClippedPlant:
    """The limits applied outside the controller: the controller never learns of them."""

    def __init__(self, model, u_max=None, du_max=None):
        self.plant = sdpgen.Plant.from_model(model)
        self.u_max, self.du_max = u_max, du_max

    def reset(self):
        self.plant.reset()
        self.last = 0.0

    def measure(self, k):
        return self.plant.measure(k)

    def apply(self, k, u):
        if self.du_max is not None:
            u = min(max(u, self.last - self.du_max), self.last + self.du_max)
        if self.u_max is not None:
            u = min(u, self.u_max)
        self.last = u
        self.plant.apply(k, u)


def run_both(model, steps=None, reference=None):
    """Closed loop through the C; the twin replayed on that history agrees in u and status."""
    controller = sdpgen.build(model)
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(model), reference=reference, steps=steps)
    u_c, status_c = controller.replay(trace.y, trace.r, trace.u, with_status=True)
    u_py, status_py = sdpgen.reference_controller(model).replay(trace.y, trace.r, trace.u, with_status=True)
    assert np.array_equal(u_c, trace.u)
    assert np.max(np.abs(u_c - u_py)) <= 1e-9 * max(1.0, float(np.max(np.abs(u_c))))
    assert np.array_equal(status_c, status_py)
    return trace, list(status_c)


@pytest.mark.parametrize("limits", [{"du_max": 0.1}, {"du_max": 0.2, "u_max": 1.0}, {"u_max": 0.7}])
def test_limits_inside_the_controller_do_not_wind_up(limits):
    free = stable_model()
    design_overshoot = float(np.max(sdpgen.closed_loop(sdpgen.build(free), sdpgen.Plant.from_model(free)).y_design)) - 1.0
    limited, statuses = run_both(stable_model(**limits))
    outside = sdpgen.closed_loop(sdpgen.build(free), ClippedPlant(free, limits.get("u_max"), limits.get("du_max")))
    inside_overshoot = float(np.max(limited.y)) - 1.0
    outside_overshoot = float(np.max(outside.y)) - 1.0
    assert any(statuses)  # the limits really bound
    assert inside_overshoot <= design_overshoot + 0.02 * 1.0
    assert inside_overshoot < outside_overshoot
    assert limited.y[-1] == pytest.approx(1.0, abs=1e-9)
    # u respects the limits, the rate limit relative to the last applied u
    if "u_max" in limits:
        assert np.max(limited.u) <= limits["u_max"]
    if "du_max" in limits:
        assert np.max(np.abs(np.diff(np.r_[0.0, limited.u]))) <= limits["du_max"] * (1 + 1e-12)


def test_flags_name_the_limit_that_bound():
    _, statuses = run_both(stable_model(du_max=0.05, u_max=0.6))
    assert any(s & RATE_LIMIT for s in statuses) and any(s & U_LIMIT for s in statuses)
    assert statuses[0] == 0  # r = 0 at first: nothing bound


def test_gains_are_held_where_b_crosses_zero():
    model = b_crossing_model()
    trace, statuses = run_both(model)
    b = trace.sdp("b")
    assert np.sum(np.diff(np.sign(b)) != 0) > 0  # b really crosses zero on the trajectory
    held = [k for k, s in enumerate(statuses) if s & GAINS_HELD]
    assert held
    # exactly the samples where the divisor b{chi_{k+1}} = 0.2 + 0.6 sin(u_{k-1}) is below b_min
    b_tau = np.r_[0.2, 0.2 + 0.6 * np.sin(trace.u[:-1])]
    assert held == [k for k in range(len(b_tau)) if abs(b_tau[k]) < 0.05]
    assert np.all(np.isfinite(trace.u)) and trace.y[-1] == pytest.approx(0.4, abs=1e-6)


def test_sensor_faults_with_an_exact_model_do_not_disturb_the_loop():
    model = sdpgen.load_model(EXAMPLES / "paper_example.toml")
    controller = sdpgen.build(model)
    plant = sdpgen.Plant.from_model(model)
    steps = 200
    r = np.zeros(steps)
    r[10:70], r[70:130], r[130:] = 1.0, 2.0, 0.5
    faults = {15: math.nan, 16: math.inf, 17: -math.inf, 40: math.nan, 41: math.nan, 42: math.nan, 43: math.nan, 100: math.inf}
    command_faults = {50: math.nan, 51: math.inf, 150: -math.inf}
    y_true, y_measured, r_sent, u_applied, statuses = [], [], [], [], []
    controller.reset(), plant.reset()
    for k in range(steps):
        y_true.append(plant.measure(k))
        y_measured.append(faults.get(k, y_true[-1]))
        r_sent.append(command_faults.get(k, r[k]))
        u_applied.append(controller.step(y_measured[-1], r_sent[-1]))
        statuses.append(controller.status)
        plant.apply(k, u_applied[-1])
        state = controller._state
        values = list(state.y) + list(state.u) + [v for row in state.sdp for v in row]
        values += list(state.previous.fbar) + list(state.previous.bg) + [state.previous.divisor, state.r]
        assert all(math.isfinite(v) for v in values)
    expected = [INPUT_FAULT if (k in faults or k in command_faults) else 0 for k in range(steps)]
    assert statuses == expected
    # the twin, replayed on the same faulty measurements, agrees
    u_py, status_py = sdpgen.reference_controller(model).replay(y_measured, r_sent, u_applied, with_status=True)
    assert np.max(np.abs(u_py - np.array(u_applied))) < 1e-9 * 5
    assert list(status_py) == expected
    # and the loop never noticed: Theorem 2 to round-off
    from sdpgen.sim import design_response

    y_design = design_response(sdpgen_d(model), 3, r)
    assert np.max(np.abs(np.array(y_true) - y_design)) < 1e-9 * 2.0


def paper_equilibrium(y0):
    return equilibrium_input(sdpgen.load_model(EXAMPLES / "paper_example.toml"), y0)


class PlantAt:
    """The paper's plant, started at rest at (y0, u0) instead of zero history."""

    def __init__(self, model, y0, u0):
        self.model, self.y0, self.u0 = model, y0, u0

    def reset(self):
        self.y, self.u = [], []

    def past(self, series, default, j):
        return series[j] if j >= 0 else default

    def measure(self, k):
        y = lambda lag: self.past(self.y, self.y0, k - lag)  # noqa: E731
        u = lambda lag: self.past(self.u, self.u0, k - lag)  # noqa: E731
        a1, a2, a3 = 0.2 * y(3) - 0.7, 0.3 * y(4) * u(5), -1.2 * y(5) - 0.8
        value = -a1 * y(1) - a2 * y(2) - a3 * y(3) + (0.1 * math.atan(u(4)) + 2.5) * u(3)
        self.y.append(value)
        return value

    def apply(self, k, u):
        self.u.append(u)


def test_init_at_an_equilibrium_is_bumpless():
    model = sdpgen.load_model(EXAMPLES / "paper_example.toml")
    y0 = 1.0
    u0 = paper_equilibrium(y0)
    controller = sdpgen.build(model)
    twin = sdpgen.reference_controller(model)
    plant = PlantAt(model, y0, u0)
    plant.reset()
    controller.init_at(y0, u0)
    twin.init_at(y0, u0)
    assert controller.status == twin.status == 0
    ys, us = [], []
    for k in range(30):
        y = plant.measure(k)
        u = controller.step(y, y0)
        assert u == pytest.approx(twin.step(y, y0), rel=1e-9)
        plant.apply(k, u)
        ys.append(y), us.append(u)
    assert np.max(np.abs(np.array(us) - u0)) < 1e-9
    assert np.max(np.abs(np.array(ys) - y0)) < 1e-9
    # from zero history instead, the same command makes a transient
    controller.reset()
    assert abs(controller.step(y0, y0) - u0) > 1e-3


def test_track_then_step_is_bumpless():
    # Manual mode: the operator holds u; the (stable) plant settles; then automatic.
    model = stable_model()
    controller = sdpgen.build(model)
    twin = sdpgen.reference_controller(model)
    plant = sdpgen.Plant.from_model(model)
    plant.reset(), controller.reset(), twin.reset()
    u_manual = 0.4
    for k in range(80):
        y = plant.measure(k)
        controller.track(y, 0.0, u_manual)
        twin.track(y, 0.0, u_manual)
        assert controller.status == twin.status == 0
        plant.apply(k, u_manual)
    # switch to automatic with the command at the current output: no bump
    y = plant.measure(80)
    u = controller.step(y, y)
    assert u == pytest.approx(twin.step(y, y), rel=1e-9)
    assert abs(u - u_manual) < 1e-9
    # from zero history the same switch would jump
    fresh = sdpgen.build(model)
    fresh.reset()
    assert abs(fresh.step(y, y) - u_manual) > 0.1
    # track records a non-finite applied input as the last one, flagged
    controller.track(y, y, math.nan)
    assert controller.status == INPUT_FAULT and controller._state.u[0] == u
