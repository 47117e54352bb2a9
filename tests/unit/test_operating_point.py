"""[operating_point]: its keys and values, the equilibrium-input solve, the start checks, the defaults it sets."""

from __future__ import annotations

import math
import re
import tomllib

import pytest

from sdpgen.errors import SpecError
from sdpgen.spec import equilibrium_input, model_file_text, spec_from_mapping
from sdpgen.spec.sections import default_reference
from sdpgen.sim import Plant, reference_controller

SOURCE = "op.toml"


def model(body: str, point: str | None = "y = 1.0", extra: str = "", poles: int = 2) -> dict:
    """A model file: ``body`` is the [model] table's lines, ``point`` the [operating_point] lines (None: no section)."""
    text = f'name = "op"\n[model]\n{body}\n[design]\npoles = {[0.5] * poles}\n{extra}\n'
    if point is not None:
        text += f"[operating_point]\n{point}\n"
    return tomllib.loads(text)


TANK = 'n = 1\ndelay = 1\na = ["-1 + 0.05/sqrt(y[k-1])"]\nb = 0.1'


def load(data: dict):
    return spec_from_mapping(data, SOURCE)


def expect(data: dict, field: str, reason: str) -> SpecError:
    with pytest.raises(SpecError, match="^" + re.escape(f"{SOURCE}: {field}: ") + ".*" + reason) as info:
        load(data)
    assert "\n" not in str(info.value)
    return info.value


# ---------------------------------------------------------------- keys and values


@pytest.mark.parametrize(
    "point, field, reason",
    [
        ("u = 1.0", "operating_point.y", r"missing \(expected a finite number"),
        ('y = "high"', "operating_point.y", r"wrong value \(expected a finite number.*got string 'high'\)"),
        ("y = inf", "operating_point.y", r"wrong value \(expected a finite number.*got float inf\)"),
        ("y = nan", "operating_point.y", r"wrong value \(expected a finite number.*got float nan\)"),
        ("y = 1.0\nu = -inf", "operating_point.u", r"wrong value \(expected a finite number.*got float -inf\)"),
        ("y = true", "operating_point.y", r"got boolean True"),
        ("y = 1.0\nx = 2.0", "operating_point.x", r"unknown key \(expected one of y, u, got 'x'\)"),
        ("y = 1.0\nw = 2.0", "operating_point.w", r"unknown key \(expected one of y, u, got 'w'\)"),
    ],
)
def test_operating_point_keys_and_values(point, field, reason):
    expect(model(TANK, point), field, reason)


def test_operating_point_must_be_a_table():
    data = model(TANK, None)
    data["operating_point"] = 1.0
    expect(data, "operating_point", r"wrong type \(expected a table, got float 1.0\)")


def test_signal_values_are_checked_and_default_to_zero():
    body = 'n = 1\ndelay = 1\na = ["-0.5"]\nb = "0.5 + 0.1*w[k-1]"\nsignals = ["w"]'
    expect(model(body, 'y = 1.0\nw = "on"'), "operating_point.w", r"got string 'on'")
    expect(model(body, "y = 1.0\nw = 1e999"), "operating_point.w", r"got float inf")
    spec = load(model(body, "y = 2.0"))
    assert spec.operating_point.signals == (("w", 0.0),)
    assert spec.operating_point.u == pytest.approx(0.5 * 2.0 / 0.5, rel=1e-15)


# ---------------------------------------------------------------- zero history and the start checks


def test_singular_model_needs_an_operating_point():
    error = expect(model(TANK, None), "model.a[0]", r"zero history is not defined .*got inf\); give an \[operating_point\]")
    assert "[operating_point]" in str(error)


def test_operating_point_where_the_model_is_not_defined():
    expect(model(TANK, "y = 0.0"), "model.a[0]", r"the operating point is not defined \(expected a finite value at the operating point y = 0.0, got inf\)")
    expect(model(TANK, "y = -1.0\nu = 1.0"), "model.a[0]", r"the operating point is not defined .*got nan\)")


def test_operating_point_where_b_vanishes():
    body = 'n = 1\ndelay = 1\na = ["-0.5"]\nb = "y[k-1] - 2"'
    expect(model(body, "y = 2.0\nu = 0.0"), "model.b", r"not pole-assignable at start \(expected b_tau finite and non-zero at the operating point y = 2.0, u = 0.0, got 0.0\)")


def test_written_u_must_hold_the_model_at_rest():
    expect(model(TANK, "y = 1.0\nu = 1.0"), "operating_point.u", r"not an equilibrium input of the model at y = 1.0 .*e\.g\. u = 0\.5000")
    spec = load(model(TANK, "y = 1.0\nu = 0.5000000001"))  # within the relative tolerance: as written
    assert spec.operating_point.u == 0.5000000001 and spec.operating_point.u_given


def test_written_u_off_rest_is_allowed_with_a_plant():
    plant = '[plant]\nn = 1\ndelay = 1\na = ["-0.9"]\nb = 0.1'
    spec = load(model(TANK, "y = 1.0\nu = 1.0", extra=plant))
    assert spec.operating_point.u == 1.0


# ---------------------------------------------------------------- the equilibrium solve


def test_affine_equilibrium_in_closed_form():
    spec = load(model(TANK, "y = 4.0"))
    # y0 = (1 - 0.05/sqrt(y0)) y0 + 0.1 u0, so u0 = 0.5 sqrt(y0)
    assert spec.operating_point.u == pytest.approx(1.0, rel=1e-14)
    assert not spec.operating_point.u_given


def test_nonlinear_equilibrium_with_a_known_root():
    # b u0 = u0 + u0**3 is strictly increasing; 0.5 y0 = 10 at y0 = 20 gives u0 = 2
    body = 'n = 1\ndelay = 1\na = ["-0.5"]\nb = "1 + u[k-2]**2"'
    spec = load(model(body, "y = 20.0"))
    assert spec.operating_point.u == pytest.approx(2.0, rel=1e-13)
    negative = load(model(body, "y = -20.0"))
    assert negative.operating_point.u == pytest.approx(-2.0, rel=1e-13)


def test_nonlinear_equilibrium_found_over_many_decades():
    body = 'n = 2\ndelay = 2\na = ["-1.2", "0.3"]\nb = "0.01*exp(0.001*u[k-3])"'
    spec = load(model(body, "y = 5.0", poles=4))
    u0 = spec.operating_point.u
    # residual of the model at rest: y0 = 1.2 y0 - 0.3 y0 + b u0
    assert 0.1 * 5.0 == pytest.approx(0.01 * math.exp(0.001 * u0) * u0, rel=1e-12)
    assert 40.0 < u0 < 50.0


def test_equilibrium_not_unique_and_limits_select_one():
    # u - u**3 = 0.1 has three real roots
    body = 'n = 1\ndelay = 1\na = ["-0.5"]\nb = "1 - u[k-2]**2"'
    error = expect(model(body, "y = 0.2"), "operating_point.u", r"the equilibrium input at y = 0.2 is not unique .*got 3: .*\); give u")
    assert "-1.04668, 0.101031, 0.945649" in str(error)
    spec = load(model(body, "y = 0.2", extra="[codegen]\nu_min = 0.5\nu_max = 2.0"))
    u0 = spec.operating_point.u
    assert u0 - u0**3 == pytest.approx(0.1, rel=1e-12) and 0.5 < u0 < 1.0


def test_no_equilibrium_input():
    # u exp(-u**2) never exceeds 0.43, and 0.5 y0 = 1
    body = 'n = 1\ndelay = 1\na = ["-0.5"]\nb = "exp(-u[k-2]**2)"'
    expect(model(body, "y = 2.0"), "operating_point.u", r"no equilibrium input at y = 2.0 \(expected an input u0 in \[-1e\+06, 1e\+06\] .*\); give u")
    affine = 'n = 1\ndelay = 1\na = ["-1"]\nb = "y[k-1] - 3"'  # a pure integrator: u0 = 0 holds any y0
    assert load(model(affine, "y = 1.0")).operating_point.u == 0.0


def test_no_finite_equilibrium_where_b_vanishes_off_the_point():
    # b = 0 at rest and (1 + a) y0 != 0: nothing holds y0
    body = 'n = 1\ndelay = 1\na = ["-0.5"]\nb = "u[k-2] * 0 + 0.0 * y[k-1]"'
    expect(model(body, "y = 1.0"), "operating_point.u", r"no equilibrium input at y = 1.0 .*found none on a grid of 483 inputs\)")


def test_equilibrium_input_function_takes_the_signals():
    body = 'n = 1\ndelay = 1\na = ["-0.5"]\nb = "0.5 + 0.1*w[k-1]*u[k-2]"\nsignals = ["w"]'
    # (0.5 + 0.2 u0) u0 = 0.5 has two roots, -3.27 and 0.77; u_min = 0 leaves one
    expect(model(body, "y = 1.0\nw = 2.0"), "operating_point.u", r"at y = 1.0, w = 2.0 is not unique .*got 2: -3.26556, 0.765564\)")
    spec = load(model(body, "y = 1.0\nw = 2.0", extra="[codegen]\nu_min = 0.0"))
    u0 = spec.operating_point.u
    assert (0.5 + 0.2 * u0) * u0 == pytest.approx(0.5, rel=1e-12)
    assert equilibrium_input(SOURCE, spec.model, 1.0, {"w": 2.0}, spec.codegen) == u0
    assert equilibrium_input(SOURCE, spec.model, 1.0, {"w": 0.0}) == pytest.approx(1.0, rel=1e-15)


# ---------------------------------------------------------------- what the point changes


def test_default_reference_and_profiles_move_about_the_point():
    body = 'n = 1\ndelay = 1\na = ["-1 + 0.05/sqrt(y[k-1])"]\nb = "0.1 + 0.01*w[k-1]"\nsignals = ["w"]'
    spec = load(model(body, "y = 2.0\nw = 3.0"))
    assert spec.simulation.reference == ((0, 2.0), (10, 2.2), (105, 1.8))
    assert spec.simulation.signals == (("w", ((0, 3.0),)),)
    assert spec.start == (2.0, spec.operating_point.u, (3.0,))
    assert default_reference(0.0, 50) == ((0, 0.0), (10, 1.0), (30, -1.0))
    assert default_reference(-4.0, 11) == ((0, -4.0), (10, -3.6), (11, -4.4))
    written = load(model(body, "y = 2.0\nw = 3.0", extra="[simulation]\nreference = [[0, 1.5]]\nsignals = { w = [[0, 1.0]] }"))
    assert written.simulation.reference == ((0, 1.5),) and written.simulation.signals == (("w", ((0, 1.0),)),)


def test_without_the_section_everything_starts_at_zero():
    spec = load(model('n = 1\ndelay = 1\na = ["-0.5"]\nb = 0.5', None))
    assert spec.operating_point is None and spec.start == (0.0, 0.0, ())
    assert spec.simulation.reference == ((0, 0.0), (10, 1.0))


def test_python_controller_and_plant_start_at_rest_at_the_point():
    spec = load(model(TANK, "y = 4.0"))
    controller = reference_controller(spec)
    plant = Plant.from_model(spec)
    for k in range(5):  # at rest: y stays y0 and u stays u0 while r = y0
        y = plant.measure(k)
        u = controller.step(y, 4.0)
        plant.apply(k, u)
        assert y == pytest.approx(4.0, rel=1e-15) and u == pytest.approx(1.0, rel=1e-14)
    past = Plant.from_function(lambda k, y_past, u_past: y_past[0] + 0.1 * u_past[3], y0=4.0, u0=1.0)
    assert past.measure(0) == pytest.approx(4.1)


def test_writer_round_trips_the_section():
    body = 'n = 1\ndelay = 1\na = ["-1 + 0.05/sqrt(y[k-1])"]\nb = "0.1 + 0.01*w[k-1]"\nsignals = ["w"]'
    solved = load(model(body, "y = 2.0\nw = 3.0"))
    for point in ("y = 2.0\nw = 3.0", f"y = 2.0\nu = {solved.operating_point.u!r}\nw = 3.0"):
        spec = load(model(body, point))
        again = spec_from_mapping(tomllib.loads(model_file_text(spec)), SOURCE)
        assert again.operating_point == spec.operating_point
    assert "u = " not in model_file_text(solved).split("[operating_point]")[1]
