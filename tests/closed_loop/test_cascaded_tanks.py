"""The cascaded-tanks example (issue 14, items 3 and 7): the physical simulator and the acceptance harness.

examples/cascaded_tanks/ is not a package; its modules are imported from
their folder. The harness is checked on cases with a known answer (synthetic
arrays; the SDP model as its own plant, where the loop follows the design
exactly) before it judges the hand-made stand-in model on the simulator.
"""

from __future__ import annotations

import math
import sys
import tomllib

import numpy as np
import pytest

import sdpgen
from sdpgen.verify import verify
from tests.conftest import EXAMPLES

TANKS_DIR = EXAMPLES / "cascaded_tanks"
sys.path.insert(0, str(TANKS_DIR))

import acceptance  # noqa: E402
import tanks  # noqa: E402

HAND = TANKS_DIR / "hand_fit.toml"


# ---------------------------------------------------------------- the simulator


def test_stored_constants_reproduce_the_reported_fit_rmse():
    value = tanks.rmse()
    assert value == pytest.approx(tanks.FIT_RMSE, abs=5e-4)
    assert value < 0.5  # "a few tenths of a volt", as the benchmark's physical models


@pytest.mark.slow
def test_fit_constants_regenerates_the_stored_fit():
    """The refit (several least-squares starts, about 20 s) reaches the stored RMSE again."""
    constants, value = tanks.fit_constants()
    assert value == pytest.approx(tanks.FIT_RMSE, abs=0.01)
    assert tanks.rmse(constants) == pytest.approx(value, abs=1e-9)
    assert constants["k2"] == constants["k1"] and 0.0 <= constants["k5"] <= 1.0


def test_integration_step_does_not_matter():
    u, y = tanks.load_record()
    coarse = tanks.simulate(u[:300], substeps=tanks.SUBSTEPS)
    fine = tanks.simulate(u[:300], substeps=4 * tanks.SUBSTEPS)
    assert np.max(np.abs(coarse - fine)) < 0.02


def test_steady_state_and_overflow():
    c = tanks.CONSTANTS
    reach = tanks.reachable_range()
    for level in (1.0, 3.0, 7.0):
        u = tanks.input_for(level)
        assert tanks.steady_state(u)[1] == pytest.approx(level, rel=1e-12)
        y = tanks.simulate(np.full(3000, u), x0=(0.1, 0.1))
        assert y[-1] == pytest.approx(level, abs=1e-3)
    # the pump at full speed fills both tanks to their limits
    y = tanks.simulate(np.full(500, 10.0), x0=(0.1, 0.1))
    assert y[-1] == pytest.approx(c["x2max"], abs=1e-12)
    assert reach["y_max"] == pytest.approx(min(c["x2max"], (c["k2"] / c["k3"]) ** 2 * c["x1max"]))


def test_tank_plant_clamps_u_and_matches_simulate():
    u = np.concatenate([np.full(50, 3.0), np.full(50, -4.0), np.full(50, 25.0)])
    expected = tanks.simulate(np.clip(u, 0.0, 10.0), x0=(0.2, 0.3))
    function = tanks.TankPlant(x0=(0.2, 0.3))
    plant = sdpgen.Plant.from_function(function)
    plant.reset()
    got = []
    for k, value in enumerate(u):
        got.append(plant.measure(k))
        plant.apply(k, value)
    assert np.array_equal(np.array(got), expected)
    assert min(function.u_applied) == 0.0 and max(function.u_applied) == 10.0


def test_tank_plant_noise_is_seeded():
    def run(seed):
        f = tanks.TankPlant(noise=0.05, seed=seed)
        return [f(k, None, [2.0]) for k in range(20)]

    assert run(3) == run(3) != run(4)


# ---------------------------------------------------------------- the harness on known answers


def test_set_points_lie_inside_the_reachable_range():
    check = acceptance.check_set_points()
    assert check["ok"], check
    assert max(acceptance.SET_POINTS) <= check["reachable"]["y_max"] - 2.5


def test_evaluate_on_synthetic_arrays():
    set_points = (3.0, 5.0, 4.0)
    r = acceptance.reference(set_points, 20)
    y = r.copy()
    y[:20] = np.linspace(0.0, 3.0, 20)  # a slow ramp: no overshoot, 0.63 V off at the tail's start
    y[25] = 5.4  # overshoot 0.4 on the way up
    y[45] = 3.7  # undershoot 0.3 on the way down (overshoot in that step's direction)
    y[-1] = 4.2  # ends 0.2 off: not settled at 0.15
    u = np.full(60, 2.0)
    u[40:43] = 10.0
    steps = acceptance.evaluate(y, r, u, set_points, 20, tolerance=0.15, tail=5)
    assert [s.settled for s in steps] == [False, True, False]
    assert steps[0].final_error == pytest.approx(3.0 - y[15]) == pytest.approx(3.0 * 4 / 19)
    assert steps[0].overshoot == 0.0
    assert steps[1].overshoot == pytest.approx(0.4) and steps[1].final_error == 0.0
    assert steps[2].overshoot == pytest.approx(0.3) and steps[2].final_error == pytest.approx(0.2)
    assert steps[2].u_saturated == pytest.approx(3 / 20)


def test_with_limits_adds_only_the_input_limits():
    original = sdpgen.load_model(HAND)
    limited = acceptance.with_limits(HAND)
    assert (limited.codegen.u_min, limited.codegen.u_max) == (0.0, 10.0)
    assert limited.model == original.model and limited.design == original.design
    assert limited.codegen.du_max == original.codegen.du_max and limited.codegen.real == original.codegen.real


def test_harness_on_the_model_as_its_own_plant():
    """Zero mismatch, limits not reached: the loop follows the design, and the harness reports the design's figures."""
    limited = acceptance.with_limits(HAND)
    set_points = (3.0, 5.0, 7.0)
    outcome = acceptance.settles(HAND, set_points=set_points, plant=sdpgen.Plant.from_model(limited))
    trace = outcome.trace
    assert np.all((trace.u > 0.0) & (trace.u < 10.0))
    sdpgen.testing.assert_follows_design(trace, atol=1e-9)
    expected = acceptance.evaluate(trace.y_design, trace.r, trace.u, set_points, acceptance.STEP_SAMPLES)
    for got, want in zip(outcome.steps, expected):
        assert got.final_error == pytest.approx(want.final_error, abs=1e-9)
        assert got.overshoot == pytest.approx(want.overshoot, abs=1e-9)
    # real poles 0.85 (x3): the design's step response is monotone and within 1e-6 of r after 150 samples
    assert outcome.passed and outcome.worst_final_error < 1e-6
    assert all(step.overshoot < 1e-9 for step in outcome.steps)


# ---------------------------------------------------------------- the hand model on the physical simulator


def test_hand_model_settles_on_the_physical_tanks():
    outcome = acceptance.settles(HAND)
    assert [s.set_point for s in outcome.steps] == list(acceptance.SET_POINTS)
    assert len(outcome.trace.y) == len(acceptance.SET_POINTS) * acceptance.STEP_SAMPLES
    assert outcome.trace.y[0] == pytest.approx(acceptance.START[1])
    assert np.all((outcome.trace.u >= 0.0) & (outcome.trace.u <= 10.0))
    assert outcome.passed, outcome.table()
    assert max(step.overshoot for step in outcome.steps) < 0.5, outcome.table()


def test_hand_model_settles_on_the_physical_tanks_with_sensor_noise():
    """Measurement noise of 0.01 V (about the record's 40 dB); the final error includes the noise."""
    outcome = acceptance.settles(HAND, noise=0.01, seed=7)
    assert outcome.passed, outcome.table()
    assert all(math.isfinite(step.final_error) for step in outcome.steps)


@pytest.mark.slow
def test_identified_model_with_its_default_design_settles_on_the_physical_tanks(tmp_path):
    # issue 14, item 3: sdpgen identify with its defaults, then only u_min = 0 and u_max = 10
    # added; the controller from NAME_init must settle within 0.15 V of 150-sample set-point
    # steps on the physical simulator, which is not an SDP model
    log = sdpgen.read_log(TANKS_DIR / "estimation.csv")
    result = sdpgen.identify(log.u, log.y, name="tanks", source=str(TANKS_DIR / "estimation.csv"))
    path = tmp_path / "tanks.toml"
    path.write_text(result.text)
    outcome = acceptance.settles(path)
    assert outcome.passed, outcome.table()
    verification, _ = verify(sdpgen.load_model(path))
    assert verification.passed  # the written file passes sdpgen verify unchanged


@pytest.mark.slow
def test_defaults_on_the_split_meet_the_heldout_target():
    # issue 14, item 5 (our proxy for the held-back test record): identify with its defaults on
    # samples 0 ... 681, the written model file simulated over the last third must stay within
    # 0.45 V RMSE, both from the record's start and from the measured samples just before 682;
    # the overflow at 10.0 V is detected and written as y_max
    from sdpgen.identification.validate import initial_samples, simulate_open_loop
    from sdpgen.spec import spec_from_mapping

    log = sdpgen.read_log(TANKS_DIR / "estimation.csv")
    u, y = log.u, log.y
    cut = 682
    result = sdpgen.identify(u[:cut], y[:cut], name="tanks_split", source="estimation.csv[:682]")
    assert result.limits == (None, 10.0)
    model = spec_from_mapping(tomllib.loads(result.text), source="split.toml")
    assert model.model.y_max == 10.0
    L = initial_samples(model)
    from_start = simulate_open_loop(model, u, y[:L])
    from_measured = simulate_open_loop(model, u[cut - L:], y[cut - L:cut])
    rmse_start = float(np.sqrt(np.mean((from_start[cut:] - y[cut:]) ** 2)))
    rmse_measured = float(np.sqrt(np.mean((from_measured[L:] - y[cut:]) ** 2)))
    assert np.max(from_start) <= 10.0
    assert rmse_start <= 0.45 and rmse_measured <= 0.45, (rmse_start, rmse_measured)
