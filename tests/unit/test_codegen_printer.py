"""The C printer, the templates and code generation's errors, in Python."""

from __future__ import annotations

import jinja2
import pytest
import sympy as sp

import sdpgen
from sdpgen.codegen import CPrinter, environment
from sdpgen.spec import spec_from_mapping

from tests.helpers.models import MIXED


def test_printer_refuses_unknown_functions_and_unmapped_symbols():
    x = sp.Symbol("x", real=True)
    printer = CPrinter("double", {x: "x"})
    with pytest.raises(Exception, match="foo"):
        printer.doprint(sp.Function("foo")(x))
    with pytest.raises(KeyError, match="z"):
        printer.doprint(sp.Symbol("z") + x)


def test_printer_literals_round_trip_and_powers():
    x = sp.Symbol("x", real=True)
    double = CPrinter("double", {x: "x"})
    single = CPrinter("float", {x: "x"})
    for value in (0.1, -2.5e-300, 1.0 / 3.0, 123456789.123):
        assert float(double.literal(value)) == value
    assert single.literal(0.1) == "0.10000000000000001f"
    assert double.doprint(sp.pi * x) == "3.1415926535897931*x"
    assert double.doprint(x**2) == "(x*x)"
    assert double.doprint(x**-2) == "(1.0/(x*x))"
    assert double.doprint(sp.Integer(2) ** 64 * x) == "1.8446744073709552e+19*x"
    assert single.doprint(sp.sin(x) + sp.Abs(x)) in ("fabsf(x) + sinf(x)", "sinf(x) + fabsf(x)")
    assert double.doprint(sp.sqrt(x)) == "sqrt(x)"


def test_templates_use_strict_undefined():
    with pytest.raises(jinja2.UndefinedError):
        environment().from_string("{{ missing }}").render()


def test_an_sdp_without_a_c_form_is_a_design_error():
    from dataclasses import replace

    from sdpgen.codegen import generate_floating_sources
    from sdpgen.pipeline import design_spec

    design = design_spec(spec_from_mapping(MIXED, "mixed.toml"))
    stored = replace(design.sdps[0], fresh_value=sp.Function("foo")(sp.Symbol("y[k]", real=True)))
    with pytest.raises(sdpgen.DesignError, match=r"^mixed.toml: model: an SDP has no C99 form"):
        generate_floating_sources(replace(design, sdps=(stored,) + design.sdps[1:]))


def test_the_printer_refuses_functions_outside_the_registry():
    import sympy as sp
    from sympy.printing.codeprinter import PrintMethodNotImplementedError

    x = sp.Symbol("x", real=True)
    printer = CPrinter("double", {x: "x"}, {"table0": "m_table0"})
    assert sorted(printer.doprint(sp.Function("table0")(x) + sp.atan(x)).split(" + ")) == ["atan(x)", "m_table0(x)"]
    with pytest.raises(PrintMethodNotImplementedError, match="floor is not in the function registry"):
        printer.doprint(sp.floor(x))


@pytest.mark.parametrize("name", sorted(__import__("sdpgen.expr.functions", fromlist=["FUNCTIONS"]).FUNCTIONS))
def test_every_registered_function_reaches_every_consumer(name):
    # one registry entry is all a function needs: the parser, the SymPy model, the
    # numeric evaluator, the batched plants and both C printers read it
    import math

    import numpy as np
    import sympy as sp

    from sdpgen.design import signal_symbol, to_sympy
    from sdpgen.expr import FUNCTIONS, compile_numeric, parse_expression

    entry = FUNCTIONS[name]
    # arguments y[k-1] - 0.75, y[k-2] - 0.5, ...: 0.25, 0.5, ... with every y = 1, and no SymPy folding
    values = [0.25 * (i + 1) for i in range(entry.min_args)]
    arguments = ", ".join(f"y[k-{i + 1}] - {1.0 - v!r}" for i, v in enumerate(values))
    tree = parse_expression(f"{name}({arguments})", "f.toml", "model.b")
    value = compile_numeric(tree)(lambda signal, lag: 1.0)
    assert math.isclose(value, entry.strict(*values))
    assert np.allclose(entry.vector(*(np.array([v]) for v in values)), value)
    symbolic = to_sympy(tree)
    assert symbolic.atoms(getattr(sp, entry.sympy)) or entry.name == "sqrt"  # SymPy writes sqrt as a power
    names = {signal_symbol("y", i + 1): f"y{i + 1}" for i in range(entry.min_args)}
    for real in ("double", "float"):
        assert "y1" in CPrinter(real, names).doprint(symbolic)
    assert float(sp.N(symbolic.subs({symbol: 1.0 for symbol in names}))) == pytest.approx(value)
