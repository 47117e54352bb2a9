"""The floating-point routine: a :class:`~sdpgen.design.Design` becomes the typed data of its C.

As in SymPy's own codegen, three layers: the printer
(:mod:`sdpgen.codegen.printer`) turns one SymPy expression into C text; this
routine layer decides the C program (the ordered statements of ``NAME_gains``
after common-subexpression elimination, the law, the limits, the lookup
tables as literals) on top of what both builds share
(:mod:`sdpgen.codegen.routine`: fields, histories, flags); the templates
``floating.*.j2`` extend the shared skeleton ``base.*.j2`` and lay it out
(:mod:`sdpgen.codegen.render`).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp
from sympy.printing.codeprinter import PrintMethodNotImplementedError

from ..contract import STATUS_FLAGS
from ..design import DESIGN_NEW, DIVISOR, R_LAST, R_SYMBOL, Design, design_history, signal_symbol
from ..errors import DesignError
from ..expr import format_expression
from .printer import CPrinter
from .render import GeneratedSources, render
from .routine import InputLimits, Routine, Statement, comment_safe, design_summary, shared_fields, start_of

# The largest finite value of each real type (IEEE 754 binary32 and binary64).
_LARGEST = {"float": (2.0 - 2.0**-23) * 2.0**127, "double": (2.0 - 2.0**-52) * 2.0**1023}

__all__ = [
    "TableLiterals", "FloatingRoutine", "floating_routine", "gains_locals", "symbol_names", "table_function_names",
    "generate_floating_sources", "render_floating_routine",
]


@dataclass(frozen=True)
class TableLiterals:
    """One lookup table of the model as C literals; the template writes the arrays and the lookup."""

    name: str  # C name of the lookup function, e.g. NAME_table0 (its arrays: that name with _x, _v and _slope)
    comment: str
    x: tuple[str, ...]  # breakpoint literals
    v: tuple[str, ...]  # value literals
    slope: tuple[str, ...]  # slope literals, one per interval
    last: int  # index of the last breakpoint
    last_interval: int  # index of the last interval (last - 1)
    inverse: str | None  # literal 1/step for uniform breakpoints (direct index), else None (binary search)


@dataclass(frozen=True)
class FloatingRoutine(Routine):
    """The shared skeleton's data plus what IEEE arithmetic needs."""

    real_type: str  # "double" or "float"
    tables: tuple[TableLiterals, ...]  # lookup tables of the SDPs (static const data)
    prediction: str  # C expression: the model's one-step prediction of y_k
    increment: str  # C expression: b_tau (u_k - u_{k-1}) by the incremental law, exactly 0 at steady state
    largest: str  # C literal of the largest finite value of the real type (the finiteness test's bound)


def _signal_name(name: str, lag: int) -> str:
    """C text of ``name[k-lag]``: the step's argument for y[k], else the history array."""
    return name if lag == 0 else f"s->{name}[{lag - 1}]"


def symbol_names(design: Design) -> dict[sp.Symbol, str]:
    """SymPy symbol to C text, for every design symbol the gains and the law read.

    The step's arguments, the stored histories (y, u, the measured signals,
    the SDP rows, the design response) and this sample's values in
    ``sample``; :func:`gains_locals` adds the locals of NAME_gains.
    """
    names: dict[sp.Symbol, str] = {R_SYMBOL: "r", R_LAST: "s->r", DESIGN_NEW: "yd_new"}
    for lag in range(0, design.y_history + 1):
        names[signal_symbol("y", lag)] = _signal_name("y", lag)
    for lag in range(1, design.u_history + 1):
        names[signal_symbol("u", lag)] = _signal_name("u", lag)
    for index, (name, size) in enumerate(design.signal_history):
        names[signal_symbol(name, 0)] = f"sample->signal[{index}]"
        for lag in range(1, size + 1):
            names[signal_symbol(name, lag)] = f"s->signal_{name}[{lag - 1}]"
    for row, stored in enumerate(design.sdps):
        for index, symbol in enumerate(stored.history):
            names[symbol] = f"s->sdp[{row}][{index}]"
    for index in range(design.total_order):
        names[design_history(index)] = f"s->yd[{index}]"
    return names


def gains_locals(design: Design) -> dict[sp.Symbol, str]:
    """C names of the locals NAME_gains declares for SDP values and predictions.

    Parameters
    ----------
    design : Design

    Returns
    -------
    dict
        SymPy symbol to C name.
    """
    names = {stored.fresh: stored.fresh.name for stored in design.sdps}
    names.update({assignment.target: assignment.target.name for assignment in design.future})
    return names


def _gains_body(design: Design, printer_names: dict[sp.Symbol, str], real_name: str) -> list[Statement]:
    """Fresh SDPs and the algebraic solution, after CSE, then the results into ``sample``."""
    model = design.model
    tau = model.delay
    names = dict(printer_names) | gains_locals(design)
    program: list[tuple[sp.Symbol, sp.Expr, str]] = []
    for stored in design.sdps:
        comment = f"{stored.sdp.label} at chi[k+{stored.shift}]: {comment_safe(format_expression(stored.sdp.tree))} shifted by {stored.shift}"
        program.append((stored.fresh, stored.fresh_value, comment))
    if design.design_filter is not None:
        program.append((DESIGN_NEW, design.design_filter, "the design response y_d[k+tau-1] (future_outputs = design)"))
    for assignment in design.future:
        program.append((assignment.target, assignment.value, ""))
    for assignment in design.assignments:
        names[assignment.target] = assignment.target.name
        program.append((assignment.target, assignment.value, ""))

    temporaries, reduced = sp.cse([value for _, value, _ in program], symbols=sp.numbered_symbols("t"), order="canonical")
    temporary_values = dict(temporaries)
    for symbol, _ in temporaries:
        names[symbol] = symbol.name
    printer = CPrinter(model.real, names, table_function_names(model))
    statements: list[Statement] = []
    emitted: set[sp.Symbol] = set()

    def emit_temporaries(expression: sp.Expr) -> None:
        # A temporary is emitted just before its first use, after what it needs.
        for symbol in sorted(expression.free_symbols, key=_temporary_order):
            if symbol in temporary_values and symbol not in emitted:
                emit_temporaries(temporary_values[symbol])
                emitted.add(symbol)
                statements.append(Statement(f"const {real_name} {symbol.name} = {printer.doprint(temporary_values[symbol])};"))

    for index, ((target, _, comment), value) in enumerate(zip(program, reduced)):
        if index == 0 and design.sdps:
            statements.append(Statement("", "SDPs at chi[k+tau], from the newest measurements; older shifts are stored"))
        if index == len(design.sdps) and (design.future or design.design_filter is not None):
            statements.append(Statement("", "outputs before they are measured, and the SDP values that use them (recomputed each sample)"))
        if index == len(program) - len(design.assignments):
            statements.append(Statement("", "pole assignment: the algebraic solution (no matrix inversion)"))
        emit_temporaries(value)
        statements.append(Statement(f"const {real_name} {target.name} = {printer.doprint(value)};", comment))

    statements.append(Statement("", "results"))
    for row, stored in enumerate(design.sdps):
        statements.append(Statement(f"sample->sdp[{row}] = {stored.fresh.name};"))
    if design.design_filter is not None:
        statements.append(Statement("sample->yd = yd_new;"))
    n = model.n
    for index, (_, current) in enumerate(design.previous[:n]):
        statements.append(Statement(f"sample->gains.fbar[{index}] = {printer.doprint(current)};"))
    for index, (_, current) in enumerate(design.previous[n : n + tau - 1]):
        statements.append(Statement(f"sample->gains.bg[{index}] = {printer.doprint(current)};"))
    statements.append(Statement(f"sample->gains.divisor = {printer.doprint(design.solution.divisor)};"))
    return statements


def floating_routine(design: Design) -> FloatingRoutine:
    """The typed data of the floating-point C of ``design``.

    Parameters
    ----------
    design : Design

    Returns
    -------
    FloatingRoutine
        Struct members, printed statements and expressions, and records the
        templates lay out.
    """
    model = design.model
    options = model.codegen
    n, tau = model.n, model.delay
    real_name = f"{model.name}_real"
    literal = CPrinter(model.real, {}).literal
    c_names = symbol_names(design)

    # ---- the law: current gains from this sample, previous ones from the state
    law_names = dict(c_names)
    for index, ((previous, _), current) in enumerate(zip(design.previous[:n], design.solution.fbar)):
        law_names[previous] = f"s->previous.fbar[{index}]"
        law_names[current] = f"sample.gains.fbar[{index}]"
    for index, ((previous, _), current) in enumerate(zip(design.previous[n : n + tau - 1], design.solution.bg)):
        law_names[previous] = f"s->previous.bg[{index}]"
        law_names[current] = f"sample.gains.bg[{index}]"
    law_names[design.previous[-1][0]] = "s->previous.divisor"
    law_names[DIVISOR] = "sample.gains.divisor"
    divisor = sp.Symbol("divisor", real=True)
    abs_divisor = CPrinter(model.real, {divisor: "sample->gains.divisor"}).doprint(sp.Abs(divisor))

    def limit(value: float | None) -> str | None:
        return None if value is None else literal(value)

    return FloatingRoutine(
        **shared_fields(design, real_name, STATUS_FLAGS, ("", "", ""), "y0", lambda name: name),
        summary=tuple(design_summary(design)),
        settle_command="y0",
        gains_statements=tuple(_gains_body(design, c_names, real_name)),
        # NaN fails the comparison by the bit test, so it holds the gains under finite-math flags too
        assignable=f"!{model.name}_isnan(sample->gains.divisor) && {abs_divisor} >= {literal(options.b_min)}",
        limits=InputLimits(limit(options.du_max), limit(options.u_max), limit(options.u_min)),
        zero=literal(0.0),
        start=_start(design, literal),
        real_type=model.real,
        tables=tuple(_table(model, index, table) for index, table in enumerate(model.tables)),
        prediction=CPrinter(model.real, c_names, table_function_names(model)).doprint(design.prediction),
        increment=CPrinter(model.real, law_names).doprint(design.increment),
        largest=literal(_LARGEST[model.real]),
    )


def _start(design: Design, literal) -> object:
    """NAME_init's operating point as literals: every signal is set (zero history: all zeros)."""
    y0, u0, values = design.model.start
    return start_of(design, literal(y0), literal(u0), tuple((index, literal(value)) for index, value in enumerate(values)))


def table_function_names(model) -> dict[str, str]:
    """SymPy's ``table<i>`` functions to their C lookup functions.

    Parameters
    ----------
    model : SymbolicModel
    """
    return {f"table{index}": f"{model.name}_table{index}" for index in range(len(model.tables))}


def _table(model, index: int, table) -> TableLiterals:
    literal = CPrinter(model.real, {}).literal
    inverse = table.uniform_step
    kind = "uniform breakpoints" if inverse is not None else "breakpoints"
    last = len(table.x) - 1
    return TableLiterals(
        name=f"{model.name}_table{index}",
        comment=f"table {index}: {len(table.x)} {kind} on [{table.x[0]!r}, {table.x[-1]!r}], linear between them, clamped outside",
        x=tuple(literal(value) for value in table.x),
        v=tuple(literal(value) for value in table.v),
        slope=tuple(literal(value) for value in table.slopes),
        last=last,
        last_interval=last - 1,
        inverse=None if inverse is None else literal(inverse),
    )


def _temporary_order(symbol: sp.Symbol) -> tuple[int, str]:
    name = symbol.name
    if name.startswith("t") and name[1:].isdigit():
        return (int(name[1:]), name)
    return (-1, name)


def generate_floating_sources(design: Design) -> GeneratedSources:
    """Render ``NAME.h``, ``NAME.c`` and the cffi declarations of ``design``.

    Raises
    ------
    DesignError
        If SymPy turned an SDP into something C99 cannot express.
    """
    try:
        routine = floating_routine(design)
    except PrintMethodNotImplementedError as exc:
        raise DesignError(
            f"{design.model.source}: model: an SDP has no C99 form after simplification "
            f"(expected sums, products, powers and the whitelisted functions, got {str(exc).splitlines()[0]})"
        ) from None
    return render_floating_routine(routine)


def render_floating_routine(routine: FloatingRoutine) -> GeneratedSources:
    """Lay a floating-point routine out through ``floating.h.j2``, ``floating.c.j2`` and ``floating_cdef.h.j2``.

    Parameters
    ----------
    routine : FloatingRoutine
        From :func:`floating_routine` (possibly with statements replaced, as the online-solve baseline does).

    Returns
    -------
    GeneratedSources
    """
    return render(routine, ("floating.h.j2", "floating.c.j2", "floating_cdef.h.j2"), routine.name)
