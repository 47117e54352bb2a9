"""Analysis without a C compiler: linear PIP (CAPTAIN), model-file text, linearize, the example library's files."""

from __future__ import annotations

import math
import random
import tomllib
from dataclasses import replace

import numpy as np
import pytest
import sympy as sp

import sdpgen
from sdpgen.analysis import equilibrium_input, model_file_text
from sdpgen.design import characteristic_polynomial, pole_assignment
from sdpgen.errors import DesignError
from sdpgen.expr import compile_numeric
from sdpgen.linear import nmss, pip, pipcl
from sdpgen.spec import spec_from_mapping

from tests.conftest import EXAMPLES, FIGURES
from tests.helpers.cli import sdpgen_cli


# ---------------------------------------------------------------- linear PIP


def test_pipdemo1():
    v = pip([-0.8], [0, 2], [0.6, 0.7, 0.7])
    assert v == pytest.approx([0.067, -0.2, -0.018], abs=1e-12)
    numerator, denominator = pipcl([-0.8], [0, 2], v)
    assert np.sort(np.roots(denominator).real) == pytest.approx([0.6, 0.7, 0.7], abs=1e-6)
    assert numerator == pytest.approx([0, 0, 0.036, 0], abs=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_pip_places_the_nmss_eigenvalues_including_zeros(seed):
    rng = random.Random(seed)
    n, m = rng.randint(1, 3), rng.randint(1, 4)
    a = [rng.uniform(-1, 1) for _ in range(n)]
    b = [rng.uniform(0.2, 1.0) for _ in range(m)]  # several numerator terms: zeros
    poles = [rng.uniform(-0.8, 0.8) for _ in range(n + m - 2)] + [0.3 + 0.2j, 0.3 - 0.2j] if n + m >= 2 else [0.5]
    v = pip(a, b, poles)
    F, g = nmss(a, b)
    eigenvalues = np.linalg.eigvals(F - np.outer(g, v))
    assert np.sort_complex(eigenvalues) == pytest.approx(np.sort_complex(np.array(poles, dtype=complex)), abs=1e-6)
    # pipcl's denominator has the same roots
    _, denominator = pipcl(a, b, v)
    assert denominator == pytest.approx(np.r_[1.0, characteristic_polynomial(poles)], abs=1e-10)


@pytest.mark.parametrize("n, tau", [(1, 1), (2, 3), (3, 3), (4, 2)])
def test_constant_sdps_give_the_linear_pip_gains(n, tau):
    rng = random.Random(10 * n + tau)
    a = [rng.uniform(-1, 1) for _ in range(n)]
    b = rng.uniform(0.5, 2)
    poles = [rng.uniform(-0.8, 0.8) for _ in range(n + tau)]
    v = pip(a, [0.0] * (tau - 1) + [b], poles)
    d = [sp.Float(c) for c in characteristic_polynomial(poles)]
    solution = pole_assignment(n, tau, lambda m, s: sp.Float(a[m - 1]), lambda s: sp.Float(b), d)
    values = {}
    for assignment in solution.assignments:
        values[assignment.target] = assignment.value.xreplace(values)
    f = [float(values[symbol]) / b for symbol in solution.fbar]
    g = [float(values[symbol]) / b for symbol in solution.bg]
    assert list(v) == pytest.approx(f + g + [-float(solution.dc_gain) / b], rel=1e-9, abs=1e-12)


def test_linearize_errors_are_one_line(tmp_path):
    result = sdpgen_cli("linearize", str(EXAMPLES / "ventilation_fan.toml"), "--at", "u=1")
    assert result.returncode == 2 and "--at: expected y=Y[,u=U]" in result.stderr and "Traceback" not in result.stderr
    result = sdpgen_cli("linearize", str(EXAMPLES / "ventilation_fan.toml"), "--at", "y=abc,u=1")
    assert result.returncode == 2 and "not a number" in result.stderr


def test_model_file_text_round_trips():
    model = sdpgen.load_model(EXAMPLES / "scheduled_fan.toml")
    again = spec_from_mapping(tomllib.loads(model_file_text(model)), "again.toml")
    assert again.model == model.model and again.design == model.design and again.simulation == model.simulation


def test_model_file_text_keeps_the_fixed_point_options():
    model = sdpgen.load_model(EXAMPLES / "paper_example_q.toml")
    model = replace(model, codegen=replace(model.codegen, fixed=replace(model.codegen.fixed, ranges=(("y", (-3.0, 3.0)),), montecarlo_runs=5)))
    again = spec_from_mapping(tomllib.loads(model_file_text(model)), "again.toml")
    assert again.codegen == model.codegen


def test_higher_order_example_is_large_enough():
    model = sdpgen.load_model(EXAMPLES / "higher_order.toml")
    assert model.model.n >= 4 and model.model.delay >= 4


def test_paper_figures_and_linear_pip_findings_exist():
    for name in ("fig5_paper.png", "fig6_paper_sdps.png", "linear_pip.png", "montecarlo_paper.png"):
        assert (FIGURES / name).stat().st_size > 10_000
    findings = (FIGURES / "linear_pip.md").read_text()
    assert "| y0 = 1 |" in findings


def test_linearize_finds_the_equilibrium_input_when_u_is_not_given(tmp_path):
    result = sdpgen_cli("linearize", str(EXAMPLES / "paper_example.toml"), "--at", "y=1")
    assert result.returncode == 0, result.stderr
    linear = spec_from_mapping(tomllib.loads(result.stdout), "linear.toml")
    # a_2 = 0.3 y0 u0 at the equilibrium input u0 = -0.7013149925...
    assert compile_numeric(linear.model.a[1])(lambda name, lag: 0.0) == pytest.approx(0.3 * -0.7013149925043745, rel=1e-12)


# linearize solves u0 with the operating point's solver: a logarithmic grid to 1e6 within the input
# limits, poles are not roots, and the root must be unique. The old linear grid on [-100, 100] took
# the first sign change it met; each case below is one it got wrong.


def test_linearize_finds_an_equilibrium_input_beyond_100():
    # paper example at y0 = 3, by hand: 3 = -(0.2*3 - 0.7) 3 - 0.3*3*u 3 - (-1.2*3 - 0.8) 3 + (0.1 atan u + 2.5) u,
    # i.e. 10.5 - 0.2 u + 0.1 u atan(u) = 0: positive for every u <= 0, one root near 242 (was: no input in [-100, 100])
    result = sdpgen_cli("linearize", str(EXAMPLES / "paper_example.toml"), "--at", "y=3")
    assert result.returncode == 0, result.stderr
    linear = spec_from_mapping(tomllib.loads(result.stdout), "linear.toml")
    u0 = compile_numeric(linear.model.a[1])(lambda name, lag: 0.0) / (0.3 * 3.0)
    assert 100.0 < u0 < 1000.0
    assert abs(10.5 - 0.2 * u0 + 0.1 * u0 * math.atan(u0)) < 1e-9


def test_linearize_refuses_an_ambiguous_equilibrium_input():
    # short_lag_prediction at y0 = 10: -6 - 10 sin(u) + (1 + 0.2 sin 10) u = 0 has seven roots (was: the lowest, -2.218)
    result = sdpgen_cli("linearize", str(EXAMPLES / "short_lag_prediction.toml"), "--at", "y=10")
    assert result.returncode == 2 and result.stdout == "" and "Traceback" not in result.stderr
    assert result.stderr.count("\n") == 1
    assert "short_lag_prediction.toml: --at: the equilibrium input at y = 10.0 is not unique" in result.stderr
    assert "got 7: -2.21815, -0.727241, 3.43945" in result.stderr and "give u" in result.stderr
    chosen = sdpgen_cli("linearize", str(EXAMPLES / "short_lag_prediction.toml"), "--at", "y=10,u=-2.21815")
    assert chosen.returncode == 0, chosen.stderr


def test_linearize_does_not_take_a_pole_for_the_equilibrium_input():
    # 1 = 0.5*1 + u/(u + 3.05): the root is u = 3.05; the residual also changes sign at the pole -3.05 (was: -3.05)
    spec = spec_from_mapping({
        "name": "pole", "model": {"n": 1, "delay": 1, "a": [-0.5], "b": "1/(u[k-2] + 3.05)"}, "design": {"poles": [0.5, 0.5]},
    }, "pole.toml")
    assert equilibrium_input(spec, 1.0) == pytest.approx(3.05, rel=1e-12)


def test_linearize_searches_within_the_input_limits():
    # the paper example's only equilibrium input at y0 = 3 is near 242: with u_max = 100 the controller cannot hold it
    paper = sdpgen.load_model(EXAMPLES / "paper_example.toml")
    limited = replace(paper, codegen=replace(paper.codegen, u_min=-100.0, u_max=100.0))
    with pytest.raises(DesignError, match=r"paper_example\.toml: --at: no equilibrium input at y = 3\.0 \(expected an input u0 in \[-100, 100\]"):
        equilibrium_input(limited, 3.0)
    assert equilibrium_input(limited, 1.0) == equilibrium_input(paper, 1.0)
