"""Codegen for ``real = "fixed"``: a :class:`~sdpgen.fixedpoint.FixedProgram` becomes C99.

The routine layer decides every line from the program's plans (the same
plans the Python twin executes); ``templates/fixed.*.j2`` only lay them out;
:mod:`sdpgen.codegen.fixed_printer` prints each planned node.
"""

from __future__ import annotations

from dataclasses import dataclass

from .. import __version__
from ..contract import FIXED_STATUS_FLAGS
from ..fixedpoint import FixedProgram, interval_widening_bits
from .fixed_printer import FixedPrinter, literal, power_literal
from .floating import (
    Field,
    Statement,
    _loop_indices,
    _shift_loop,
    commit_histories,
    controller_fields,
    design_summary,
    FlagMacro,
    fill_histories,
    flag_macros,
)
from .render import GeneratedSources, render

__all__ = ["FixedFormat", "FixedRoutine", "fixed_routine", "generate_fixed_sources"]



@dataclass(frozen=True)
class FixedFormat:
    """The Q format of one signal at the interface, with its conversion functions."""

    signal: str  # "y", "r", "u" or a measured signal's name
    macro: str  # NAME_Y_FRAC_BITS
    frac: int  # fraction bits
    text: str  # e.g. "Q3.28: integer * 2^-28, range +-8"
    scale: str  # literal 2^frac
    inverse: str  # literal 2^-frac


@dataclass(frozen=True)
class FixedTableCode:
    """One function table: its values in the node's format."""

    name: str  # C array name
    comment: str
    size: int
    values: str  # comma-separated integers (the lookup's constants are in each call)


@dataclass(frozen=True)
class FixedRoutine:
    """Everything ``templates/fixed.*.j2`` lay out, as pre-formatted strings."""

    name: str
    macro_prefix: str
    guard: str
    version: str
    word: int
    int_type: str  # "int32_t" or "int16_t"
    wide_type: str  # twice the word
    int_max: str  # 2^(word-1) - 1, as a literal
    wide_max: str  # 2^(2 word - 2) - 1, as a literal
    down_rounding: str  # how NAME_down rounds, for its comment
    down_lines: tuple[str, ...]  # NAME_down before its floor shift (the rounding offset, if any)
    divide_rounding: str  # how NAME_divide rounds, for its comment
    divide_lines: tuple[str, ...]  # NAME_divide after C's truncating division
    summary: tuple[str, ...]
    status_flags: tuple[FlagMacro, ...]
    formats: tuple[FixedFormat, ...]  # y, r, u, then the measured signals
    slot_lines: tuple[str, ...]  # the Q format of every stored value, for the header
    tables: tuple[FixedTableCode, ...]
    gain_fields: tuple[Field, ...]
    state_fields: tuple[Field, ...]
    sample_fields: tuple[Field, ...]
    gains_statements: tuple[Statement, ...]  # body of NAME_gains
    law_statements: tuple[Statement, ...]  # NAME_step: the numerator's nodes
    quotient: str  # C expression of u_k (the one division of the law)
    divisor_magnitude: str  # |w->gains.divisor|
    b_min: str  # integer threshold in the divisor's format
    limit_statements: tuple[Statement, ...]
    commit_declarations: tuple[str, ...]
    commit_lines: tuple[str, ...]
    settle_declarations: tuple[str, ...]
    settle_fill: tuple[str, ...]
    settle_sdps: tuple[str, ...]
    signal_parameters: str  # ", NAME_int w, ..." after r
    clip_signals: tuple[str, ...]  # the signal arguments into the sample, saturated to the symmetric range
    signal_names: str
    usage_arguments: str
    uses_up: bool  # helpers only when used (an unused static function is a warning)
    uses_down: bool
    uses_divide: bool
    uses_lookup: bool
    uses_min: bool
    uses_max: bool


def _q_text(word: int, frac: int) -> str:
    return f"Q{word - 1 - frac}.{frac}: integer * 2^{-frac}, range +-{2.0 ** (word - 1 - frac):g}"


def fixed_routine(program: FixedProgram) -> FixedRoutine:
    """Lay out the integer C program of ``program``."""
    design = program.design
    model = design.model
    name, macro = model.name, model.name.upper()
    n, tau = model.n, model.delay
    word = program.word
    integer = f"{name}_int"
    lowered = program.lowered
    count = len(design.sdps)
    signals = design.signal_history

    formats = []
    for signal, slot in [("y", "y"), ("r", "r"), ("u", "u")] + [(signal, f"signal{i}") for i, (signal, _) in enumerate(signals)]:
        frac = program.slot_frac(slot)
        # y, r, u in capitals; a measured signal keeps its own spelling behind SIGNAL_, so
        # that signals "Y" or "w" and "W" cannot give one macro twice
        label = signal.upper() if slot in ("y", "r", "u") else f"SIGNAL_{signal}"
        formats.append(FixedFormat(signal, f"{macro}_{label}_FRAC_BITS", frac, _q_text(word, frac), power_literal(frac), power_literal(-frac)))

    slot_lines = []
    labels = {f"sdp{row}": f"{stored.sdp.label} at chi[k+{stored.shift}] (and its history)" for row, stored in enumerate(design.sdps)}
    labels.update({f"fbar{i}": f"fbar[{i}]" for i in range(n)})
    labels.update({f"bg{i}": f"bg[{i}]" for i in range(tau - 1)})
    labels.update({"divisor0": "divisor b_tau", "yd": "design response y_d", "y": "y", "r": "r", "u": "u"})
    labels.update({f"signal{i}": signal for i, (signal, _) in enumerate(signals)})
    order = ["y", "r", "u"] + [f"signal{i}" for i in range(len(signals))] + [f"sdp{row}" for row in range(count)]
    order += [f"fbar{i}" for i in range(n)] + [f"bg{i}" for i in range(tau - 1)] + ["divisor0", "yd"]
    slot_fracs = dict(program.slot_fracs)
    for slot in order:
        if slot in slot_fracs:
            slot_lines.append(f"  {labels[slot]}: Q{word - 1 - slot_fracs[slot]}.{slot_fracs[slot]}")

    gains_order = lowered.gains_order  # the evaluation orders the twin uses
    gains_printer = FixedPrinter(program, "gains")
    # Not every model reads the state and y_k here, or can saturate (a linear model computes nothing).
    gains_statements = [Statement("(void)s;"), Statement("(void)y;"), Statement("(void)status;")] + gains_printer.statements(gains_order)
    gains_statements.append(Statement("", "results"))
    for row, index in enumerate(lowered.fresh):
        gains_statements.append(Statement(f"w->sdp[{row}] = {gains_printer.operand(index)};"))
    if lowered.yd_new is not None:
        gains_statements.append(Statement(f"w->yd = {gains_printer.operand(lowered.yd_new)};"))
    for position, index in enumerate(lowered.fbar):
        gains_statements.append(Statement(f"w->gains.fbar[{position}] = {gains_printer.operand(index)};"))
    for position, index in enumerate(lowered.bg):
        gains_statements.append(Statement(f"w->gains.bg[{position}] = {gains_printer.operand(index)};"))
    gains_statements.append(Statement(f"w->gains.divisor = {gains_printer.operand(lowered.divisor)};"))

    law_printer = FixedPrinter(program, "law")
    law_order = [index for index in lowered.law_order if index != lowered.u]
    law_statements = law_printer.statements(law_order)
    quotient = law_printer.expression(lowered.u)
    used = gains_printer.used | law_printer.used

    tables = []
    for index, table in enumerate(program.tables):
        if table is None:
            continue
        frac = program.fracs[index]
        argument_frac = program.fracs[program.nodes[index].operands[0]]
        tables.append(FixedTableCode(
            name=f"{name}_table{index}",
            comment=(
                f"{table.function} on [{table.low:.6g}, {table.high:.6g}]: {len(table.values)} entries 2^{table.step_bits} "
                f"argument steps apart (argument Q{word - 1 - argument_frac}.{argument_frac}, values Q{word - 1 - frac}.{frac}); "
                f"max interpolation error {table.max_error:.3g}"
            ),
            size=len(table.values),
            values=", ".join(literal(value, word) for value in table.values),
        ))

    def q(slot: str) -> str:
        frac = program.slot_frac(slot)
        return f"Q{word - 1 - frac}.{frac}"

    gains, state, sample = controller_fields(design, integer, (
        f" ({', '.join(q(f'fbar{i}') for i in range(n))})",
        f" ({', '.join(q(f'bg{i}') for i in range(tau - 1))})",
        f" ({q('divisor0')})",
    ))

    limits: list[Statement] = []
    wide = f"{name}_wide"
    if program.du_max is not None:
        step = literal(program.du_max, 2 * word)
        limits += [
            Statement(f"if (({wide})u > ({wide})s->u[0] + {step}) {{ u = {name}_narrow(({wide})s->u[0] + {step}, status); *status |= {macro}_STATUS_RATE_LIMIT; }}",
                      "rate limit from the last applied u, then the magnitude limit (which wins)"),
            Statement(f"if (({wide})u < ({wide})s->u[0] - {step}) {{ u = {name}_narrow(({wide})s->u[0] - {step}, status); *status |= {macro}_STATUS_RATE_LIMIT; }}"),
        ]
    # A limit at or past the format's own limit can never bind (u saturates there first).
    if program.u_max is not None and program.u_max < program.limit:
        limits.append(Statement(f"if (u > {literal(program.u_max, word)}) {{ u = {literal(program.u_max, word)}; *status |= {macro}_STATUS_U_LIMIT; }}"))
    if program.u_min is not None and program.u_min > -program.limit:
        limits.append(Statement(f"if (u < {literal(program.u_min, word)}) {{ u = {literal(program.u_min, word)}; *status |= {macro}_STATUS_U_LIMIT; }}"))

    commit: list[str] = []
    if count:
        commit += [f"for (j = 0; j < {count}; ++j) {{"] + ["    " + line for line in _shift_loop("s->sdp[j][{index}]", tau)]
        commit += ["    s->sdp[j][0] = w->sdp[j];", "}"]
    commit.append("s->previous = w->gains;")
    commit += commit_histories(design)
    if lowered.yd_new is not None:
        commit += _shift_loop("s->yd[{index}]", design.total_order)
        commit.append("s->yd[0] = w->yd;")
    commit.append("s->r = r;")

    settle_printer = FixedPrinter(program, "gains")
    y_frac = program.slot_frac("y")

    def converted(target: str) -> str:
        return settle_printer.narrow(settle_printer.scale(f"({wide})y0", y_frac - program.slot_frac(target)))

    fill = fill_histories(design)
    if lowered.yd_new is not None:
        fill += [f"for (i = 0; i < {design.total_order}; ++i) {{", f"    s->yd[i] = {converted('yd')};", "}"]
    fill.append(f"s->r = {converted('r')}; /* before the passes: the design response reads the last command */")
    settle_sdps: list[str] = []
    if count:
        fill += [f"for (j = 0; j < {count}; ++j) {{", f"    for (i = 0; i < {tau}; ++i) {{", "        s->sdp[j][i] = 0;", "    }", "}"]
        settle_sdps = [f"for (j = 0; j < {count}; ++j) {{", f"    for (i = 0; i < {tau}; ++i) {{", "        s->sdp[j][i] = w->sdp[j];", "    }", "}"]
    used |= settle_printer.used

    summary = design_summary(design)
    summary.append(
        f"Fixed point: {word}-bit values, {2 * word}-bit intermediates, rounding {program.rounding}, "
        f"formats from the verification run's ranges x headroom {program.headroom:g} (or [codegen.fixed] ranges)"
    )
    widening, widest = interval_widening_bits(program)
    summary.append(
        f"Cross-check: naive interval propagation encloses the run's ranges but would widen them by up to "
        f"{widening:.1f} bits (at v{widest}), so formats come from the run"
    )
    made = [table for table in program.tables if table is not None]
    if made:
        summary.append("Functions replaced by lookup tables (linear interpolation; the error is the table's alone):")
        summary += [f"  {table.function} on [{table.low:.6g}, {table.high:.6g}]: max error {table.max_error:.3g}" for table in made]

    parameters = "".join(f", {integer} {signal}" for signal, _ in signals)
    nearest = program.rounding == "nearest"
    return FixedRoutine(
        name=name,
        macro_prefix=macro,
        guard=f"{macro}_H",
        version=__version__,
        word=word,
        int_type=f"int{word}_t",
        wide_type=f"int{2 * word}_t",
        int_max=literal((1 << (word - 1)) - 1, word),
        wide_max=literal((1 << (2 * word - 2)) - 1, 2 * word),
        down_rounding="rounded to nearest (half up)" if nearest else "rounded down",
        down_lines=(f"x += ({wide})1 << (bits - 1);",) if nearest else (),
        divide_rounding="rounded half away from zero" if nearest else "truncated toward zero",
        divide_lines=(
            "if (2 * (n % d < 0 ? -(n % d) : n % d) >= (d < 0 ? -d : d)) {",
            "    q += ((n < 0) == (d < 0)) ? 1 : -1;",
            "}",
        ) if nearest else (),
        summary=tuple(summary),
        status_flags=flag_macros(macro, FIXED_STATUS_FLAGS),
        formats=tuple(formats),
        slot_lines=tuple(slot_lines),
        tables=tuple(tables),
        gain_fields=tuple(gains),
        state_fields=tuple(state),
        sample_fields=tuple(sample),
        gains_statements=tuple(gains_statements),
        law_statements=tuple(law_statements),
        quotient=quotient,
        divisor_magnitude="(w->gains.divisor < 0 ? -w->gains.divisor : w->gains.divisor)",
        b_min=literal(program.b_min, word),
        limit_statements=tuple(limits),
        commit_declarations=_loop_indices(commit),
        commit_lines=tuple(commit),
        settle_declarations=_loop_indices(fill + settle_sdps),
        settle_fill=tuple(fill),
        settle_sdps=tuple(settle_sdps),
        signal_parameters=parameters,
        clip_signals=tuple(f"sample.signal[{index}] = {name}_narrow(({wide}){signal}, status);" for index, (signal, _) in enumerate(signals)),
        signal_names=", ".join(signal for signal, _ in signals),
        usage_arguments=", ".join(["y_k", "r_k"] + [f"{signal}_k" for signal, _ in signals]),
        uses_up="up" in used,
        uses_down="down" in used or "lookup" in used,
        uses_divide="divide" in used,
        uses_lookup="lookup" in used,
        uses_min="min" in used,
        uses_max="max" in used,
    )


def generate_fixed_sources(program: FixedProgram) -> GeneratedSources:
    """Render ``NAME.h``, ``NAME.c`` and the cffi declarations of the integer controller."""
    routine = fixed_routine(program)
    return render(routine, ("fixed.h.j2", "fixed.c.j2", "fixed_cdef.h.j2"), routine.name)
