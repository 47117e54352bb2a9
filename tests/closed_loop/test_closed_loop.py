"""Closed loop through the generated C: Theorem 2, and the reference controller on the same history."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import sdpgen
from sdpgen import load_model
from sdpgen.pipeline import generate
from sdpgen.verify import verify
from sdpgen.spec import spec_from_mapping, with_real
from sdpgen.testing import assert_follows_design
from tests.conftest import EXAMPLES


@pytest.mark.parametrize(
    "example, real",
    [("paper_example", "double"), ("paper_deadbeat", "double"), ("paper_example_float", "float")],
)
def test_paper_examples_follow_the_design(example, real, workdir):
    model = sdpgen.load_model(EXAMPLES / f"{example}.toml")
    assert model.codegen.real == real
    verification, trace = verify(model, workdir)
    assert verification.passed, verification
    bound = 1e-9 if real == "double" else 1e-4
    assert_follows_design(trace, atol=bound * max(1.0, float(np.max(np.abs(trace.r)))))
    # the run is not trivial: the output reaches every command level
    assert trace.y[-1] == pytest.approx(0.5, abs=1e-3)
    assert np.max(trace.y) == pytest.approx(2.0, abs=0.2)


def test_deadbeat_output_is_the_command_delayed(workdir):
    model = sdpgen.load_model(EXAMPLES / "paper_deadbeat.toml")
    trace = sdpgen.closed_loop(sdpgen.build(model, workdir=workdir), sdpgen.Plant.from_model(model))
    assert np.max(np.abs(trace.y[3:] - trace.r[:-3])) < 1e-12


def test_float_build_of_the_double_example_also_passes(workdir):
    spec = with_real(load_model(EXAMPLES / "paper_example.toml"), "float")
    verification, _ = verify(spec, workdir)
    assert verification.real == "float"
    assert verification.passed, verification
    # float really is float: its error is far above double round-off
    assert verification.max_u_error > 1e-9


def test_reference_controller_alone_follows_the_design():
    model = sdpgen.load_model(EXAMPLES / "paper_example.toml")
    trace = sdpgen.closed_loop(sdpgen.reference_controller(model), sdpgen.Plant.from_model(model))
    assert_follows_design(trace, atol=1e-9)


def test_zero_history_divisor_is_b_with_zero_signals():
    model = sdpgen.load_model(EXAMPLES / "paper_example.toml")
    twin = sdpgen.reference_controller(model)
    assert twin._previous[2] == 2.5
    controller = sdpgen.build(model)
    state = controller._state
    assert state.previous.divisor == 2.5
    # rows a1, a2, a3, b of the SDP history: the SDPs with every signal zero
    assert [list(row) for row in state.sdp] == [[-0.7] * 3, [0.0] * 3, [-0.8] * 3, [2.5] * 3]


def test_mismatched_plant_leaves_the_design_but_c_and_python_agree_on_replay(workdir):
    # Replay: the reference controller is fed the C run's own history, so the
    # two agree step by step even when the plant does not follow the design.
    model = sdpgen.load_model(EXAMPLES / "paper_example.toml")
    plant_model = spec_from_mapping(
        {
            "name": "mismatch",
            "model": {"n": 3, "delay": 3, "a": ["0.22*y[k-3] - 0.7", "0.3*y[k-4]*u[k-5]", "-1.2*y[k-5] - 0.8"], "b": "0.1*atan(u[k-4]) + 2.6"},
            "design": {"poles": [0.2, 0.2, "0.5+0.4j", "0.5-0.4j", 0.7, 0.7]},
        }
    )
    controller = sdpgen.build(model, workdir=workdir)
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(plant_model), reference=[(0, 0.0), (10, 1.0)], steps=100)
    u_python = sdpgen.reference_controller(model).replay(trace.y, trace.r, trace.u)
    assert np.max(np.abs(u_python - trace.u)) < 1e-10
    # and the C replays its own run exactly
    assert np.array_equal(controller.replay(trace.y, trace.r, trace.u), trace.u)
    # with mismatch the loop does not match the design to round-off
    with pytest.raises(AssertionError, match="left the design response"):
        assert_follows_design(trace, atol=1e-4)


# ---------------------------------------------------------------- property test over random SDP models

BOUNDED_Y = ["sin(y[k-{L}])", "tanh(y[k-{L}])", "exp(-y[k-{L}]**2)", "atan(y[k-{L}])", "y[k-{L}]/(1 + y[k-{L}]**2)"]
BOUNDED_U = ["sin(u[k-{M}])", "tanh(u[k-{M}])", "atan(u[k-{M}])", "u[k-{M}]/(1 + u[k-{M}]**2)", "exp(-u[k-{M}]**2)"]


@st.composite
def sdp_term(draw, tau, largest=0.3):
    lag_y = draw(st.integers(tau, tau + 3))
    lag_u = draw(st.integers(tau + 1, tau + 4))
    kind = draw(st.sampled_from(["y", "u", "product"]))
    if kind == "y":
        body = draw(st.sampled_from(BOUNDED_Y)).format(L=lag_y)
    elif kind == "u":
        body = draw(st.sampled_from(BOUNDED_U)).format(M=lag_u)
    else:
        body = draw(st.sampled_from(BOUNDED_Y)).format(L=lag_y) + "*" + draw(st.sampled_from(BOUNDED_U)).format(M=lag_u)
    coefficient = draw(st.floats(-largest, largest, allow_nan=False).map(lambda c: round(c, 3)))
    return f"{coefficient}*{body}"


@st.composite
def sdp_expression(draw, tau, constant_range):
    constant = round(draw(st.floats(*constant_range, allow_nan=False)), 3)
    terms = draw(st.lists(sdp_term(tau), min_size=0, max_size=2))
    return " + ".join([repr(constant)] + terms)


@st.composite
def poles(draw, count):
    result: list = []
    while len(result) < count:
        if count - len(result) >= 2 and draw(st.booleans()):
            radius = draw(st.floats(0.0, 0.8))
            angle = draw(st.floats(0.1, 3.0))
            re, im = round(radius * math.cos(angle), 4), round(radius * math.sin(angle), 4)
            if im != 0 and abs(complex(re, im)) <= 0.8:
                result += [f"{re}{im:+}j", f"{re}{-im:+}j"]
                continue
        result.append(round(draw(st.floats(-0.8, 0.8)), 4))
    return result


@st.composite
def random_models(draw):
    n = draw(st.integers(1, 4))
    tau = draw(st.integers(1, 5))
    a = [draw(sdp_expression(tau, (-0.5, 0.5))) for _ in range(n)]
    sign = draw(st.sampled_from([1, -1]))
    b_constant = sign * round(draw(st.floats(1.3, 2.5)), 3)
    # Every bounded function above is within +-pi/2 (products within (pi/2)^2),
    # so two terms of |coefficient| <= 0.15 keep |b| >= 1.3 - 0.75 > 0.5 everywhere.
    b_terms = draw(st.lists(sdp_term(tau, largest=0.15), max_size=2))
    b = " + ".join([repr(b_constant)] + b_terms)
    return {
        "name": "random_model",
        "model": {"n": n, "delay": tau, "a": a, "b": b},
        "design": {"poles": draw(poles(n + tau))},
        "simulation": {"steps": 80, "reference": [[0, 0.0], [5, 1.0], [40, -0.5]]},
    }


@pytest.mark.slow
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(mapping=random_models())
def test_random_sdp_models_meet_the_double_bounds_through_c(mapping, workdir):
    spec = spec_from_mapping(mapping, "random.toml")
    verification, trace = verify(spec, workdir)
    assert verification.min_abs_b >= 0.5
    assert verification.max_y_error <= verification.y_bound, (mapping, verification)
    assert verification.max_u_error <= verification.u_bound, (mapping, verification)
    assert verification.passed
    # the loop really moved
    assert np.max(np.abs(trace.y)) > 0.5


def test_verification_fails_when_the_loop_breaks_down(workdir):
    # b{chi_{k+1}} = 1 - y[k] vanishes at the set point y = 1 that a deadbeat
    # design reaches: pole assignability (Theorem 1) fails and so does the check.
    spec = spec_from_mapping(
        {
            "name": "breaks",
            "model": {"n": 1, "delay": 1, "a": ["-0.5"], "b": "1 - y[k-1]"},
            "design": {"poles": [0, 0]},
            "simulation": {"steps": 60},
        }
    )
    verification, _ = verify(spec, workdir)
    assert not verification.passed
    assert verification.min_abs_b < 1e-6


def test_linear_model_through_c_matches_captain_pipdemo1(workdir):
    # Constant parameters: the generated controller is the linear PIP law.
    spec = spec_from_mapping(
        {
            "name": "pipdemo1",
            "model": {"n": 1, "delay": 2, "a": [-0.8], "b": 2},
            "design": {"poles": [0.6, 0.7, 0.7]},
        }
    )
    verification, _ = verify(spec, workdir)
    assert verification.passed, verification
    source = generate(spec).source
    # f0 = 0.067, g1 = -0.2, k_I = 0.018, folded into constants:
    # fbar0 = b f0 = 0.134, bg1 = b g1 = -0.4, D(1) = b k_I = 0.036
    gains = source.split("static inline void pipdemo1_gains(", 1)[1].split("\n}\n", 1)[0]
    assert "const pipdemo1_real" not in gains  # nothing left to compute at run time
    assert "sample->gains.fbar[0] = 0.13400000000000" in gains
    assert "sample->gains.bg[0] = -0.39999999999999" in gains or "sample->gains.bg[0] = -0.40000000000000" in gains
    assert "0.036000000000000" in source


def test_large_model_n10_tau10(workdir):
    poles = [round(0.05 * i - 0.45, 3) for i in range(20)]
    spec = spec_from_mapping(
        {
            "name": "large",
            "model": {
                "n": 10,
                "delay": 10,
                "a": ["0.1*sin(y[k-10])", "0.05*tanh(u[k-11])", "0.1*y[k-12]/(1 + y[k-12]**2)", "0.02",
                      "-0.03*exp(-y[k-10]**2)", "0.01*atan(u[k-13])", "0.02*sin(y[k-11])*tanh(u[k-12])", "0.01",
                      "0.01*cos(y[k-14])", "-0.02"],
                "b": "1 + 0.2*atan(u[k-11])",
            },
            "design": {"poles": poles},
            "simulation": {"steps": 150},
        }
    )
    verification, _ = verify(spec, workdir)
    assert verification.passed, verification


@pytest.mark.parametrize("real", ["double", "float"])
def test_every_function_of_the_expression_language_through_c(real, workdir):
    spec = spec_from_mapping(
        {
            "name": "all_functions",
            "model": {
                "n": 2,
                "delay": 2,
                "a": [
                    "0.1*sin(y[k-2])*tanh(u[k-3]) - 0.4 + pi/10 + 0.05*cos(u[k-4]) + 0.01*tan(0.3*tanh(y[k-3]))",
                    "exp(-y[k-3]**2)*0.2 + abs(u[k-4])/(1 + u[k-4]**2) + 0.02*sinh(tanh(y[k-2])) + 0.01*asin(tanh(u[k-3]))",
                ],
                "b": (
                    "1.5 + 0.2*atan2(y[k-2], 1 + y[k-3]**2) + 0.1*min(u[k-3], 1) - 0.1*max(sqrt(1 + y[k-2]**2), cosh(0.1*u[k-3]), 1)"
                    " + 0.05*(1 + y[k-2]**2)**0.25 + 0.01*log(2 + y[k-4]**2) + 0.01*acos(tanh(y[k-3])) + 0.01*atan(u[k-3])"
                ),
            },
            "design": {"poles": [0.5, "0.3+0.3j", "0.3-0.3j", 0.1]},
            "codegen": {"real": real},
        }
    )
    verification, _ = verify(spec, workdir)
    assert verification.passed, verification
