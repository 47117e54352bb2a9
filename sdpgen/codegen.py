"""The codegen stage: a :class:`~sdpgen.design.Design` becomes C99 source text.

Three layers, as in SymPy's own codegen:

* the printer (:class:`CPrinter`) turns one SymPy expression into C text,
  with round-trip literals, ``f``-suffixed literals and functions for float,
  and a fixed mapping of symbols to C names;
* the routine layer (:func:`controller_routine`) decides the C program: state
  fields, the ordered statements of ``NAME_step`` (after common-subexpression
  elimination), and the zero-history initial values;
* the templates in ``templates/`` only lay the pre-formatted strings out.

Output depends only on the design and the package version: no timestamps, no
hash-order iteration.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import jinja2
import sympy as sp
from sympy.codegen.ast import float32, float64, real
from sympy.printing.c import C99CodePrinter

from . import __version__
from .design import R_SYMBOL, Design
from .expr import format_expression
from .model import signal_symbol

__all__ = ["CPrinter", "StateField", "Statement", "Routine", "GeneratedSources", "controller_routine", "generate_sources"]

# Integer constants up to this magnitude print as integers; larger ones as reals
# (a C integer literal could overflow, and a float cannot hold them exactly).
_MAX_INTEGER_LITERAL = 2**24
# Integer powers up to this exponent print as repeated multiplication.
_MAX_UNROLLED_POWER = 4


class CPrinter(C99CodePrinter):
    """C99 printer with round-trip literals and an explicit symbol-to-C mapping.

    Parameters
    ----------
    real_type : {"double", "float"}
        The C floating type; "float" prints ``f``-suffixed literals and
        ``sinf``-style functions.
    names : dict
        C text for every SymPy symbol that may appear. An unmapped symbol or an
        unknown function is an error, never a comment.
    """

    def __init__(self, real_type: str, names: dict[sp.Symbol, str]):
        settings = {
            "strict": True,
            "math_macros": {},
            "type_aliases": {real: float32 if real_type == "float" else float64},
        }
        super().__init__(settings)
        self.real_type = real_type
        self.names = names

    def literal(self, value: float) -> str:
        """A real literal that round-trips: 17 significant digits (plus ``f`` for float)."""
        if value != value or value in (float("inf"), float("-inf")):
            raise ValueError(f"cannot print a non-finite constant {value!r}")
        text = f"{value:.17g}"
        if "e" not in text and "." not in text:
            text += ".0"
        return text + ("f" if self.real_type == "float" else "")

    def _print_Float(self, expr: sp.Float) -> str:
        return self.literal(float(expr))

    def _print_Integer(self, expr: sp.Integer) -> str:
        value = int(expr)
        if abs(value) <= _MAX_INTEGER_LITERAL:
            return str(value)
        return self.literal(float(value))

    def _print_Rational(self, expr: sp.Rational) -> str:
        return self.literal(float(expr))

    def _print_NumberSymbol(self, expr: sp.Expr) -> str:
        return self.literal(float(expr))

    _print_Pi = _print_NumberSymbol
    _print_Exp1 = _print_NumberSymbol
    _print_EulerGamma = _print_NumberSymbol
    _print_GoldenRatio = _print_NumberSymbol
    _print_Catalan = _print_NumberSymbol

    def _print_Symbol(self, expr: sp.Symbol) -> str:
        try:
            return self.names[expr]
        except KeyError:
            raise KeyError(f"no C name for symbol {expr.name!r}") from None

    def _print_Pow(self, expr: sp.Pow) -> str:
        exponent = expr.exp
        if exponent.is_Integer and 1 <= abs(int(exponent)) <= _MAX_UNROLLED_POWER:
            base = self.parenthesize(expr.base, 100)  # always parenthesise a compound base
            product = "*".join([base] * abs(int(exponent)))
            if int(exponent) > 0:
                return product if int(exponent) == 1 else f"({product})"
            return f"({self.literal(1.0)}/({product}))"
        if exponent.is_Integer and int(exponent) == 0:
            return self.literal(1.0)
        return super()._print_Pow(expr)


@dataclass(frozen=True)
class StateField:
    """One member of ``NAME_state``."""

    declaration: str  # e.g. "paper_example_real y[3]"
    comment: str  # why it is stored


@dataclass(frozen=True)
class Statement:
    """One C statement of ``NAME_step`` and an optional comment line before it."""

    code: str
    comment: str = ""


@dataclass(frozen=True)
class Routine:
    """Everything the templates lay out, as pre-formatted strings."""

    name: str
    guard: str
    version: str
    real_type: str
    summary: tuple[str, ...]  # header comment lines describing the model and design
    state_fields: tuple[StateField, ...]
    init_statements: tuple[str, ...]
    step_statements: tuple[Statement, ...]


@dataclass(frozen=True)
class GeneratedSources:
    """The generated files, in memory."""

    name: str
    header_name: str
    header: str
    source_name: str
    source: str
    cdef: str  # declarations for cffi's cdef (no preprocessor lines)


def _comment_safe(text: str) -> str:
    return text.replace("*/", "* /")


def _signal_name(name: str, lag: int) -> str:
    """C text of ``name[k-lag]``: the step's argument for y[k], else the history array."""
    return name if lag == 0 else f"s->{name}[{lag - 1}]"


def controller_routine(design: Design) -> Routine:
    """Lay out the C program of ``design``: state, statements, initial values."""
    model = design.model
    n, tau = model.n, model.delay
    printer_names: dict[sp.Symbol, str] = {R_SYMBOL: "r"}

    fields: list[StateField] = []
    init: list[str] = []
    real_name = f"{model.name}_real"

    def add_field(member: str, size: int, comment: str, initial: list[str]) -> None:
        suffix = f"[{size}]" if size else ""
        fields.append(StateField(f"{real_name} {member}{suffix}", comment))
        if size:
            for index, value in enumerate(initial):
                init.append(f"s->{member}[{index}] = {value};")
        else:
            init.append(f"s->{member} = {initial[0]};")

    # Placeholder printer for the literals of the initial values.
    literal = CPrinter(model.real, {}).literal

    add_field("y", design.y_history, f"past outputs y[k-1] .. y[k-{design.y_history}]", [literal(0.0)] * design.y_history)
    add_field("u", design.u_history, f"past applied inputs u[k-1] .. u[k-{design.u_history}]", [literal(0.0)] * design.u_history)
    for lag in range(0, design.y_history + 1):
        printer_names[signal_symbol("y", lag)] = _signal_name("y", lag)
    for lag in range(1, design.u_history + 1):
        printer_names[signal_symbol("u", lag)] = _signal_name("u", lag)

    for stored in design.sdps:
        printer_names[stored.fresh] = stored.fresh.name
        if stored.history:
            label = stored.sdp.label
            add_field(
                label,
                len(stored.history),
                f"{label} at chi[k+{tau}] of the last {len(stored.history)} samples, newest first (shift reuse)",
                [literal(stored.at_zero)] * len(stored.history),
            )
            for index, symbol in enumerate(stored.history):
                printer_names[symbol] = f"s->{label}[{index}]"

    fbar_prev = [prev for prev, _ in design.previous[:n]]
    bg_prev = [prev for prev, _ in design.previous[n : n + tau - 1]]
    add_field("fbar", n, "previous sample's fbar_i = b_tau f_i", [literal(v) for v in design.initial_previous[:n]])
    if tau > 1:
        add_field("bg", tau - 1, "previous sample's b(tau-i) gbar_i = b_tau g_i", [literal(v) for v in design.initial_previous[n : n + tau - 1]])
    add_field("divisor", 0, "previous sample's b_tau{chi[k+tau]}", [literal(design.initial_previous[-1])])
    for index, symbol in enumerate(fbar_prev):
        printer_names[symbol] = f"s->fbar[{index}]"
    for index, symbol in enumerate(bg_prev):
        printer_names[symbol] = f"s->bg[{index}]"
    printer_names[design.previous[-1][0]] = "s->divisor"
    for assignment in design.assignments:
        printer_names[assignment.target] = assignment.target.name

    # The per-sample program before CSE: fresh SDPs, gains, divisor, numerator.
    divisor_symbol = sp.Symbol("divisor", real=True)
    numerator_symbol = sp.Symbol("numerator", real=True)
    printer_names[divisor_symbol] = "divisor"
    printer_names[numerator_symbol] = "numerator"
    program: list[tuple[sp.Symbol, sp.Expr, str]] = []
    for stored in design.sdps:
        program.append((stored.fresh, stored.fresh_value, f"{stored.sdp.label} at chi[k+{tau}]: {_comment_safe(format_expression(stored.sdp.tree))} shifted by {tau}"))
    for assignment in design.assignments:
        program.append((assignment.target, assignment.value, ""))
    program.append((divisor_symbol, design.divisor, ""))
    program.append((numerator_symbol, design.numerator, ""))

    temporaries, reduced = sp.cse(
        [value for _, value, _ in program],
        symbols=sp.numbered_symbols("t"),
        order="canonical",
    )
    temporary_values = dict(temporaries)
    for symbol, _ in temporaries:
        printer_names[symbol] = symbol.name

    printer = CPrinter(model.real, printer_names)
    statements: list[Statement] = []
    emitted: set[sp.Symbol] = set()

    def emit_temporaries(expression: sp.Expr) -> None:
        # A temporary is emitted just before its first use, after what it needs.
        for symbol in sorted(expression.free_symbols, key=_temporary_order):
            if symbol in temporary_values and symbol not in emitted:
                emit_temporaries(temporary_values[symbol])
                emitted.add(symbol)
                statements.append(Statement(f"const {real_name} {symbol.name} = {printer.doprint(temporary_values[symbol])};"))

    headings = {
        0: "SDPs at chi[k+tau], from the newest measurements; older shifts are stored",
        len(design.sdps): "pole assignment: the algebraic solution (no matrix inversion)",
        len(design.sdps) + len(design.assignments): "incremental control law, multiplied through by b_tau",
    }
    for index, ((target, _, comment), value) in enumerate(zip(program, reduced)):
        if index in headings:
            statements.append(Statement("", headings[index]))
        emit_temporaries(value)
        statements.append(Statement(f"const {real_name} {printer.doprint(target)} = {printer.doprint(value)};", comment))

    statements.append(Statement(f"const {real_name} u = numerator / divisor;", "the one division per sample"))
    statements.append(Statement("", "remember this sample (shift histories after every use)"))
    for stored in design.sdps:
        label = stored.sdp.label
        for index in range(len(stored.history) - 1, 0, -1):
            statements.append(Statement(f"s->{label}[{index}] = s->{label}[{index - 1}];"))
        if stored.history:
            statements.append(Statement(f"s->{label}[0] = {stored.fresh.name};"))
    for index, (_, current) in enumerate(design.previous[:n]):
        statements.append(Statement(f"s->fbar[{index}] = {printer.doprint(current)};"))
    for index, (_, current) in enumerate(design.previous[n : n + tau - 1]):
        statements.append(Statement(f"s->bg[{index}] = {printer.doprint(current)};"))
    statements.append(Statement("s->divisor = divisor;"))
    for member, size, newest in (("y", design.y_history, "y"), ("u", design.u_history, "u")):
        for index in range(size - 1, 0, -1):
            statements.append(Statement(f"s->{member}[{index}] = s->{member}[{index - 1}];"))
        statements.append(Statement(f"s->{member}[0] = {newest};"))
    statements.append(Statement("return u;"))

    summary = [
        f"Model (n = {n}, delay = {tau}): y[k] = -sum a_m y[k-m] + b u[k-{tau}] with",
    ]
    for sdp in model.parameters:
        summary.append(f"  {sdp.label} = {_comment_safe(format_expression(sdp.tree))}")
    summary.append("Design polynomial D(z^-1) = 1 + " + " + ".join(f"({literal(c)}) z^-{i + 1}" for i, c in enumerate(design.d)))
    summary.append(f"Closed loop (Theorem 2): y[k] = D(1)/D(z^-1) r[k-{tau}], D(1) = {literal(1.0 + sum(design.d))}")

    return Routine(
        name=model.name,
        guard=f"{model.name.upper()}_H",
        version=__version__,
        real_type=model.real,
        summary=tuple(summary),
        state_fields=tuple(fields),
        init_statements=tuple(init),
        step_statements=tuple(statements),
    )


def _temporary_order(symbol: sp.Symbol) -> tuple[int, str]:
    name = symbol.name
    if name.startswith("t") and name[1:].isdigit():
        return (int(name[1:]), name)
    return (-1, name)


def _environment() -> jinja2.Environment:
    loader = jinja2.FunctionLoader(_load_template)
    return jinja2.Environment(
        loader=loader,
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
        autoescape=False,
    )


def _load_template(name: str) -> str:
    try:
        # Installed: templates/ ships inside the wheel as sdpgen.templates.
        folder = resources.files("sdpgen.templates")
    except ModuleNotFoundError:
        # Running from a source checkout: templates/ sits beside the package.
        folder = Path(__file__).resolve().parent.parent / "templates"
    return folder.joinpath(name).read_text(encoding="utf-8")


def generate_sources(design: Design) -> GeneratedSources:
    """Render ``NAME.h``, ``NAME.c`` and the cffi declarations of ``design``."""
    routine = controller_routine(design)
    environment = _environment()
    context = {"routine": routine}
    header = environment.get_template("controller.h.j2").render(context)
    source = environment.get_template("controller.c.j2").render(context)
    cdef = environment.get_template("cffi_cdef.h.j2").render(context)
    return GeneratedSources(
        name=routine.name,
        header_name=f"{routine.name}.h",
        header=header,
        source_name=f"{routine.name}.c",
        source=source,
        cdef=cdef,
    )
