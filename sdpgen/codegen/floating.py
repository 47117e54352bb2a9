"""The floating-point routine: a :class:`~sdpgen.design.Design` becomes the typed data of its C.

As in SymPy's own codegen, three layers: the printer
(:mod:`sdpgen.codegen.printer`) turns one SymPy expression into C text; this
routine layer decides the C program (state fields, the ordered statements
of ``NAME_gains`` after common-subexpression elimination, the zero-history
initial values); the templates in ``templates/`` lay it out
(:mod:`sdpgen.codegen.render`).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp
from sympy.printing.codeprinter import PrintMethodNotImplementedError

from .. import __version__
from ..contract import STATUS_FLAGS
from ..design import DESIGN_NEW, R_LAST, R_SYMBOL, Design, design_history, signal_symbol
from ..errors import DesignError
from ..expr import format_expression
from .printer import CPrinter
from .render import GeneratedSources, render

__all__ = [
    "Field", "Statement", "FlagMacro", "Routine", "flag_macros",
    "commit_histories", "controller_fields", "design_summary", "controller_routine", "fill_histories", "generate_sources", "render_routine",
]


@dataclass(frozen=True)
class Field:
    """One struct member, pre-formatted."""

    declaration: str  # e.g. "paper_example_real y[3]"
    comment: str  # what it holds


@dataclass(frozen=True)
class Statement:
    """One C statement and an optional comment line before it."""

    code: str
    comment: str = ""


@dataclass(frozen=True)
class FlagMacro:
    """One ``NAME_STATUS_*`` macro."""

    macro: str
    value: str
    comment: str


@dataclass(frozen=True)
class TableCode:
    """One lookup table: its constant arrays and its lookup function, pre-formatted."""

    name: str  # C name of the lookup function (arrays are NAME_x, NAME_v, NAME_slope)
    comment: str
    size: int
    slope_size: int  # size - 1
    x: str  # comma-separated literals
    v: str
    slope: str
    lookup: tuple[str, ...]  # body of the lookup function


@dataclass(frozen=True)
class Routine:
    """Everything the templates lay out, as pre-formatted strings."""

    name: str  # C prefix
    macro_prefix: str  # the prefix in upper case, for macros
    guard: str  # include guard
    version: str  # sdpgen version
    real_type: str  # "double" or "float"
    summary: tuple[str, ...]  # header comment lines describing the model and design
    status_flags: tuple[FlagMacro, ...]
    tables: tuple[TableCode, ...]  # lookup tables of the SDPs (static const data)
    gain_fields: tuple[Field, ...]  # members of NAME_gain_set
    state_fields: tuple[Field, ...]  # members of NAME_state
    sample_fields: tuple[Field, ...]  # members of NAME_sample, one sample's results
    prediction: str  # C expression: the model's one-step prediction of y_k
    gains_statements: tuple[Statement, ...]  # body of NAME_gains
    finite_lines: tuple[str, ...]  # body of NAME_finite (all gains finite?)
    assignable: str  # C condition: the pole assignment is usable this sample
    numerator: str  # C expression: b_tau u_k by the incremental law
    limit_statements: tuple[Statement, ...]  # rate, then magnitude limit of u (may be empty)
    commit_declarations: tuple[str, ...]  # loop indices NAME_commit needs
    commit_lines: tuple[str, ...]  # body of NAME_commit after its declarations
    settle_declarations: tuple[str, ...]  # loop indices NAME_settle needs
    settle_fill: tuple[str, ...]  # NAME_settle: constant histories
    settle_sdps: tuple[str, ...]  # NAME_settle: SDP histories from the first pass
    signal_faults: tuple[str, ...]  # NAME_condition: non-finite measured signals replaced
    signal_parameters: str  # ", NAME_real w, ..." after r (empty without signals)
    store_signals: tuple[str, ...]  # the signal arguments into the sample
    signals_finite: str  # " && isfinite(w) ..." for NAME_init_at
    zero_signals: tuple[str, ...]  # the signals of zero history
    signal_names: str  # "w, ..." for comments
    usage_arguments: str  # "y_k, r_k, w_k, ..." for the header's usage comment
    zero: str  # the literal 0 of the real type


def flag_macros(macro: str, flags=STATUS_FLAGS) -> tuple[FlagMacro, ...]:
    """The ``NAME_STATUS_*`` macros of the contract's ``flags``."""
    return tuple(FlagMacro(f"{macro}_STATUS_{flag.name}", f"{flag.value}u", flag.meaning) for flag in flags)


def _comment_safe(text: str) -> str:
    return text.replace("*/", "* /")


def _signal_name(name: str, lag: int) -> str:
    """C text of ``name[k-lag]``: the step's argument for y[k], else the history array."""
    return name if lag == 0 else f"s->{name}[{lag - 1}]"


def _shift_loop(target: str, size: int) -> list[str]:
    """Make room at index 0 of a history ``target[size]`` (the oldest value is dropped)."""
    if size < 2:
        return []
    return [f"for (i = {size - 1}; i > 0; --i) {{", f"    {target.format(index='i')} = {target.format(index='i - 1')};", "}"]


def _signal_names(design: Design) -> dict[sp.Symbol, str]:
    names: dict[sp.Symbol, str] = {R_SYMBOL: "r", R_LAST: "s->r", DESIGN_NEW: "yd_new"}
    for lag in range(0, design.y_history + 1):
        names[signal_symbol("y", lag)] = _signal_name("y", lag)
    for lag in range(1, design.u_history + 1):
        names[signal_symbol("u", lag)] = _signal_name("u", lag)
    for index, (name, size) in enumerate(design.signal_history):
        names[signal_symbol(name, 0)] = f"w->signal[{index}]"
        for lag in range(1, size + 1):
            names[signal_symbol(name, lag)] = f"s->signal_{name}[{lag - 1}]"
    for row, stored in enumerate(design.sdps):
        for index, symbol in enumerate(stored.history):
            names[symbol] = f"s->sdp[{row}][{index}]"
    for index in range(design.total_order):
        names[design_history(index)] = f"s->yd[{index}]"
    return names


def gains_locals(design: Design) -> dict[sp.Symbol, str]:
    """C names of the locals NAME_gains declares for SDP values and predictions."""
    names = {stored.fresh: stored.fresh.name for stored in design.sdps}
    names.update({assignment.target: assignment.target.name for assignment in design.future})
    return names


def _gains_body(design: Design, printer_names: dict[sp.Symbol, str], real_name: str) -> list[Statement]:
    """Fresh SDPs and the algebraic solution, after CSE, then the results into ``w``."""
    model = design.model
    tau = model.delay
    names = dict(printer_names) | gains_locals(design)
    program: list[tuple[sp.Symbol, sp.Expr, str]] = []
    for stored in design.sdps:
        comment = f"{stored.sdp.label} at chi[k+{stored.shift}]: {_comment_safe(format_expression(stored.sdp.tree))} shifted by {stored.shift}"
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
    printer = CPrinter(model.real, names, _table_names(model))
    # Not every model reads both the state and y_k here.
    statements: list[Statement] = [Statement("(void)s;"), Statement("(void)y;")]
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
        statements.append(Statement(f"w->sdp[{row}] = {stored.fresh.name};"))
    if design.design_filter is not None:
        statements.append(Statement("w->yd = yd_new;"))
    n = model.n
    for index, (_, current) in enumerate(design.previous[:n]):
        statements.append(Statement(f"w->gains.fbar[{index}] = {printer.doprint(current)};"))
    for index, (_, current) in enumerate(design.previous[n : n + tau - 1]):
        statements.append(Statement(f"w->gains.bg[{index}] = {printer.doprint(current)};"))
    statements.append(Statement(f"w->gains.divisor = {printer.doprint(design.solution.divisor)};"))
    return statements


def controller_fields(design: Design, value_type: str, gain_notes: tuple[str, str, str] = ("", "", "")) -> tuple[list[Field], list[Field], list[Field]]:
    """Members of NAME_gain_set, NAME_state and NAME_sample for values of C type ``value_type``.

    ``gain_notes`` are appended to the comments of fbar, bg and the divisor
    (the fixed-point build states their Q formats there).
    """
    model = design.model
    n, tau = model.n, model.delay
    count = len(design.sdps)
    macro = model.name.upper()
    gains = [Field(f"{value_type} fbar[{n}]", "fbar_i = b_tau f_i, i = 0 .. n-1" + gain_notes[0])]
    if tau > 1:
        gains.append(Field(f"{value_type} bg[{tau - 1}]", "b(tau-i) gbar_i = b_tau g_i, i = 1 .. tau-1" + gain_notes[1]))
    gains.append(Field(f"{value_type} divisor", "b_tau{chi[k+tau]}: the one division of the law" + gain_notes[2]))
    rows = ", ".join(f"{stored.sdp.label} at chi[k+{stored.shift}]" for stored in design.sdps)
    signals = design.signal_history
    state = [
        Field(f"{value_type} y[{design.y_history}]", f"past outputs y[k-1] .. y[k-{design.y_history}]"),
        Field(f"{value_type} u[{design.u_history}]", f"past applied inputs u[k-1] .. u[k-{design.u_history}]"),
    ]
    state += [Field(f"{value_type} signal_{name}[{size}]", f"past values of the measured signal {name}, newest first") for name, size in signals]
    sample = []
    if count:
        state.append(Field(f"{value_type} sdp[{count}][{tau}]", f"rows {rows} of the last {tau} samples, newest first"))
        sample.append(Field(f"{value_type} sdp[{count}]", rows))
    if signals:
        sample.append(Field(f"{value_type} signal[{len(signals)}]", "this sample's " + ", ".join(name for name, _ in signals)))
    if design.design_filter is not None:
        state.append(Field(f"{value_type} yd[{design.total_order}]", f"design response y_d[k+{tau - 2}] .. y_d[k+{tau - 1 - design.total_order}]"))
        sample.append(Field(f"{value_type} yd", f"design response y_d[k+{tau - 1}]"))
    state += [
        Field(f"{model.name}_gain_set previous", "the previous sample's gains (the held ones while held)"),
        Field(f"{value_type} r", "last valid command"),
        Field("unsigned status", f"{macro}_STATUS_* flags of the last step"),
    ]
    sample.append(Field(f"{model.name}_gain_set gains", "this sample's gains"))
    return gains, state, sample


def design_summary(design: Design) -> list[str]:
    """Header comment lines: the model, the design polynomial, Theorem 2, the input limits."""
    model = design.model
    options = model.codegen
    tau = model.delay
    literal = CPrinter(model.real, {}).literal
    summary = [f"Model (n = {model.n}, delay = {tau}): y[k] = -sum a_m y[k-m] + b u[k-{tau}] with"]
    for sdp in model.parameters:
        summary.append(f"  {sdp.label} = {_comment_safe(format_expression(sdp.tree))}")
    summary.append("Design polynomial D(z^-1) = 1 + " + " + ".join(f"({literal(c)}) z^-{i + 1}" for i, c in enumerate(design.d)))
    summary.append(f"Closed loop (Theorem 2): y[k] = D(1)/D(z^-1) r[k-{tau}], D(1) = {literal(1.0 + sum(design.d))}")
    limits_text = ", ".join(
        f"{key} = {value!r}" for key, value in (("u_min", options.u_min), ("u_max", options.u_max), ("du_max", options.du_max)) if value is not None
    )
    summary.append(f"Input limits: {limits_text or 'none'}; gains held when |b_tau| < b_min = {options.b_min!r}")
    return summary


def commit_histories(design: Design) -> list[str]:
    """NAME_commit: y, u and the measured signals shift, the sample's values enter at index 0."""
    lines: list[str] = []
    for member, size in (("y", design.y_history), ("u", design.u_history)):
        lines += _shift_loop(f"s->{member}[{{index}}]", size)
        lines.append(f"s->{member}[0] = {member};")
    for index, (name, size) in enumerate(design.signal_history):
        lines += _shift_loop(f"s->signal_{name}[{{index}}]", size)
        lines.append(f"s->signal_{name}[0] = w->signal[{index}];")
    return lines


def fill_histories(design: Design) -> list[str]:
    """NAME_settle: y, u and the measured signals constant at y0, u0 and the sample's values."""
    lines = [f"for (i = 0; i < {design.y_history}; ++i) {{", "    s->y[i] = y0;", "}"]
    lines += [f"for (i = 0; i < {design.u_history}; ++i) {{", "    s->u[i] = u0;", "}"]
    for index, (name, size) in enumerate(design.signal_history):
        lines += [f"for (i = 0; i < {size}; ++i) {{", f"    s->signal_{name}[i] = w->signal[{index}];", "}"]
    return lines


def controller_routine(design: Design) -> Routine:
    """Lay out the C program of ``design``: types, functions' statements, constants."""
    model = design.model
    options = model.codegen
    n, tau = model.n, model.delay
    count = len(design.sdps)
    real_name = f"{model.name}_real"
    macro = model.name.upper()
    literal = CPrinter(model.real, {}).literal
    signal_names = _signal_names(design)

    # ---- types: the gain set, the state, one sample's results
    signals = design.signal_history
    gains, state, sample = controller_fields(design, real_name)

    # ---- the law: current gains from this sample, previous ones from the state
    law_names = dict(signal_names)
    for index, ((previous, _), current) in enumerate(zip(design.previous[:n], design.solution.fbar)):
        law_names[previous] = f"s->previous.fbar[{index}]"
        law_names[current] = f"sample.gains.fbar[{index}]"
    for index, ((previous, _), current) in enumerate(zip(design.previous[n : n + tau - 1], design.solution.bg)):
        law_names[previous] = f"s->previous.bg[{index}]"
        law_names[current] = f"sample.gains.bg[{index}]"
    law_names[design.previous[-1][0]] = "s->previous.divisor"
    numerator = CPrinter(model.real, law_names).doprint(design.numerator)
    prediction = CPrinter(model.real, signal_names, _table_names(model)).doprint(design.prediction)
    divisor = sp.Symbol("divisor", real=True)
    abs_divisor = CPrinter(model.real, {divisor: "w->gains.divisor"}).doprint(sp.Abs(divisor))

    finite = ["int i;", "for (i = 0; i < %d; ++i) {" % n, "    if (!isfinite(g->fbar[i])) {", "        return 0;", "    }", "}"]
    if tau > 1:
        finite += ["for (i = 0; i < %d; ++i) {" % (tau - 1), "    if (!isfinite(g->bg[i])) {", "        return 0;", "    }", "}"]
    finite.append("return isfinite(g->divisor);")

    limits: list[Statement] = []
    if options.du_max is not None:
        step = literal(options.du_max)
        limits += [
            Statement(f"if (u > s->u[0] + {step}) {{ u = s->u[0] + {step}; status |= {macro}_STATUS_RATE_LIMIT; }}",
                      "rate limit from the last applied u, then the magnitude limit (which wins)"),
            Statement(f"if (u < s->u[0] - {step}) {{ u = s->u[0] - {step}; status |= {macro}_STATUS_RATE_LIMIT; }}"),
        ]
    if options.u_max is not None:
        limits.append(Statement(f"if (u > {literal(options.u_max)}) {{ u = {literal(options.u_max)}; status |= {macro}_STATUS_U_LIMIT; }}"))
    if options.u_min is not None:
        limits.append(Statement(f"if (u < {literal(options.u_min)}) {{ u = {literal(options.u_min)}; status |= {macro}_STATUS_U_LIMIT; }}"))

    # ---- commit: histories shift; a non-finite value never enters the state
    # A finite u computed from this sample's own gains (not held) and a finite
    # divisor prove every new SDP value and gain finite (IEEE arithmetic carries a
    # NaN or an infinity through to u), so that common case skips the checks.
    trusted: list[str] = []
    careful: list[str] = []
    if count:
        trusted += [f"for (j = 0; j < {count}; ++j) {{"] + ["    " + line for line in _shift_loop("s->sdp[j][{index}]", tau)]
        trusted += ["    s->sdp[j][0] = w->sdp[j];", "}"]
        careful += [f"for (j = 0; j < {count}; ++j) {{"] + ["    " + line for line in _shift_loop("s->sdp[j][{index}]", tau)]
        careful += [
            "    if (isfinite(w->sdp[j])) {",
            "        s->sdp[j][0] = w->sdp[j];",
            "    } else {",
            f"        status |= {macro}_STATUS_NUMERIC_FAULT;",
            "    }",
            "}",
        ]
    trusted.append("s->previous = w->gains;")
    careful += [
        f"if ({model.name}_finite(&w->gains)) {{",
        "    s->previous = w->gains;",
        "} else {",
        f"    status |= {macro}_STATUS_NUMERIC_FAULT;",
        "}",
    ]
    commit = ["/* SDP histories and gains: a non-finite new value keeps the newest stored one */", "if (trusted) {"]
    commit += ["    " + line for line in trusted] + ["} else {"] + ["    " + line for line in careful] + ["}"]
    commit += commit_histories(design)
    if design.design_filter is not None:
        commit += _shift_loop("s->yd[{index}]", design.total_order)
        commit += [
            "if (isfinite(w->yd)) {",
            "    s->yd[0] = w->yd;",
            "} else {",
            f"    status |= {macro}_STATUS_NUMERIC_FAULT;",
            "}",
        ]
    commit.append("s->r = r;")

    # ---- settle: the state after an infinite run at y = y0, u = u0, r = y0
    fill = fill_histories(design)
    if design.design_filter is not None:
        fill += [f"for (i = 0; i < {design.total_order}; ++i) {{", "    s->yd[i] = y0;", "}"]
    settle_sdps: list[str] = []
    if count:
        fill += [f"for (j = 0; j < {count}; ++j) {{", f"    for (i = 0; i < {tau}; ++i) {{", f"        s->sdp[j][i] = {literal(0.0)};", "    }", "}"]
        settle_sdps = [
            f"for (j = 0; j < {count}; ++j) {{",
            "    if (!isfinite(w->sdp[j])) {",
            "        finite = 0;",
            "    }",
            f"    for (i = 0; i < {tau}; ++i) {{",
            "        s->sdp[j][i] = w->sdp[j];",
            "    }",
            "}",
        ]
    signal_faults = []
    for index, (name, _) in enumerate(signals):
        signal_faults += [
            f"if (!isfinite(w->signal[{index}])) {{",
            f"    w->signal[{index}] = s->signal_{name}[0];",
            f"    status |= {macro}_STATUS_INPUT_FAULT;",
            "}",
        ]
    parameters = "".join(f", {real_name} {name}" for name, _ in signals)
    store_signals = tuple(f"sample.signal[{index}] = {name};" for index, (name, _) in enumerate(signals))
    signals_finite = "".join(f" && isfinite({name})" for name, _ in signals)
    zero_signals = tuple(f"sample.signal[{index}] = {literal(0.0)};" for index in range(len(signals)))

    summary = design_summary(design)

    return Routine(
        name=model.name,
        macro_prefix=macro,
        guard=f"{macro}_H",
        version=__version__,
        real_type=model.real,
        summary=tuple(summary),
        status_flags=flag_macros(macro),
        tables=tuple(_table_code(model, index, table) for index, table in enumerate(model.tables)),
        gain_fields=tuple(gains),
        state_fields=tuple(state),
        sample_fields=tuple(sample),
        prediction=prediction,
        gains_statements=tuple(_gains_body(design, signal_names, real_name)),
        finite_lines=tuple(finite),
        assignable=f"{abs_divisor} >= {literal(options.b_min)}",
        numerator=numerator,
        limit_statements=tuple(limits),
        commit_declarations=_loop_indices(commit),
        commit_lines=tuple(commit),
        settle_declarations=_loop_indices(fill + settle_sdps),
        settle_fill=tuple(fill),
        settle_sdps=tuple(settle_sdps),
        signal_faults=tuple(signal_faults),
        signal_parameters=parameters,
        store_signals=store_signals,
        signals_finite=signals_finite,
        zero_signals=zero_signals,
        signal_names=", ".join(name for name, _ in signals),
        usage_arguments=", ".join(["y_k", "r_k"] + [f"{name}_k" for name, _ in signals]),
        zero=literal(0.0),
    )


def _table_names(model) -> dict[str, str]:
    """SymPy's table<i> functions to their C lookup functions."""
    return {f"table{index}": f"{model.name}_table{index}" for index in range(len(model.tables))}


def _table_code(model, index: int, table) -> TableCode:
    literal = CPrinter(model.real, {}).literal
    name = f"{model.name}_table{index}"
    last = len(table.x) - 1
    lines = [
        "if (isnan(a)) {",
        "    return a; /* NaN in, NaN out */",
        "}",
        f"if (a <= {name}_x[0]) {{",
        f"    return {name}_v[0];",
        "}",
        f"if (a >= {name}_x[{last}]) {{",
        f"    return {name}_v[{last}];",
        "}",
    ]
    inverse = table.uniform_step
    if inverse is not None:
        lines += [
            "{",
            "    /* uniform breakpoints: direct index */",
            f"    int i = (int)((a - {name}_x[0]) * {literal(inverse)});",
            f"    if (i > {last - 1}) {{",
            f"        i = {last - 1};",
            "    }",
            f"    return {name}_v[i] + {name}_slope[i] * (a - {name}_x[i]);",
            "}",
        ]
    else:
        lines += [
            "{",
            "    /* binary search for x[low] <= a < x[high] */",
            "    int low = 0;",
            f"    int high = {last};",
            "    while (high - low > 1) {",
            "        const int middle = (low + high) / 2;",
            f"        if (a < {name}_x[middle]) {{",
            "            high = middle;",
            "        } else {",
            "            low = middle;",
            "        }",
            "    }",
            f"    return {name}_v[low] + {name}_slope[low] * (a - {name}_x[low]);",
            "}",
        ]
    kind = "uniform breakpoints" if inverse is not None else "breakpoints"
    return TableCode(
        name=name,
        comment=f"table {index}: {len(table.x)} {kind} on [{table.x[0]!r}, {table.x[-1]!r}], linear between them, clamped outside",
        size=len(table.x),
        slope_size=len(table.x) - 1,
        x=", ".join(literal(value) for value in table.x),
        v=", ".join(literal(value) for value in table.v),
        slope=", ".join(literal(value) for value in table.slopes),
        lookup=tuple(lines),
    )


def _loop_indices(lines: list[str]) -> tuple[str, ...]:
    """Declarations of the loop indices ``lines`` use (unused ones would warn)."""
    return tuple(f"int {index};" for index in ("i", "j") if any(f"for ({index} = " in line for line in lines))


def _temporary_order(symbol: sp.Symbol) -> tuple[int, str]:
    name = symbol.name
    if name.startswith("t") and name[1:].isdigit():
        return (int(name[1:]), name)
    return (-1, name)


def generate_sources(design: Design) -> GeneratedSources:
    """Render ``NAME.h``, ``NAME.c`` and the cffi declarations of ``design``.

    Raises
    ------
    DesignError
        If SymPy turned an SDP into something C99 cannot express.
    """
    try:
        routine = controller_routine(design)
    except PrintMethodNotImplementedError as exc:
        raise DesignError(
            f"{design.model.source}: model: an SDP has no C99 form after simplification "
            f"(expected sums, products, powers and the whitelisted functions, got {str(exc).splitlines()[0]})"
        ) from None
    return render_routine(routine)


def render_routine(routine: Routine) -> GeneratedSources:
    """Lay a floating-point routine out through the templates."""
    return render(routine, ("controller.h.j2", "controller.c.j2", "cffi_cdef.h.j2"), routine.name)
