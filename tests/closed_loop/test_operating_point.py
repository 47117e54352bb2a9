"""[operating_point]: NAME_init starts the C at rest there, and the closed loop follows Theorem 2 about the point.

Each model is singular at zero (sqrt(y) in a denominator), so none of this
could run from zero history. Checked in double, float and fixed point, for
the example ``tank_sqrt.toml`` and for a model written here (n = 2, delay 2,
a measured signal, an SDP depending on u so that u0 is solved numerically).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import sdpgen
from sdpgen.expr import compile_numeric
from sdpgen.fixedpoint import start_integers
from sdpgen.spec import with_real
from sdpgen.verify import report_text, verify

from tests.conftest import EXAMPLES

SINGULAR_LAG = """
name = "singular_lag"

[model]
n = 2
delay = 2
a = ["-1.3 + 0.2/sqrt(y[k-2])", "0.4 - 0.05*w[k-2]"]
b = "0.3 + 0.1*tanh(u[k-3]) + 0.02*w[k-2]"
signals = ["w"]

[design]
poles = [0.5, 0.5, 0.6, 0.6]

[operating_point]
y = 2.0
w = 1.0

[simulation]
steps = 150
signals = { w = [[0, 1.0], [60, 1.5]] }
"""

REALS = ("double", "float", "fixed")


@pytest.fixture(scope="module")
def singular_lag(tmp_path_factory):
    path = tmp_path_factory.mktemp("op") / "singular_lag.toml"
    path.write_text(SINGULAR_LAG)
    return sdpgen.load_model(path)


@pytest.fixture(scope="module")
def tank():
    return sdpgen.load_model(EXAMPLES / "tank_sqrt.toml")


@pytest.fixture(params=["tank", "singular_lag"])
def spec(request):
    return request.getfixturevalue(request.param)


def test_the_model_written_here_solves_a_nonlinear_equilibrium(singular_lag):
    point = singular_lag.operating_point
    assert not point.u_given and point.signals == (("w", 1.0),)
    y0, u0, w0 = 2.0, point.u, 1.0
    a1 = -1.3 + 0.2 / math.sqrt(y0)
    a2 = 0.4 - 0.05 * w0
    b = 0.3 + 0.1 * math.tanh(u0) + 0.02 * w0
    assert y0 == pytest.approx(-(a1 + a2) * y0 + b * u0, rel=1e-13)


@pytest.mark.parametrize("real", REALS)
def test_verify_passes_about_the_operating_point(spec, real):
    verification, trace = verify(with_real(spec, real))
    assert verification.passed, report_text(verification)
    y0 = spec.operating_point.y
    # at rest until the first reference step: the plant does not move and u stays u0
    calm = slice(0, 10 + spec.model.delay)
    bound = {"double": 1e-12, "float": 1e-5, "fixed": 1e-5}[real] * max(1.0, abs(y0))
    assert np.max(np.abs(trace.y[calm] - y0)) <= bound
    assert np.max(np.abs(trace.u[:10] - spec.operating_point.u)) <= 1e3 * bound
    # y_design is the design response about the point; the run moved about it both ways
    assert trace.y_design[0] == y0 and trace.y.max() > y0 * 1.05 and trace.y.min() < y0 * 0.95
    design = sdpgen.sim.design_response(sdpgen.design.characteristic_polynomial(spec.design.poles), spec.model.delay, trace.r - y0)
    assert np.max(np.abs(trace.y_design - y0 - design)) <= 1e-12


def test_double_follows_theorem_two_to_round_off(spec):
    trace = sdpgen.closed_loop(sdpgen.build(spec), sdpgen.Plant.from_model(spec))
    sdpgen.testing.assert_follows_design(trace, atol=1e-11)


@pytest.mark.parametrize("real", ("double", "float"))
def test_init_sets_the_state_of_an_infinite_run_at_the_point(spec, real):
    controller = sdpgen.build(spec, real=real)
    state = controller._state
    y0, u0, signals = spec.start
    rounded = (lambda value: float(np.float32(value))) if real == "float" else float
    controller.reset()
    assert controller.status == 0
    assert all(state.y[i] == rounded(y0) for i in range(len(state.y)))
    assert all(state.u[i] == rounded(u0) for i in range(len(state.u)))
    assert state.r == rounded(y0)
    for name, value in zip(spec.model.signals, signals):
        history = getattr(state, f"signal_{name}")
        assert all(history[i] == rounded(value) for i in range(len(history)))
    # every stored SDP row holds the SDP at rest there, and the divisor is b there
    lookup = lambda name, lag: y0 if name == "y" else (u0 if name == "u" else dict(zip(spec.model.signals, signals))[name])  # noqa: E731
    b0 = compile_numeric(spec.model.b)(lookup)
    tolerance = 1e-15 if real == "double" else 1e-6
    assert state.previous.divisor == pytest.approx(b0, rel=tolerance)
    non_constant = [tree for tree in spec.model.a + (spec.model.b,) if any(True for _ in sdpgen.expr.signals_in(tree))]
    rows = [[state.sdp[j][i] for i in range(spec.model.delay)] for j in range(len(non_constant))]
    for row, tree in zip(rows, non_constant):
        assert row == pytest.approx([compile_numeric(tree)(lookup)] * spec.model.delay, rel=tolerance)
    # the same state as init_at at the point, byte for byte
    first = bytes(controller.compiled.ffi.buffer(state))
    controller.init_at(y0, u0, *signals)
    assert bytes(controller.compiled.ffi.buffer(state)) == first
    # and a non-finite init_at falls back to it (not to the undefined zero history)
    controller.init_at(math.nan, u0, *signals)
    assert controller.status == sdpgen.contract.INPUT_FAULT
    state.status = 0
    assert bytes(controller.compiled.ffi.buffer(state)) == first


def test_reference_controller_matches_the_c_from_init(spec):
    """The Python reference controller starts at the point too: same u as the C on a run from NAME_init."""
    controller = sdpgen.build(spec)
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(spec))
    u_python = sdpgen.reference_controller(spec).replay(trace.y, trace.r, trace.u, signals=trace.signals)
    assert np.max(np.abs(u_python - trace.u)) <= 1e-9 * max(1.0, np.max(np.abs(trace.u)))


def test_fixed_init_stores_the_integers_of_the_point_as_the_twin(spec):
    controller = sdpgen.build(spec, real="fixed")
    twin = sdpgen.fixed_twin(controller)
    state = controller._state
    y0, u0, signals = start_integers(controller.program)
    program = controller.program
    assert y0 == sdpgen.fixedpoint.to_integer(spec.operating_point.y, program.slot_frac("y"), program.word) != 0
    controller.reset()
    twin.reset()
    assert controller.status == twin.status == 0
    assert [state.y[i] for i in range(len(state.y))] == twin.y == [y0] * len(twin.y)
    assert [state.u[i] for i in range(len(state.u))] == twin.u == [u0] * len(twin.u)
    for index, (name, _) in enumerate(program.design.signal_history):
        assert [getattr(state, f"signal_{name}")[i] for i in range(len(twin.sig[index]))] == twin.sig[index] == [signals[index]] * len(twin.sig[index])
    assert [[state.sdp[j][i] for i in range(spec.model.delay)] for j in range(len(twin.sdp))] == twin.sdp
    assert state.previous.divisor == twin.previous["divisor"][0]
    assert [state.previous.fbar[i] for i in range(spec.model.n)] == twin.previous["fbar"]
    assert state.r == twin.r_last
    # bit for bit through a closed loop from NAME_init (the twin on the C's own history)
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(spec))
    u_c, flags_c = controller.replay(trace.y, trace.r, trace.u, signals=trace.signals, with_status=True)
    u_twin, flags_twin = twin.replay(trace.y, trace.r, trace.u, signals=trace.signals, with_status=True)
    assert np.array_equal(u_c, u_twin) and np.array_equal(flags_c, flags_twin)
    assert np.array_equal(u_c, trace.u)
    # at rest the integer law holds u0 exactly
    controller.reset()
    r0 = sdpgen.fixedpoint.to_integer(spec.operating_point.y, program.slot_frac("r"), program.word)
    assert controller.step_integer(y0, r0, *signals) == u0


def test_monte_carlo_and_scaling_runs_start_at_the_point(singular_lag):
    """Perturbed plants start at rest at the point too: with no spread they follow the design exactly."""
    from sdpgen.analysis import monte_carlo

    result = monte_carlo(singular_lag, lambda: sdpgen.build(singular_lag), runs=3, spread=0.0, progress=None)
    assert not np.any(result.diverged)
    assert np.max(np.abs(result.y - result.y_design[None, :])) <= 1e-10
    spread = monte_carlo(singular_lag, lambda: sdpgen.reference_controller(singular_lag), runs=4, spread=0.02, progress=None)
    assert not np.any(spread.diverged) and np.all(np.abs(spread.y[:, :3] - 2.0) < 0.5)


def test_the_example_without_its_section_is_refused(tank, tmp_path):
    text = (EXAMPLES / "tank_sqrt.toml").read_text()
    path = tmp_path / "tank_sqrt.toml"
    without = re.sub(r"(?ms)^\[operating_point\]$.*?(?=^\[)", "", text)
    assert "[operating_point]\n" not in without and "[codegen]" in without
    path.write_text(without)
    with pytest.raises(sdpgen.SpecError, match=r"model.a\[0\]: zero history is not defined .*give an \[operating_point\]"):
        sdpgen.load_model(path)


PREDICTED = """
name = "predicted_tank"

[model]
n = 1
delay = 2
a = ["-1 + 0.1/sqrt(y[k-1])"]
b = 0.2

[design]
poles = [0.3, 0.3, 0.5]
future_outputs = "{mode}"

[operating_point]
y = 4.0
"""


@pytest.mark.parametrize("real", ("double", "fixed"))
@pytest.mark.parametrize("mode", ("design", "model"))
def test_predicted_outputs_start_at_the_point(mode, real, tmp_path):
    """y lags shorter than the delay: the predictions (and the design response the C stores) start at y0 too."""
    path = tmp_path / "predicted_tank.toml"
    path.write_text(PREDICTED.format(mode=mode))
    spec = sdpgen.load_model(path)
    assert spec.operating_point.u == pytest.approx(0.1 * math.sqrt(4.0) / 0.2, rel=1e-14)
    verification, trace = verify(with_real(spec, real))
    assert verification.passed, report_text(verification)
    # at rest until the step (fixed point: u0 quantised to u's format, so an integrating plant creeps)
    assert np.max(np.abs(trace.y[:12] - 4.0)) <= (1e-12 if real == "double" else 1e-7)


def test_fixed_point_outside_its_format_is_refused(tmp_path):
    text = (EXAMPLES / "tank_sqrt.toml").read_text() + '\n[codegen.fixed]\nrange_y = [0.25, 0.5]\nrange_r = [0.25, 0.5]\n'
    path = tmp_path / "tank_sqrt.toml"
    path.write_text(text.replace("[codegen]\n", '[codegen]\nreal = "fixed"\n'))
    spec = sdpgen.load_model(path)
    with pytest.raises(sdpgen.DesignError, match=r"operating_point.y: the operating point does not fit y's 32-bit fixed-point format \(expected \|y\| < 1, got 1.0\)"):
        sdpgen.pipeline.generate(spec)


@st.composite
def singular_models(draw):
    """Random models singular at zero (an a_m with c/sqrt(y[k-L])), b depending on u (u0 solved numerically)."""
    n = draw(st.integers(1, 3))
    delay = draw(st.integers(1, 3))
    coefficient = st.floats(-0.9, 0.9, allow_nan=False).map(lambda v: round(v, 3))
    a = []
    for m in range(n):
        lag = draw(st.integers(delay, delay + 2))
        a.append(f"{draw(coefficient)} + {abs(draw(coefficient)) + 0.01}/sqrt(y[k-{lag}])")
    b0 = draw(st.floats(0.3, 2.0).map(lambda v: round(v, 3)))
    b1 = round(b0 * draw(st.floats(-0.6, 0.6)), 3)  # |b1| < b0/1.2: b u0 is monotone in u0, one equilibrium
    poles = draw(st.lists(st.floats(0.0, 0.8).map(lambda v: round(v, 3)), min_size=n + delay, max_size=n + delay))
    y0 = draw(st.floats(0.5, 5.0).map(lambda v: round(v, 3)))
    return {
        "name": "random_op",
        "model": {"n": n, "delay": delay, "a": a, "b": f"{b0} + {b1}*tanh(u[k-{delay + 1}])"},
        "design": {"poles": poles},
        "operating_point": {"y": y0},
        "simulation": {"steps": 120},
    }


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mapping=singular_models())
def test_random_singular_models_follow_the_design_about_their_point(mapping):
    """Theorem 2 about the point for models never seen: the reference controller against the exact plant."""
    spec = sdpgen.spec.spec_from_mapping(mapping, "random_op.toml")
    y0 = spec.operating_point.y
    trace = sdpgen.closed_loop(sdpgen.reference_controller(spec), sdpgen.Plant.from_model(spec))
    sdpgen.testing.assert_follows_design(trace, atol=1e-8 * max(1.0, y0))
    assert trace.y[0] == pytest.approx(y0, rel=1e-12) and trace.u[0] == pytest.approx(spec.operating_point.u, rel=1e-9)


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mapping=singular_models())
def test_random_singular_models_verify_through_the_c(mapping):
    """The generated C from NAME_init at the point passes verify on models never seen."""
    verification, _ = verify(sdpgen.spec.spec_from_mapping(mapping, "random_op.toml"))
    assert verification.passed, report_text(verification)
