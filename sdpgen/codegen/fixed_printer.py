"""The fixed-point C printer: one planned node of a :class:`~sdpgen.fixedpoint.FixedProgram` to C text.

Each plan type of :mod:`sdpgen.fixedpoint.rules` has one C rule here
(:data:`C_RULES`), mirroring the twin rule of the kind that makes it (its
``KindRules.twin``); the two are independent code, and their agreement is
the bit-exactness check. The C rules live here rather than beside the other
rules of their kind because codegen sits above the fixed-point stage;
``tests/unit/test_fixed_rules.py`` checks that every plan type has one.
"""

from __future__ import annotations

from typing import Any, Callable

from ..fixedpoint import FixedProgram
from ..fixedpoint.rules import (
    AbsPlan,
    Atan2Plan,
    ConstPlan,
    FusedPlan,
    LoadPlan,
    LookupPlan,
    MinMaxPlan,
    NegatePlan,
    ProductPlan,
    QuotientPlan,
    SignPlan,
    SumPlan,
)
from .floating import Statement

__all__ = ["FixedPrinter", "C_RULES", "INLINE_PLANS", "literal", "power_literal"]


def literal(value: int, word: int) -> str:
    return f"INT{word}_C({value})"


def power_literal(frac: int) -> str:
    text = f"{2.0 ** frac:.17g}"
    return text if ("e" in text or "." in text) else text + ".0"


class FixedPrinter:
    """C text of the program's nodes, from their plans."""

    def __init__(self, program: FixedProgram, context: str):
        self.program = program
        self.context = context  # "gains" (sample-> is the sample) or "law" (sample. is)
        name = program.design.model.name
        self.name = name
        self.wide = f"{name}_wide"
        self.integer = f"{name}_int"
        self.signal_names = [signal for signal, _ in program.design.signal_history]
        self.used: set[str] = set()

    def ref(self, ref: tuple) -> str:
        kind = ref[0]
        sample = "sample->" if self.context == "gains" else "sample."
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
        """A node where it is read: a load's place, a constant's literal, else its variable."""
        plan = self.program.plans[index]
        if isinstance(plan, LoadPlan):
            return self.ref(plan.ref)
        if isinstance(plan, ConstPlan):
            return literal(plan.value, self.program.word)
        return f"v{index}"

    def wide_operand(self, index: int) -> str:
        return f"({self.wide}){self.operand(index)}"

    def product(self, a: int, b: int) -> str:
        """The exact wide product of two nodes: NAME_mul for 32-bit words (no 64 x 64 library call on ARMv6-M)."""
        if self.program.word == 32:
            self.used.add("mul")
            return f"{self.name}_mul({self.operand(a)}, {self.operand(b)})"
        return f"{self.wide_operand(a)} * {self.operand(b)}"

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
        return literal(1 << bits, 2 * self.program.word)

    def expression(self, index: int) -> str:
        """The C expression of a computed node."""
        plan = self.program.plans[index]
        rule = C_RULES.get(type(plan))
        if rule is None:
            raise AssertionError(f"no C form for plan {type(plan).__name__}")
        return rule(self, plan)

    def statements(self, order: list[int]) -> list[Statement]:
        lines = []
        for index in order:
            plan = self.program.plans[index]
            if isinstance(plan, INLINE_PLANS):
                continue
            comment = ""
            frac = self.program.fracs[index]
            q = f"Q{self.program.word - 1 - frac}.{frac}"
            if isinstance(plan, LookupPlan):
                comment = f"{self.program.tables[plan.table].function} from table {index}"
            lines.append(Statement(f"const {self.integer} v{index} = {self.expression(index)}; /* {q} */", comment))
        return lines


#: Plans with no statement of their own: read in place (:meth:`FixedPrinter.operand`), or accumulated inside their sum.
INLINE_PLANS = (LoadPlan, ConstPlan, FusedPlan)


# ---------------------------------------------------------------- one C rule per plan type
# Each mirrors the twin rule of the kind that makes the plan (sdpgen.fixedpoint.rules).


def _negate(printer: FixedPrinter, plan: NegatePlan) -> str:
    return f"({printer.integer})-{printer.operand(plan.operand)}"


def _abs(printer: FixedPrinter, plan: AbsPlan) -> str:
    operand = printer.operand(plan.operand)
    return f"({operand} < 0 ? ({printer.integer})-{operand} : {operand})"


def _sign(printer: FixedPrinter, plan: SignPlan) -> str:
    operand, one = printer.operand(plan.operand), literal(plan.one, printer.program.word)
    zero = literal(0, printer.program.word)
    return f"({printer.integer})(({operand} > {zero}) ? {one} : (({operand} < {zero}) ? -{one} : {zero}))"


def _sum(printer: FixedPrinter, plan: SumPlan) -> str:
    total = ""
    for term in plan.terms:
        text = printer.wide_operand(term.operand) if term.factor is None else printer.product(term.operand, term.factor)
        if term.shift > 0:
            text = printer.scale(text, term.shift)
        elif term.shift < 0:
            text = f"{text} * {printer.power(-term.shift)}"  # fits by construction: no saturation needed
        if not total:
            total = text if term.sign > 0 else f"-({text})"
        else:
            total += f" + {text}" if term.sign > 0 else f" - {text}"
    return printer.result(printer.scale(f"({total})" if plan.shift else total, plan.shift), plan.checked)


def _product(printer: FixedPrinter, plan: ProductPlan) -> str:
    return printer.result(printer.scale(printer.product(plan.a, plan.b), plan.shift), plan.checked)


def _quotient(printer: FixedPrinter, plan: QuotientPlan) -> str:
    printer.used.add("divide")
    numerator = printer.wide_operand(plan.numerator)
    if plan.scale_up:
        numerator += f" * {printer.power(plan.scale_up)}"
    divisor = printer.wide_operand(plan.divisor)
    if plan.rest > 0:
        divisor = printer.scale(divisor, plan.rest)
    elif plan.rest < 0:
        divisor = f"{divisor} * {printer.power(-plan.rest)}"
    return f"{printer.name}_divide({numerator}, {divisor}, status)"


def _min_max(printer: FixedPrinter, plan: MinMaxPlan) -> str:
    candidates = []  # each operand in the common format, in the wide type
    for term in plan.operands:
        text = printer.wide_operand(term.operand)
        if term.align > 0:
            text = f"{text} * {printer.power(term.align)}"  # at most word - 1 bits: fits, no saturation needed
        elif term.align < 0:
            text = printer.scale(text, -term.align)
        candidates.append(text)
    result = candidates[0]
    for candidate in candidates[1:]:
        result = f"{printer.name}_{plan.pick}({result}, {candidate})"  # a function: each argument evaluated once
        printer.used.add(plan.pick)
    return printer.narrow(printer.scale(result, plan.shift))


def _lookup(printer: FixedPrinter, plan: LookupPlan) -> str:
    printer.used.add("lookup")
    table = printer.program.tables[plan.table]
    word = printer.program.word
    return (
        f"{printer.name}_lookup({printer.name}_table{plan.table}, {len(table.values) - 1}, "
        f"{literal(table.start, 2 * word)}, {table.step_bits}, {printer.operand(plan.argument)}, status)"
    )


def _atan2(printer: FixedPrinter, plan: Atan2Plan) -> str:
    printer.used.update(("atan2", "divide", "lookup"))
    table = printer.program.tables[plan.table]
    y = printer.scale(printer.wide_operand(plan.y), plan.align_y)  # to the common format: rounded right shifts
    x = printer.scale(printer.wide_operand(plan.x), plan.align_x)
    angle = (
        f"{printer.name}_atan2({y}, {x}, {printer.name}_table{plan.table}, {len(table.values) - 1}, {table.step_bits}, "
        f"{plan.ratio_bits}, {literal(plan.half_pi, 2 * printer.program.word)}, status)"
    )
    return printer.narrow(printer.scale(angle, plan.shift))


#: Plan type -> its C expression (the plans in INLINE_PLANS have none).
C_RULES: dict[type, Callable[[FixedPrinter, Any], str]] = {
    NegatePlan: _negate,
    AbsPlan: _abs,
    SignPlan: _sign,
    SumPlan: _sum,
    ProductPlan: _product,
    QuotientPlan: _quotient,
    MinMaxPlan: _min_max,
    LookupPlan: _lookup,
    Atan2Plan: _atan2,
}
