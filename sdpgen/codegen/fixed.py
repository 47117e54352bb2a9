"""Codegen for ``real = "fixed"``: a :class:`~sdpgen.fixedpoint.FixedProgram` becomes the typed data of its C.

The routine layer decides every line from the program's plans (the same
plans the Python twin executes) on top of what both builds share
(:mod:`sdpgen.codegen.routine`); :mod:`sdpgen.codegen.fixed_printer` prints
each planned node; ``templates/fixed.*.j2`` extend the shared skeleton
``base.*.j2`` and lay it out.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..contract import FIXED_STATUS_FLAGS
from ..fixedpoint import FixedProgram, interval_widening_bits, start_integers
from .fixed_printer import FixedPrinter, literal, power_literal
from .render import GeneratedSources, render
from .routine import InputLimits, Routine, Statement, design_summary, shared_fields, start_of

__all__ = ["FixedFormat", "TableArray", "Helpers", "FixedRoutine", "fixed_routine", "generate_fixed_sources"]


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
class TableArray:
    """One function table as a C array: its name, its comment and its values (in the node's format) as literals."""

    name: str  # C array name
    comment: str
    values: tuple[str, ...]  # integer literals (the lookup's constants are in each call)


@dataclass(frozen=True)
class Helpers:
    """The static helper functions the printed code calls (an unused one would be a warning)."""

    up: bool
    down: bool
    mul: bool
    divide: bool
    long_divide: bool  # divide with 64-bit intermediates: its ARMv6-M branch (no 64-bit library division)
    lookup: bool
    min: bool
    max: bool
    atan2: bool


@dataclass(frozen=True)
class FixedRoutine(Routine):
    """The shared skeleton's data plus what integer arithmetic needs."""

    word: int
    int_type: str  # "int32_t" or "int16_t"
    wide_type: str  # twice the word
    int_max: str  # 2^(word-1) - 1, as a literal
    wide_max: str  # 2^(2 word - 2) - 1, as a literal
    nearest: bool  # shifts round half up and divisions half away from zero (else floor and truncation)
    formats: tuple[FixedFormat, ...]  # y, r, u, then the measured signals
    slot_lines: tuple[str, ...]  # the Q format of every stored value, for the header
    tables: tuple[TableArray, ...]
    law_statements: tuple[Statement, ...]  # NAME_step: the numerator's nodes
    quotient: str  # C expression of u_k (the one division of the law)
    helpers: Helpers


def _q_text(word: int, frac: int) -> str:
    return f"Q{word - 1 - frac}.{frac}: integer * 2^{-frac}, range +-{2.0 ** (word - 1 - frac):g}"


def _formats(program: FixedProgram) -> tuple[FixedFormat, ...]:
    design = program.design
    macro, word = design.model.name.upper(), program.word
    formats = []
    for signal, slot in [("y", "y"), ("r", "r"), ("u", "u")] + [(signal, f"signal{i}") for i, (signal, _) in enumerate(design.signal_history)]:
        frac = program.slot_frac(slot)
        # y, r, u in capitals; a measured signal keeps its own spelling behind SIGNAL_, so
        # that signals "Y" or "w" and "W" cannot give one macro twice
        label = signal.upper() if slot in ("y", "r", "u") else f"SIGNAL_{signal}"
        formats.append(FixedFormat(signal, f"{macro}_{label}_FRAC_BITS", frac, _q_text(word, frac), power_literal(frac), power_literal(-frac)))
    return tuple(formats)


def _slot_lines(program: FixedProgram) -> tuple[str, ...]:
    """The header's list of the Q format of every stored value."""
    design = program.design
    n, tau, word = design.model.n, design.model.delay, program.word
    signals = design.signal_history
    labels = {f"sdp{row}": f"{stored.sdp.label} at chi[k+{stored.shift}] (and its history)" for row, stored in enumerate(design.sdps)}
    labels.update({f"fbar{i}": f"fbar[{i}]" for i in range(n)})
    labels.update({f"bg{i}": f"bg[{i}]" for i in range(tau - 1)})
    labels.update({"divisor0": "divisor b_tau", "yd": "design response y_d", "y": "y", "r": "r", "u": "u"})
    labels.update({f"signal{i}": signal for i, (signal, _) in enumerate(signals)})
    order = ["y", "r", "u"] + [f"signal{i}" for i in range(len(signals))] + [f"sdp{row}" for row in range(len(design.sdps))]
    order += [f"fbar{i}" for i in range(n)] + [f"bg{i}" for i in range(tau - 1)] + ["divisor0", "yd"]
    slot_fracs = dict(program.slot_fracs)
    return tuple(f"  {labels[slot]}: Q{word - 1 - slot_fracs[slot]}.{slot_fracs[slot]}" for slot in order if slot in slot_fracs)


def _gains_statements(program: FixedProgram, printer: FixedPrinter) -> tuple[Statement, ...]:
    """Body of NAME_gains: the planned nodes in the twin's order, then the results into ``sample``."""
    lowered = program.lowered
    statements = printer.statements(lowered.gains_order)
    statements.append(Statement("", "results"))
    for row, index in enumerate(lowered.fresh):
        statements.append(Statement(f"sample->sdp[{row}] = {printer.operand(index)};"))
    if lowered.yd_new is not None:
        statements.append(Statement(f"sample->yd = {printer.operand(lowered.yd_new)};"))
    for position, index in enumerate(lowered.fbar):
        statements.append(Statement(f"sample->gains.fbar[{position}] = {printer.operand(index)};"))
    for position, index in enumerate(lowered.bg):
        statements.append(Statement(f"sample->gains.bg[{position}] = {printer.operand(index)};"))
    statements.append(Statement(f"sample->gains.divisor = {printer.operand(lowered.divisor)};"))
    return tuple(statements)


def _tables(program: FixedProgram) -> tuple[TableArray, ...]:
    name, word = program.design.model.name, program.word
    tables = []
    for index, table in enumerate(program.tables):
        if table is None:
            continue
        frac, argument_frac = table.value_frac, table.argument_frac
        tables.append(TableArray(
            name=f"{name}_table{index}",
            comment=(
                f"{table.function} on [{table.low:.6g}, {table.high:.6g}]: {len(table.values)} entries 2^{table.step_bits} "
                f"argument steps apart (argument Q{word - 1 - argument_frac}.{argument_frac}, values Q{word - 1 - frac}.{frac}); "
                f"max interpolation error {table.max_error:.3g}"
            ),
            values=tuple(literal(value, word) for value in table.values),
        ))
    return tuple(tables)


def _limits(program: FixedProgram) -> InputLimits:
    """Every configured limit, in u's format (which covers u_min and u_max): the C states what the header says."""
    word = program.word
    return InputLimits(
        rate=None if program.du_max is None else literal(program.du_max, 2 * word),
        upper=None if program.u_max is None else literal(program.u_max, word),
        lower=None if program.u_min is None else literal(program.u_min, word),
    )


def _summary(program: FixedProgram) -> tuple[str, ...]:
    """The shared summary, then the word, the rounding, the formats' origin and the tables."""
    summary = design_summary(program.design)
    word = program.word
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
    return tuple(summary)


def _start(program: FixedProgram):
    """NAME_init's operating point as integer literals; zero history sets no signal (the sample is zeroed)."""
    y0, u0, values = start_integers(program)
    if program.design.model.operating_point is None:
        return start_of(program.design, "0", "0", ())
    word = program.word
    return start_of(program.design, literal(y0, word), literal(u0, word), tuple((i, literal(v, word)) for i, v in enumerate(values)))


def fixed_routine(program: FixedProgram) -> FixedRoutine:
    """The typed data of the integer C of ``program``.

    Parameters
    ----------
    program : FixedProgram
        The lowered, scaled and planned program of a ``real = "fixed"`` model.

    Returns
    -------
    FixedRoutine
        Struct members, printed statements and expressions, and records the
        templates lay out.
    """
    design = program.design
    name = design.model.name
    n, tau = design.model.n, design.model.delay
    word = program.word
    wide = f"{name}_wide"
    lowered = program.lowered

    gains_printer = FixedPrinter(program, "gains")
    gains_statements = _gains_statements(program, gains_printer)
    law_printer = FixedPrinter(program, "law")
    law_statements = law_printer.statements([index for index in lowered.law_order if index != lowered.u])
    quotient = law_printer.expression(lowered.u)

    # NAME_settle: y0 converted into the formats of the design response and of r
    settle_printer = FixedPrinter(program, "gains")
    y_frac = program.slot_frac("y")

    def converted(target: str) -> str:
        return settle_printer.narrow(settle_printer.scale(f"({wide})y0", y_frac - program.slot_frac(target)))

    design_value = converted("yd") if lowered.yd_new is not None else ""
    settle_command = converted("r")
    used = gains_printer.used | law_printer.used | settle_printer.used

    def q(slot: str) -> str:
        frac = program.slot_frac(slot)
        return f"Q{word - 1 - frac}.{frac}"

    gain_notes = (
        f" ({', '.join(q(f'fbar{i}') for i in range(n))})",
        f" ({', '.join(q(f'bg{i}') for i in range(tau - 1))})",
        f" ({q('divisor0')})",
    )
    magnitude = "(sample->gains.divisor < 0 ? -sample->gains.divisor : sample->gains.divisor)"
    return FixedRoutine(
        **shared_fields(design, f"{name}_int", FIXED_STATUS_FLAGS, gain_notes, design_value, lambda signal: f"{name}_narrow(({wide}){signal}, status)"),
        summary=_summary(program),
        settle_command=settle_command,
        gains_statements=gains_statements,
        assignable=f"{magnitude} >= {literal(program.b_min, word)}",
        limits=_limits(program),
        zero="0",
        start=_start(program),
        word=word,
        int_type=f"int{word}_t",
        wide_type=f"int{2 * word}_t",
        int_max=literal((1 << (word - 1)) - 1, word),
        wide_max=literal((1 << (2 * word - 2)) - 1, 2 * word),
        nearest=program.rounding == "nearest",
        formats=_formats(program),
        slot_lines=_slot_lines(program),
        tables=_tables(program),
        law_statements=tuple(law_statements),
        quotient=quotient,
        helpers=Helpers(
            up="up" in used, down="down" in used or "lookup" in used, mul="mul" in used, divide="divide" in used,
            long_divide="divide" in used and word == 32,
            lookup="lookup" in used, min="min" in used, max="max" in used, atan2="atan2" in used,
        ),
    )


def generate_fixed_sources(program: FixedProgram) -> GeneratedSources:
    """Render ``NAME.h``, ``NAME.c`` and the cffi declarations of the integer controller.

    Parameters
    ----------
    program : FixedProgram

    Returns
    -------
    GeneratedSources
        Laid out through ``fixed.h.j2``, ``fixed.c.j2`` and ``fixed_cdef.h.j2``.
    """
    routine = fixed_routine(program)
    return render(routine, ("fixed.h.j2", "fixed.c.j2", "fixed_cdef.h.j2"), routine.name)
