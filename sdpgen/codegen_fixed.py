"""Codegen for ``real = "fixed"``: a :class:`~sdpgen.fixedpoint.FixedProgram` becomes C99.

The routine layer decides every line from the program's plans (the same
plans the Python twin executes); ``templates/fixed.*.j2`` only lay them out.
"""

from __future__ import annotations

from dataclasses import dataclass

from . import __version__
from .codegen import (
    STATUS_FLAGS,
    Field,
    GeneratedSources,
    Statement,
    StatusFlag,
    _environment,
    _loop_indices,
    _shift_loop,
    commit_histories,
    controller_fields,
    design_summary,
    fill_histories,
)
from .fixedpoint import SATURATED, FixedProgram, interval_widening_bits

__all__ = ["FixedFormat", "FixedRoutine", "fixed_routine", "generate_fixed_sources"]

FIXED_STATUS_FLAGS = STATUS_FLAGS + (("SATURATED", SATURATED, "a value reached the limit of its Q format (or a table's range) and was saturated"),)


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
    status_flags: tuple[StatusFlag, ...]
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


def _literal(value: int, word: int) -> str:
    return f"INT{word}_C({value})"


def _power_literal(frac: int) -> str:
    text = f"{2.0 ** frac:.17g}"
    return text if ("e" in text or "." in text) else text + ".0"


class _Printer:
    """C text of the program's nodes, from their plans."""

    def __init__(self, program: FixedProgram, context: str):
        self.program = program
        self.context = context  # "gains" (w-> is the sample) or "law" (sample. is)
        name = program.design.model.name
        self.name = name
        self.wide = f"{name}_wide"
        self.integer = f"{name}_int"
        self.signal_names = [signal for signal, _ in program.design.signal_history]
        self.used: set[str] = set()

    def ref(self, ref: tuple) -> str:
        kind = ref[0]
        sample = "w->" if self.context == "gains" else "sample."
        if kind in ("y", "r"):
            return kind
        if kind == "signal":
            return f"{sample}signal[{ref[1]}]"
        if kind == "y_hist":
            return f"s->y[{ref[1]}]"
        if kind == "u_hist":
            return f"s->u[{ref[1]}]"
        if kind == "sig_hist":
            return f"s->signal_{self.signal_names[ref[1]]}[{ref[2]}]"
        if kind == "sdp":
            return f"s->sdp[{ref[1]}][{ref[2]}]"
        if kind == "yd":
            return f"s->yd[{ref[1]}]"
        if kind == "r_last":
            return "s->r"
        member = "divisor" if ref[1] == "divisor" else f"{ref[1]}[{ref[2]}]"
        return f"s->previous.{member}" if kind == "previous" else f"{sample}gains.{member}"

    def operand(self, index: int) -> str:
        plan = self.program.plans[index]
        if plan[0] == "load":
            return self.ref(plan[1])
        if plan[0] == "const":
            return _literal(plan[1], self.program.word)
        return f"v{index}"

    def wide_operand(self, index: int) -> str:
        return f"({self.wide}){self.operand(index)}"

    def scale(self, text: str, shift: int) -> str:
        if shift > 0:
            self.used.add("down")
            return f"{self.name}_down({text}, {shift})"
        if shift < 0:
            self.used.add("up")
            return f"{self.name}_up({text}, {-shift}, status)"
        return text

    def narrow(self, text: str) -> str:
        return f"{self.name}_narrow({text}, status)"

    def result(self, text: str, checked: bool) -> str:
        """Saturate where overflow is possible; elsewhere the formats prove the value fits."""
        return self.narrow(text) if checked else f"({self.integer})({text})"

    def power(self, bits: int) -> str:
        return _literal(1 << bits, 2 * self.program.word)

    def expression(self, index: int) -> str:
        plan = self.program.plans[index]
        kind = plan[0]
        if kind == "negate":
            return f"({self.integer})-{self.operand(plan[1])}"
        if kind == "abs":
            operand = self.operand(plan[1])
            return f"({operand} < 0 ? ({self.integer})-{operand} : {operand})"
        if kind == "sum":
            total = ""
            for a, b, sign, shift in plan[1]:
                text = self.wide_operand(a) if b is None else f"{self.wide_operand(a)} * {self.operand(b)}"
                if shift > 0:
                    text = self.scale(text, shift)
                elif shift < 0:
                    text = f"{text} * {self.power(-shift)}"  # fits by construction: no saturation needed
                if not total:
                    total = text if sign > 0 else f"-({text})"
                else:
                    total += f" + {text}" if sign > 0 else f" - {text}"
            return self.result(self.scale(f"({total})" if plan[2] else total, plan[2]), plan[3])
        if kind == "product":
            return self.result(self.scale(f"{self.wide_operand(plan[1])} * {self.operand(plan[2])}", plan[3]), plan[4])
        if kind == "quotient":
            self.used.add("divide")
            numerator = self.wide_operand(plan[1])
            if plan[3]:
                numerator += f" * {self.power(plan[3])}"
            divisor = self.wide_operand(plan[2])
            if plan[4] > 0:
                divisor = self.scale(divisor, plan[4])
            elif plan[4] < 0:
                divisor = f"{divisor} * {self.power(-plan[4])}"
            return f"{self.name}_divide({numerator}, {divisor}, status)"
        if kind in ("min", "max"):
            candidates = [self.narrow(self.scale(self.wide_operand(operand), -shift)) for operand, shift in plan[1]]
            result = candidates[0]
            for candidate in candidates[1:]:
                result = f"{self.name}_{kind}({result}, {candidate})"  # a function: each argument evaluated once
                self.used.add(kind)
            return result
        if kind == "table":
            self.used.add("lookup")
            table = self.program.tables[plan[2]]
            return (
                f"{self.name}_lookup({self.name}_table{plan[2]}, {len(table.values) - 1}, "
                f"{_literal(table.start, 2 * self.program.word)}, {table.step_bits}, {self.operand(plan[1])}, status)"
            )
        raise AssertionError(f"no C form for plan {kind}")

    def statements(self, order: list[int]) -> list[Statement]:
        lines = []
        for index in order:
            kind = self.program.plans[index][0]
            if kind in ("load", "const", "fused"):
                continue
            node = self.program.nodes[index]
            comment = ""
            frac = self.program.fracs[index]
            q = f"Q{self.program.word - 1 - frac}.{frac}"
            if node.kind == "function":
                comment = f"{self.program.tables[index].function} from table {index}"
            lines.append(Statement(f"const {self.integer} v{index} = {self.expression(index)}; /* {q} */", comment))
        return lines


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
        formats.append(FixedFormat(signal, f"{macro}_{label}_FRAC_BITS", frac, _q_text(word, frac), _power_literal(frac), _power_literal(-frac)))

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
    gains_printer = _Printer(program, "gains")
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

    law_printer = _Printer(program, "law")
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
            values=", ".join(_literal(value, word) for value in table.values),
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
        step = _literal(program.du_max, 2 * word)
        limits += [
            Statement(f"if (({wide})u > ({wide})s->u[0] + {step}) {{ u = {name}_narrow(({wide})s->u[0] + {step}, status); *status |= {macro}_STATUS_RATE_LIMIT; }}",
                      "rate limit from the last applied u, then the magnitude limit (which wins)"),
            Statement(f"if (({wide})u < ({wide})s->u[0] - {step}) {{ u = {name}_narrow(({wide})s->u[0] - {step}, status); *status |= {macro}_STATUS_RATE_LIMIT; }}"),
        ]
    # A limit at or past the format's own limit can never bind (u saturates there first).
    if program.u_max is not None and program.u_max < program.limit:
        limits.append(Statement(f"if (u > {_literal(program.u_max, word)}) {{ u = {_literal(program.u_max, word)}; *status |= {macro}_STATUS_U_LIMIT; }}"))
    if program.u_min is not None and program.u_min > -program.limit:
        limits.append(Statement(f"if (u < {_literal(program.u_min, word)}) {{ u = {_literal(program.u_min, word)}; *status |= {macro}_STATUS_U_LIMIT; }}"))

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

    settle_printer = _Printer(program, "gains")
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
        int_max=_literal((1 << (word - 1)) - 1, word),
        wide_max=_literal((1 << (2 * word - 2)) - 1, 2 * word),
        down_rounding="rounded to nearest (half up)" if nearest else "rounded down",
        down_lines=(f"x += ({wide})1 << (bits - 1);",) if nearest else (),
        divide_rounding="rounded half away from zero" if nearest else "truncated toward zero",
        divide_lines=(
            "if (2 * (n % d < 0 ? -(n % d) : n % d) >= (d < 0 ? -d : d)) {",
            "    q += ((n < 0) == (d < 0)) ? 1 : -1;",
            "}",
        ) if nearest else (),
        summary=tuple(summary),
        status_flags=tuple(StatusFlag(f"{macro}_STATUS_{flag}", f"{value}u", comment) for flag, value, comment in FIXED_STATUS_FLAGS),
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
        b_min=_literal(program.b_min, word),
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
    environment = _environment()
    context = {"routine": routine}
    return GeneratedSources(
        name=routine.name,
        header_name=f"{routine.name}.h",
        header=environment.get_template("fixed.h.j2").render(context),
        source_name=f"{routine.name}.c",
        source=environment.get_template("fixed.c.j2").render(context),
        cdef=environment.get_template("fixed_cdef.h.j2").render(context),
    )
