"""The function registry's entries through the fixed-point consumers, and sign()'s semantics everywhere."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

import sdpgen
from sdpgen.codegen import CPrinter, generate_fixed_sources
from sdpgen.design import signal_symbol, to_sympy
from sdpgen.expr import FUNCTIONS, compile_numeric, parse_expression
from sdpgen.fixedpoint import FixedTwin
from sdpgen.pipeline import fixed_spec
from sdpgen.spec import spec_from_mapping


def _fixed_model(name: str) -> dict:
    """b = 1 + 0.1*f(...) with arguments that move with y, in a short fixed-point run."""
    entry = FUNCTIONS[name]
    arguments = ", ".join(f"0.5 + 0.25*y[k-{i + 1}]" for i in range(entry.min_args))
    return {
        "name": "f",
        "model": {"n": 2, "delay": 1, "a": ["-0.5", "0.1"], "b": f"1 + 0.1*{name}({arguments})"},
        "design": {"poles": [0.3, 0.2, 0.1]},
        "codegen": {"real": "fixed"},
        "simulation": {"steps": 40, "reference": [[0, 0.0], [5, 1.0], [20, -1.0]]},
    }


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_every_registered_function_reaches_the_fixed_point_consumers(name):
    # lowering, formats, plans, the twin and the fixed-point C printer all read the registry
    spec = spec_from_mapping(_fixed_model(name), "f.toml")
    program = fixed_spec(spec)
    if not FUNCTIONS[name].tabulated:  # exact or two-argument: a node kind of its own, named as the function
        assert name in {node.kind for node in program.nodes}
    sources = generate_fixed_sources(program)
    assert "f_step(" in sources.source
    twin = FixedTwin(spec, program)
    u = [twin.step(0.1 * k, 1.0) for k in range(5)]
    assert all(math.isfinite(value) for value in u)


@pytest.mark.parametrize("value, expected", [(2.5, 1.0), (-1e-300, -1.0), (0.0, 0.0), (-0.0, 0.0), (math.inf, 1.0), (-math.inf, -1.0)])
def test_sign_in_the_numeric_and_batched_evaluators(value, expected):
    tree = parse_expression("sign(y[k-1])", "f.toml", "model.b")
    assert compile_numeric(tree)(lambda signal, lag: value) == expected
    assert FUNCTIONS["sign"].vector(np.array([value]))[0] == expected
    symbolic = to_sympy(tree)
    assert symbolic.atoms(sp.sign)
    if math.isfinite(value):
        assert float(symbolic.subs(signal_symbol("y", 1), value)) == expected


def test_sign_of_nan_is_nan_and_constants_fold():
    tree = parse_expression("sign(y[k-1])", "f.toml", "model.b")
    assert math.isnan(compile_numeric(tree)(lambda signal, lag: math.nan))
    assert math.isnan(FUNCTIONS["sign"].vector(np.array([math.nan]))[0])
    assert compile_numeric(parse_expression("2 + sign(-3) + sign(0)", "f.toml", "model.b"))(lambda signal, lag: 0.0) == 1.0


@pytest.mark.parametrize("real, suffix", [("double", ""), ("float", "f")])
def test_sign_prints_as_two_comparisons_passing_zero_and_nan_through(real, suffix):
    x = sp.Symbol("x", real=True)
    text = CPrinter(real, {x: "x"}).doprint(sp.sign(x))
    assert text == f"(((x) > 0.0{suffix}) ? 1.0{suffix} : (((x) < 0.0{suffix}) ? -1.0{suffix} : (x)))"
    assert "copysign" not in text and "sign(" not in text


def test_sign_lowers_to_its_own_node_and_plan():
    from sdpgen.fixedpoint.rules import SignPlan

    program = fixed_spec(spec_from_mapping(_fixed_model("sign"), "f.toml"))
    signs = [index for index, node in enumerate(program.nodes) if node.kind == "sign"]
    assert len(signs) == 1 and program.tables[signs[0]] is None  # exact: no lookup table
    plan = program.plans[signs[0]]
    assert isinstance(plan, SignPlan) and plan.one == 1 << program.fracs[signs[0]]
    assert plan.one <= program.limit  # 1 fits the format exactly


def test_sign_is_refused_with_the_wrong_arity():
    with pytest.raises(sdpgen.SpecError, match=r"function 'sign' takes 1 argument\(s\), got 2"):
        parse_expression("sign(y[k-1], 2)", "f.toml", "model.b")
