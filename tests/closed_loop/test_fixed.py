"""The fixed-point controller (real = "fixed") in closed loop: error bound, saturation, C against the bit-exact twin."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import sdpgen
from sdpgen import FixedTwin, load_model
from sdpgen.fixedpoint import SATURATED, to_integer, to_real
from sdpgen.pipeline import fixed_spec, generate
from sdpgen.verify import verify
from sdpgen.spec import spec_from_mapping, with_real

from tests.conftest import EXAMPLES
from tests.helpers.models import _spec


# ---------------------------------------------------------------- the paper example


def test_paper_example_q_meets_the_error_target_bit_for_bit(workdir):
    spec = load_model(EXAMPLES / "paper_example_q.toml")
    verification, trace = verify(spec, workdir)
    assert verification.real == "fixed"
    assert verification.passed, verification
    assert verification.max_u_error == 0.0  # C and twin replay to the same integers and flags
    assert verification.max_y_error <= 1e-3 * max(1.0, float(np.max(np.abs(trace.r))))
    assert verification.max_y_error > 1e-9  # really integers: far above double round-off
    assert not verification.saturated
    assert 0.9 <= verification.min_headroom_bits <= 1.2  # headroom 2.0 is one bit
    assert trace.y[-1] == pytest.approx(0.5, abs=2e-3)


def test_long_closed_loop_c_equals_twin_integer_by_integer(workdir):
    spec = load_model(EXAMPLES / "paper_example_q.toml")
    controller = sdpgen.build(spec, workdir=workdir)
    twin = FixedTwin(spec, controller.program)
    plant = sdpgen.Plant.from_model(spec)
    plant.reset()
    rng = np.random.default_rng(11)
    levels = np.repeat(rng.uniform(-0.5, 2.0, 40), 50)
    y_frac, r_frac, u_frac = (controller.program.slot_frac(slot) for slot in ("y", "r", "u"))
    for k, r in enumerate(levels):
        y = plant.measure(k)
        y_int, r_int = to_integer(y, y_frac, 32), to_integer(float(r), r_frac, 32)
        u_c = controller.step_integer(y_int, r_int)
        u_py = twin.step_integer(y_int, r_int)
        assert u_c == u_py, k
        assert controller.status == twin.status, k
        plant.apply(k, to_real(u_c, u_frac))
    assert len(levels) == 2000


# ---------------------------------------------------------------- saturation


def test_exceeded_ranges_saturate_and_flag_never_wrap(workdir):
    spec = spec_from_mapping(_spec({"range_u": [-0.25, 0.25], "range_y": [-0.5, 0.5]}), "m.toml")
    verification, trace = verify(spec, workdir)
    assert verification.saturated and not verification.passed
    assert verification.max_u_error == 0.0  # the twin saturates the same way
    controller = sdpgen.build(spec, workdir=workdir)
    u, flags = controller.replay(trace.y, trace.r, trace.u, with_status=True)
    limit = ((1 << 31) - 1) * 2.0 ** -controller.program.slot_frac("u")
    assert np.all(np.abs(u) <= limit)
    assert np.any(flags & SATURATED)
    # a y beyond its range is clamped at the format limit, never wrapped to the other sign
    controller.reset()
    u_low = controller.step_integer(-(2**31), 0)
    assert controller.status & SATURATED
    assert u_low > 0  # a very negative y drives u up, as the law says


# ---------------------------------------------------------------- other models


@pytest.mark.slow
@pytest.mark.parametrize("example", ["higher_order", "scheduled_fan", "short_lag_prediction", "identified_tables", "hydraulic_manipulator", "ventilation_fan"])
def test_library_examples_in_fixed_point(example, workdir):
    spec = with_real(load_model(EXAMPLES / f"{example}.toml"), "fixed")
    verification, _ = verify(spec, workdir)
    assert verification.max_u_error == 0.0, verification
    assert not verification.saturated
    assert verification.passed, verification


@pytest.mark.parametrize("options", [{"word": 16}, {"rounding": "floor"}, {"word": 16, "rounding": "floor", "table_size": 33}])
def test_words_and_rounding_stay_bit_exact(options, workdir):
    spec = spec_from_mapping(_spec(options | {"tolerance": 0.05}, b="1.0 + 0.2*tanh(y[k-1])"), "m.toml")
    verification, _ = verify(spec, workdir)
    assert verification.max_u_error == 0.0, verification
    assert verification.passed, verification


def test_limits_and_held_gains_in_fixed_point(workdir):
    data = _spec({}, {"u_min": -0.6, "u_max": 0.7, "du_max": 0.3, "b_min": 0.85})
    data["simulation"]["reference"] = [[0, 0.0], [10, 1.0], [60, -1.2]]  # y < -0.75 makes b < b_min
    spec = spec_from_mapping(data, "m.toml")
    controller = sdpgen.build(spec, workdir=workdir)
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(spec))
    u, flags = controller.replay(trace.y, trace.r, trace.u, with_status=True)
    twin_u, twin_flags = FixedTwin(spec, controller.program).replay(trace.y, trace.r, trace.u, with_status=True)
    assert np.array_equal(u, twin_u) and np.array_equal(flags, twin_flags)
    assert np.all(trace.u <= 0.7 + 1e-8) and np.all(trace.u >= -0.6 - 1e-8)
    assert np.all(np.abs(np.diff(trace.u)) <= 0.3 + 1e-8)
    assert np.any(flags & 1) and np.any(flags & 2) and np.any(flags & 4)


def test_rational_sdp_divides_exactly_where_written(workdir):
    spec = spec_from_mapping(_spec({"tolerance": 2e-3}, b="1.0 + 0.5/(1 + y[k-1]**2)"), "m.toml")
    verification, _ = verify(spec, workdir)
    assert verification.passed and verification.max_u_error == 0.0, verification
    assert all(table is None for table in fixed_spec(spec).tables)


@pytest.mark.slow
@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    poles=st.lists(st.floats(0.0, 0.8), min_size=3, max_size=3),
    level=st.floats(0.2, 1.5),
    delay=st.integers(1, 2),
)
def test_property_random_designs_are_bit_exact_and_close(poles, level, delay, workdir):
    data = _spec({"tolerance": 5e-3}, a=["-0.6 + 0.2*tanh(y[k-%d])" % delay, "0.1"], n=2, delay=delay, b="1.0 + 0.2*y[k-%d]**2" % delay)
    data["design"]["poles"] = (poles + [0.3])[: 2 + delay]
    data["simulation"]["reference"] = [[0, 0.0], [10, level], [70, -level / 2]]
    verification, trace = verify(spec_from_mapping(data, "m.toml"), workdir)
    assert verification.max_u_error == 0.0, verification
    assert not verification.saturated
    assert verification.max_y_error <= 5e-3 * max(1.0, level), verification


def test_monte_carlo_runs_widen_the_formats_reproducibly(workdir):
    plain = spec_from_mapping(_spec(), "m.toml")
    perturbed = spec_from_mapping(_spec({"montecarlo_runs": 30, "montecarlo_spread": 0.3, "montecarlo_noise": 0.05, "montecarlo_seed": 4}), "m.toml")
    narrow, wide = fixed_spec(plain), fixed_spec(perturbed)
    assert wide.slot_frac("y") <= narrow.slot_frac("y") and wide.slot_frac("u") <= narrow.slot_frac("u")
    assert wide.fracs != narrow.fracs  # some format did widen
    assert generate(perturbed).source == generate(perturbed).source  # seeded: same formats every time
    verification, _ = verify(perturbed, workdir)
    assert verification.passed and verification.max_u_error == 0.0, verification


@pytest.mark.parametrize("mode", ["design", "model"])
def test_predicted_outputs_in_fixed_point(mode, workdir):
    data = {
        "name": f"short_lags_q_{mode}",
        "model": {"n": 2, "delay": 3, "a": ["-0.6 + 0.2*tanh(y[k-1])", "0.1*y[k-2]*sin(u[k-4])"], "b": "1 + 0.2*sin(y[k-1])"},
        "design": {"poles": [0.1, 0.2, 0.3, 0.4, 0.5], "future_outputs": mode},
        "codegen": {"real": "fixed"},
        "simulation": {"steps": 120, "reference": [[0, 0.0], [5, 1.0], [60, -0.5]]},
    }
    spec = spec_from_mapping(data, "m.toml")
    verification, _ = verify(spec, workdir)
    assert verification.passed and verification.max_u_error == 0.0, verification
    source = generate(spec).source
    assert ("s->yd[0] = sample->yd;" in source) == (mode == "design")  # y_d history only in design mode
    controller = sdpgen.build(spec, workdir=workdir)
    twin = sdpgen.fixed_twin(controller)
    for machine in (controller, twin):
        machine.init_at(0.5, 0.4)
    assert [controller.step(0.5, 0.8) for _ in range(10)] == [twin.step(0.5, 0.8) for _ in range(10)]


def test_linear_model_in_fixed_point(workdir):
    data = _spec(a=[-1.2, 0.35], b=0.5, n=2, delay=2)
    data["design"]["poles"] = [0.5, 0.5, 0.4, 0.3]
    spec = spec_from_mapping(data, "m.toml")
    verification, _ = verify(spec, workdir)
    assert verification.passed and verification.max_u_error == 0.0, verification
    assert "s->sdp" not in generate(spec).source  # constant gains: nothing stored per SDP


def test_wide_argument_ranges_need_larger_tables(workdir):
    """A table spread over a wide argument range is coarse; its stated error says so, table_size fixes it."""
    data = _spec(b="2 + 0.5*atan(y[k-1])")
    data["simulation"]["reference"] = [[0, 0.0], [10, 20.0], [150, -10.0]]
    data["simulation"]["steps"] = 250
    coarse = fixed_spec(spec_from_mapping(data, "m.toml"))
    data["codegen"]["fixed"] = {"table_size": 4097}
    fine = fixed_spec(spec_from_mapping(data, "m.toml"))
    (coarse_table,) = [t for t in coarse.tables if t is not None]
    (fine_table,) = [t for t in fine.tables if t is not None]
    assert fine_table.max_error < coarse_table.max_error / 100  # second-order: 16x finer grid, 256x smaller error
    verification, _ = verify(spec_from_mapping(data, "m.toml"), workdir)
    assert verification.passed, verification


def test_monte_carlo_drives_the_fixed_point_controller(workdir):
    from sdpgen.analysis import monte_carlo

    spec = load_model(EXAMPLES / "paper_example_q.toml")
    controller = sdpgen.build(spec, workdir=workdir)
    result = monte_carlo(spec, controller.clone, runs=4, spread=0.001, noise=0.0, seed=3, progress=None)
    assert result.y.shape == (4, spec.simulation.steps) and not np.any(result.diverged)
    assert float(np.max(np.abs(result.y[:, -1] - 0.5))) < 0.05  # each perturbed loop still settles at the last command


def test_signals_named_like_the_outputs_get_their_own_macros(workdir):
    data = _spec(a=["-0.5 + 0.1*tanh(Y[k-1])"], b="1 + 0.1*W[k-1]**2 + 0.1*w[k-1]**2")
    data["model"]["signals"] = ["Y", "W", "w"]
    data["simulation"]["signals"] = {"Y": [[0, 0.0], [20, 1.0]], "W": [[0, 0.5]], "w": [[0, -0.5]]}
    spec = spec_from_mapping(data, "m.toml")
    header = generate(spec).header
    macros = re.findall(r"#define (FX_\w+_FRAC_BITS)", header)
    assert len(macros) == len(set(macros)) == 6
    assert "FX_SIGNAL_Y_FRAC_BITS" in macros and "FX_SIGNAL_w_FRAC_BITS" in macros
    verification, _ = verify(spec, workdir)
    assert verification.passed and verification.max_u_error == 0.0, verification
    controller = sdpgen.build(spec, workdir=workdir)
    assert controller.step(0.1, 0.2, 1.0, 0.5, -0.5) == sdpgen.fixed_twin(controller).step(0.1, 0.2, 1.0, 0.5, -0.5)


def test_table_entries_stay_within_the_arguments_reach(workdir):
    data = _spec(b="1 + 0.05*exp(abs(y[k-1]))")  # the argument stays >= 0: the grid grows upward
    data["simulation"]["reference"] = [[0, 0.0], [10, 1.5], [60, 0.5]]
    spec = spec_from_mapping(data, "m.toml")
    program = fixed_spec(spec)
    (index,) = [i for i, table in enumerate(program.tables) if table is not None]
    table = program.tables[index]
    reach = to_real((1 << 31) - 1, program.fracs[program.nodes[index].operands[0]])
    values = [to_real(value, program.fracs[index]) for value in table.values]
    assert max(values) <= math.exp(reach) * (1 + 1e-9)  # entries past the reach would only widen the output format
    verification, _ = verify(spec, workdir)
    assert verification.passed and verification.max_u_error == 0.0, verification
