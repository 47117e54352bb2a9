"""identify on hostile records (issue 22, items 5 and 8): numeric failures are exit 2 saying what in the
data causes them, a record whose y carries no information about u is refused, a repeated --sdp is an
error, and the record's units do not change the model."""

from __future__ import annotations

import numpy as np
import pytest

from sdpgen.errors import SpecError, UsageError
from sdpgen.identification.data import log_from_arrays
from sdpgen.identification.fit import FitOptions, Guarded
from sdpgen.identification.identify import identify
from sdpgen.identification.information import INFORMATION_LEVEL, information
from sdpgen.identification.record import MAX_MAGNITUDE, MIN_MAGNITUDE
from sdpgen.identification.structure import Structure
from tests.helpers.cli import assert_one_line_error, sdpgen

N = 300


def plant_record(N: int = N, seed: int = 0, noise: float = 0.01, delay: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """y_k = 0.7 y_{k-1} + 0.5 u_{k-delay}, u held for 5 samples, white noise of ``noise`` std(y) on y."""
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(-2.0, 2.0, N // 5 + 1), 5)[:N]
    y = np.zeros(N)
    for k in range(delay, N):
        y[k] = 0.7 * y[k - 1] + 0.5 * u[k - delay]
    return u, y + noise * np.std(y) * rng.standard_normal(N)


def write_log(path, u, y):
    path.write_text("u,y\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(u, y)))
    return path


def identify_cli(tmp_path, u, y, *options):
    data = write_log(tmp_path / "log.csv", u, y)
    return sdpgen("identify", str(data), "-o", str(tmp_path / "model.toml"), *options)


# ---------------------------------------------------------------- exit 2, never 4 (item 5)

def test_a_zero_output_is_refused_as_constant(tmp_path):
    # before: exit 4, "LinAlgError: 197-th leading minor not positive definite"
    u, _ = plant_record()
    result = identify_cli(tmp_path, u, np.zeros(N))
    assert_one_line_error(result, 2, "log.csv: y: constant: it carries no information about u", "got 0.0 in all 300 samples")
    assert not (tmp_path / "model.toml").exists()


def test_values_near_the_largest_double_are_refused_naming_the_column(tmp_path):
    # before: exit 4, "SVD did not converge", and LAPACK's DLASCL lines on stderr
    u, y = plant_record()
    result = identify_cli(tmp_path, u * 1e307, y * 1e306)
    assert_one_line_error(result, 2, "u: magnitude out of range", f"between {MIN_MAGNITUDE:g} and {MAX_MAGNITUDE:g}", "got 1.99e+307")
    result = identify_cli(tmp_path, u, y * 1e200)
    assert_one_line_error(result, 2, "y: magnitude out of range", "rescale the column")


@pytest.mark.parametrize("rows", [289, 300, 306])
def test_a_delay_the_record_is_too_short_for_is_exit_2(tmp_path, rows):
    # before: exit 4, "negative dimensions are not allowed" (300 rows)
    u, y = plant_record(rows)
    result = identify_cli(tmp_path, u, y, "--n", "1", "--delay", "200")
    assert_one_line_error(result, 2, "samples: too few samples for the structure search with delay 200 and n up to 1",
                          "expected at least 307", "L0 = 202", f"got {rows}")


def test_a_record_just_long_enough_for_the_delay_identifies():
    u, y = plant_record(307, delay=200)
    result = identify(u, y, n=1, delay=200)
    assert result.structure.delay == 200


def test_a_noise_free_copy_of_the_input_identifies():
    # before: exit 4, "SVD did not converge": a2{u[k-7]} fitted exactly 0 with a standard error of 0,
    # whose weights 1/se overflowed in the choice of breakpoints
    u, _ = plant_record(161)
    result = identify(u, np.roll(u, 6))
    assert result.structure.delay == 6
    assert result.figures["simulation_rmse"] < 1e-12


def test_a_linear_algebra_failure_at_the_seam_names_the_structure_and_its_rank():
    u, y = plant_record()
    log = log_from_arrays(u, np.roll(u, 1))  # y is u one sample late: y[k-1] and u[k-2] are one column for delay 2

    def failing(log, structure, options):
        raise np.linalg.LinAlgError("3-th leading minor not positive definite")

    with pytest.raises(SpecError, match=r"identification of n=1 delay=2 a1 b: the estimator's linear algebra failed "
                                        r"\(3-th leading minor.*linearly dependent on this record \(rank 1 of 2"):
        Guarded(failing)(log, Structure(1, 2, (None, None)), FitOptions())


def test_a_non_finite_estimate_at_the_seam_is_a_spec_error():
    from sdpgen.identification.backfitting import Backfitting

    u, y = plant_record()
    log = log_from_arrays(u, y)
    structure = Structure(1, 1, (("y", 1), None))

    def overflowing(log, structure, options):
        estimate = Backfitting()(log, structure, options)
        estimate.values[3, 0] = np.inf
        return estimate

    with pytest.raises(SpecError, match="the estimate is not finite"):
        Guarded(overflowing)(log, structure, FitOptions())


# ---------------------------------------------------------------- information before a model (item 8)

def test_a_single_impulse_is_refused(tmp_path):
    # before: a model file with b tabled through zero, whose own verify passed on a 0.05 reference
    u, _ = plant_record()
    y = np.zeros(N)
    y[100] = 1.0
    result = identify_cli(tmp_path, u, y)
    assert_one_line_error(result, 2, "y: changes at only 2 samples: too few to carry information about u")
    assert not (tmp_path / "model.toml").exists()


def test_a_few_impulses_are_refused_too():
    u, _ = plant_record()
    y = np.zeros(N)
    y[[40, 133, 250]] = (1.0, -2.0, 0.5)
    with pytest.raises(SpecError, match="y: changes at only 6 samples"):
        identify(u, y)


def test_a_record_too_short_to_judge_its_information_says_so():
    u, y = plant_record(32)
    signals = {name: np.random.default_rng(k).standard_normal(32) for k, name in enumerate("vwx")}
    with pytest.raises(SpecError, match=r"samples: too few samples to judge whether y carries information about u "
                                        r"\(expected more than 33: .* 25 coefficients; got 32\)"):
        identify(u, y, signals=signals)


def test_a_constant_output_is_refused_whatever_its_level():
    # before: b = -4e-17 and R_T^2 = -1.4e279
    u, _ = plant_record()
    for level in (1.0, -3e5, 1e-140):
        with pytest.raises(SpecError, match=f"y: constant: it carries no information about u .*got {level!r}"):
            identify(u, np.full(N, level))


def test_an_output_below_its_numeric_resolution_is_refused():
    u, y = plant_record()
    with pytest.raises(SpecError, match="y: varies below its numeric resolution"):
        identify(u, 1.0 + 1e-13 * y)
    identify(u, 1.0 + 1e-6 * y)  # six digits of dynamics on a level: informative


def test_an_output_driven_by_something_else_is_refused():
    u, _ = plant_record(seed=1)
    other, y = plant_record(seed=2)  # the same plant, driven by another input
    with pytest.raises(SpecError, match=r"y: carries no information about u \(.*Granger's F-test; got p = "):
        identify(u, y)
    with pytest.raises(SpecError, match="carries no information about u"):
        identify(u, np.sin(0.1 * np.arange(N)))  # predicted by its own past to rounding


@pytest.mark.parametrize("samples, noise", [(40, 0.01), (60, 0.1), (300, 1.0), (1000, 3.0)])
def test_legitimate_records_down_to_minus_10_db_are_informative(samples, noise):
    u, y = plant_record(samples, seed=samples, noise=noise)
    found = information(log_from_arrays(u, y), 4, (1, 2, 3, 4, 5, 6), 8)
    assert found.informative, found


def test_an_input_acting_through_an_even_nonlinearity_is_informative():
    rng = np.random.default_rng(3)
    u = np.repeat(rng.uniform(-2.0, 2.0, N // 5 + 1), 5)[:N]
    y = np.zeros(N)
    for k in range(2, N):  # b{u[k-1]} = u[k-1]: y follows u^2, uncorrelated with u itself
        y[k] = 0.5 * y[k - 1] + u[k - 1] * u[k - 1]
    y += 0.05 * np.std(y) * rng.standard_normal(N)
    log = log_from_arrays(u, y)
    assert abs(np.corrcoef(u[:-1], y[1:])[0, 1]) < 0.2
    assert information(log, 4, (1, 2, 3, 4, 5, 6), 8).p_value < INFORMATION_LEVEL


def test_an_input_of_tiny_values_excites_as_much_as_one_of_ordinary_values():
    # the excitation is judged relative to u's own magnitude (before: an absolute floor of 1e-12)
    u, y = plant_record()
    tiny = identify(u * 1e-140, y)
    plain = identify(u, y)
    assert tiny.structure == plain.structure
    b_tiny, b_plain = tiny.sdps[-1].v, plain.sdps[-1].v
    np.testing.assert_allclose(b_tiny * 1e-140, b_plain, rtol=0.05)
    with pytest.raises(SpecError, match="u: the input does not excite the plant .*got 2e-140 in all 300 samples"):
        identify(np.full(N, 2e-140), y)


# ---------------------------------------------------------------- units do not change the model

@pytest.mark.parametrize("y_power, u_power", [(30, 0), (-40, 0), (0, 25), (-20, 50)])
def test_a_record_in_other_units_by_a_power_of_two_gives_the_same_model_exactly(y_power, u_power):
    u, y = plant_record(seed=4)
    sy, su = 2.0 ** y_power, 2.0 ** u_power
    reference = identify(u * 2.0 ** 10, y * 2.0 ** 10)  # both columns outside the moderate range: scaled
    scaled = identify(u * su * 2.0 ** 10, y * sy * 2.0 ** 10)
    assert scaled.structure == reference.structure
    for got, want in zip(scaled.sdps, reference.sdps):
        factor = sy / su if got.name == "b" else 1.0
        np.testing.assert_array_equal(got.v, want.v * factor)
        if got.x is not None:
            np.testing.assert_array_equal(got.x, want.x * (sy if got.state[0] == "y" else su))
    assert scaled.figures["simulation_rmse"] == reference.figures["simulation_rmse"] * sy
    assert scaled.figures["rt2"] == reference.figures["rt2"]


@pytest.mark.parametrize("y_scale, u_scale", [(1e-6, 1.0), (1.0, 1e6), (1e12, 1e-9)])
def test_a_record_in_other_units_identifies_as_well_as_in_its_own(y_scale, u_scale):
    # before: y in micro-units chose a constant a1 (R_T^2 0.984 against 0.9997): the noise-variance ratio's
    # bounds and the optimisers' tolerances are absolute
    rng = np.random.default_rng(1)
    u = np.repeat(rng.uniform(-2.0, 2.0, 400 // 5 + 1), 5)[:400]
    y = np.zeros(400)
    for k in range(2, 400):
        y[k] = (0.5 + 0.3 * np.tanh(y[k - 1])) * y[k - 1] + (0.5 + 0.2 * np.sin(u[k - 2])) * u[k - 1]
    y += 0.01 * np.std(y) * rng.standard_normal(400)
    plain = identify(u, y, n=1, delay=1)
    other = identify(u * u_scale, y * y_scale, n=1, delay=1)
    assert other.structure == plain.structure
    assert other.figures["rt2"] == pytest.approx(plain.figures["rt2"], abs=1e-3)
    assert other.figures["simulation_rmse"] / y_scale == pytest.approx(plain.figures["simulation_rmse"], rel=0.05)


# ---------------------------------------------------------------- --sdp given twice

def test_a_repeated_sdp_is_refused_naming_it(tmp_path):
    # before: the last one was kept silently
    u, y = plant_record()
    result = identify_cli(tmp_path, u, y, "--sdp", "a1=y[k-1]", "--sdp", "b=u[k-2]", "--sdp", "a1 = y[k-2]")
    assert_one_line_error(result, 2, "--sdp: a1 given twice", "got y[k-1] and y[k-2]")
    assert not (tmp_path / "model.toml").exists()
    with pytest.raises(UsageError, match="--sdp: b given twice"):
        identify(u, y, sdp=["b=u[k-2]", "b=y[k-1]"])


@pytest.mark.filterwarnings("ignore:overflow encountered in square:RuntimeWarning")  # the log reader's np.std(u) of 1e200
def test_validate_figures_stay_finite_on_a_record_near_the_largest_doubles():
    # before: the squares of errors of 1e200 overflowed, and the RMSEs and R_T^2 were 'not finite'
    from sdpgen.identification.validate import validate
    from sdpgen.spec import spec_from_mapping

    spec = spec_from_mapping({"name": "m", "model": {"n": 1, "delay": 1, "a": [-0.7], "b": 0.5}, "design": {"poles": [0.5, 0.5]}})
    u, y = plant_record()
    plain = validate(spec, log_from_arrays(u, y))
    for scale in (1e200, 1e-140):
        scaled = validate(spec, log_from_arrays(u * scale, y * scale))
        assert scaled.simulation_rmse == pytest.approx(plain.simulation_rmse * scale, rel=1e-12)
        assert scaled.prediction_rmse == pytest.approx(plain.prediction_rmse * scale, rel=1e-12)
        assert scaled.rt2 == pytest.approx(plain.rt2, abs=1e-12) and scaled.y_std == pytest.approx(plain.y_std * scale, rel=1e-12)


def test_a_structure_the_record_cannot_fit_ranks_last_instead_of_ending_the_search(monkeypatch):
    import importlib
    import json

    from sdpgen.identification.backfitting import Backfitting

    module = importlib.import_module("sdpgen.identification.identify")  # the module, not the function of that name

    def fails_on_a_varying_b(log, structure, options):
        if structure.states[-1] is not None:
            raise np.linalg.LinAlgError("leading minor not positive definite")
        return Backfitting()(log, structure, options)

    monkeypatch.setattr(module, "estimator", lambda kind: fails_on_a_varying_b)
    u, y = plant_record()
    result = identify(u, y)
    assert result.structure.states[-1] is None
    failed = [c for c in result.ranking if not np.isfinite(c.criterion)]
    assert failed and all(c.structure.states[-1] is not None for c in failed)
    assert all(entry["heldout_simulation_rmse"] is None for entry in result.as_dict()["ranking"][-len(failed):])
    json.dumps(result.as_dict(), allow_nan=False)
