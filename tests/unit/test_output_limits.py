"""The model's output limits (y_min, y_max): the model file, the model as a plant, the free run,
and the detection of an output saturation in a record (issue 14)."""

from __future__ import annotations

import re
import tomllib

import numpy as np
import pytest

from sdpgen import Plant, SpecError
from sdpgen.identification.data import Log
from sdpgen.identification.identify import output_limits
from sdpgen.identification.model_file import reference_profile
from sdpgen.identification.structure import Structure
from sdpgen.identification.tables import TableSdp, free_run
from sdpgen.identification.validate import predict_one_step, simulate_open_loop
from sdpgen.spec import model_file_text, spec_from_mapping

BASE = """
name = "lim"
[model]
n = 1
delay = 1
a = [-0.9]
b = 1.0
{model}
[design]
poles = [0.5, 0.5]
[simulation]
steps = 40
reference = [[0, 0.0], [5, 1.0]]
{extra}
"""


def spec(model: str = "", extra: str = ""):
    return spec_from_mapping(tomllib.loads(BASE.format(model=model, extra=extra)), source="lim.toml")


# ---------------------------------------------------------------- the model file


def test_limits_are_read_and_round_trip():
    loaded = spec("y_min = -1.5\ny_max = 2")
    assert (loaded.model.y_min, loaded.model.y_max) == (-1.5, 2.0)
    assert isinstance(loaded.model.y_max, float)
    again = spec_from_mapping(tomllib.loads(model_file_text(loaded)), source="again.toml")
    assert (again.model.y_min, again.model.y_max) == (-1.5, 2.0)
    assert spec().model.y_min is None and spec().model.y_max is None


def test_plant_limits_are_read_and_written():
    loaded = spec(extra="[plant]\nn = 1\ndelay = 1\na = [-0.8]\nb = 1.0\ny_max = 3.0")
    assert loaded.plant.y_max == 3.0 and loaded.plant.y_min is None and loaded.model.y_max is None
    again = spec_from_mapping(tomllib.loads(model_file_text(loaded)), source="again.toml")
    assert again.plant.y_max == 3.0


@pytest.mark.parametrize("model, field, reason", [
    ("y_max = inf", "model.y_max", r"expected a finite number.*got float inf\)"),
    ("y_min = nan", "model.y_min", r"expected a finite number.*got float nan\)"),
    ('y_max = "10"', "model.y_max", r"expected a finite number"),
    ("y_max = true", "model.y_max", r"expected a finite number"),
    ("y_min = 2.0\ny_max = 2.0", "model.y_max", r"out of order \(expected y_max > y_min = 2.0, got 2.0\)"),
    ("y_min = 3\ny_max = 1", "model.y_max", r"out of order \(expected y_max > y_min = 3, got 1\)"),
    ("y_limit = 1", "model.y_limit", r"unknown"),
])
def test_limit_errors(model, field, reason):
    with pytest.raises(SpecError, match="^" + re.escape(f"lim.toml: {field}: ") + ".*" + reason) as info:
        spec(model)
    assert "\n" not in str(info.value)


def test_plant_limit_errors():
    with pytest.raises(SpecError, match=r"^lim\.toml: plant\.y_max: .*expected a finite number"):
        spec(extra="[plant]\nn = 1\ndelay = 1\na = [-0.8]\nb = 1.0\ny_max = -inf")


def test_operating_point_outside_the_limits_is_an_error():
    with pytest.raises(SpecError, match=r"^lim\.toml: operating_point\.y: outside the model's output limits .*got 5\.0\)"):
        spec("y_max = 4.0", "[operating_point]\ny = 5.0\nu = 0.5")
    assert spec("y_max = 6.0", "[operating_point]\ny = 5.0\nu = 0.5").operating_point.y == 5.0


# ---------------------------------------------------------------- simulated as a plant


def run_plant(plant, u):
    plant.reset()
    ys = []
    for k, value in enumerate(u):
        ys.append(plant.measure(k))
        plant.apply(k, value)
    return np.array(ys)


def test_model_plant_is_clamped_and_unlimited_otherwise():
    u = np.ones(60)  # y -> 10 without limits (a = -0.9, b = 1)
    free = run_plant(Plant.from_model(spec()), u)
    assert free.max() > 9.0
    limited = run_plant(Plant.from_model(spec("y_min = -0.5\ny_max = 4.0")), u)
    assert limited.max() == 4.0 and np.all(limited <= 4.0)
    first = int(np.argmax(free > 4.0))
    np.testing.assert_array_equal(limited[:first], free[:first])  # the same until the limit
    low = run_plant(Plant.from_model(spec("y_min = -0.5")), -u)
    assert low.min() == -0.5


def test_plant_section_limits_are_the_plants():
    loaded = spec("y_max = 100.0", "[plant]\nn = 1\ndelay = 1\na = [-0.9]\nb = 1.0\ny_max = 2.0")
    assert run_plant(Plant.from_model(loaded), np.ones(50)).max() == 2.0


def test_batched_plants_are_clamped():
    from sdpgen.sim import perturbed_closed_loops

    class Constant:
        def reset(self):
            pass

        def step(self, y, r, *signals):
            return 1.0

    y, _ = perturbed_closed_loops(spec("y_max = 3.0"), [Constant() for _ in range(4)], spread=0.05)
    assert np.max(y) == 3.0
    y, _ = perturbed_closed_loops(spec(), [Constant() for _ in range(4)], spread=0.05)
    assert np.max(y) > 3.0


def test_simulate_open_loop_and_prediction_are_clamped():
    u = np.ones(50)
    free = simulate_open_loop(spec(), u, [0.0])
    limited = simulate_open_loop(spec("y_max = 4.0"), u, [0.0])
    assert free.max() > 9.0 and limited.max() == 4.0
    measured = np.full(50, 6.0)
    predicted = predict_one_step(spec("y_max = 4.0"), u, measured)
    assert np.nanmax(predicted) == 4.0
    assert np.nanmax(predict_one_step(spec(), u, measured)) > 6.0


def test_free_run_limits():
    structure = Structure(1, 1, (None, None))
    sdps = [TableSdp("a1", None, None, np.array([-0.9])), TableSdp("b", None, None, np.array([1.0]))]
    u = np.ones(60)
    y = np.linspace(0.0, 9.0, 60)
    log = Log("<test>", u, y)  # a constant input: not a record log_from_arrays accepts
    free = free_run(structure, sdps, [t.v[None, :] for t in sdps], log, segments=(1, 60))[0, 0]
    limited = free_run(structure, sdps, [t.v[None, :] for t in sdps], log, segments=(1, 60), limits=(None, 4.0))[0, 0]
    assert free.max() > 8.0 and limited.max() == 4.0
    unclipped = free_run(structure, sdps, [t.v[None, :] for t in sdps], log, segments=(1, 60), clip=False, limits=(-1.0, 4.0))[0, 0]
    np.testing.assert_array_equal(unclipped, limited)


# ---------------------------------------------------------------- detection


def test_a_clipped_sensor_is_detected_on_each_side():
    rng = np.random.default_rng(3)
    y = np.cumsum(rng.normal(0.0, 1.0, 2000))
    assert output_limits(y) == (None, None)  # a noisy unclipped signal never repeats its extremes
    high, low = np.quantile(y, 0.97), np.quantile(y, 0.02)
    assert output_limits(np.minimum(y, high)) == (None, float(high))
    assert output_limits(np.clip(y, low, high)) == (float(low), float(high))


def test_detection_needs_enough_samples_at_the_extreme():
    y = np.sin(np.linspace(0.0, 30.0, 1000))
    few = y.copy()
    few[np.argsort(y)[-3:]] = 2.0  # three samples at 2.0, fewer than 1 % of 1000
    assert output_limits(few)[1] is None
    many = y.copy()
    many[np.argsort(y)[-10:]] = 2.0
    assert output_limits(many)[1] == 2.0


def test_a_quantised_signal_is_not_taken_for_a_saturation():
    rng = np.random.default_rng(4)
    y = np.round(rng.normal(0.0, 1.0, 5000) * 4) / 4  # every level recurs, the extremes too
    assert output_limits(y) == (None, None)


def test_verification_reference_stays_inside_the_limits():
    y = np.concatenate([np.linspace(0.0, 10.0, 100), np.full(200, 10.0)])  # more than a quarter at the limit
    levels = [value for _, value in reference_profile(y, (None, 10.0))]
    assert max(levels) <= 10.0 - 0.05 * 10.0
    assert [value for _, value in reference_profile(y)] != levels  # without the limit a level sits at 10

