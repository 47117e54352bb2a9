"""The arithmetic: sums (multiply-accumulate), products, quotients and negation.

The lowering makes these from SymPy's Add, Mul and Pow (:mod:`sdpgen.fixedpoint.lowering`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..arithmetic import divide, down, fit, scale
from ..ir import Node, NodeKind
from .base import FormatContext, Interval, KindRules, Plan, PlanContext

if TYPE_CHECKING:
    from ...design import Design
    from ..plans import FixedProgram

__all__ = [
    "SumTerm", "SumPlan", "SumRules", "ProductPlan", "ProductRules", "QuotientPlan", "QuotientRules",
    "NegatePlan", "NegateRules",
]


# ---------------------------------------------------------------- sum


@dataclass(frozen=True)
class SumTerm:
    """One term of a sum, brought to the sum's working format in the wide type."""

    operand: int  # the term, or the first factor of a fused product
    factor: int | None  # the second factor of a fused product (exact wide product), None for a plain term
    sign: int  # +1 added, -1 subtracted
    shift: int  # to the working format; s < 0 fits by construction (no saturation)


@dataclass(frozen=True)
class SumPlan(Plan):
    """A sum of terms in the finest working format whose worst case fits the wide type."""

    terms: tuple[SumTerm, ...]
    shift: int  # working format to the node's format (s < 0 saturating)
    checked: bool  # saturate to word bits; False where the operands' bounds prove the result fits


class SumRules(KindRules):
    """A sum; a product or negation only it uses is accumulated inside it, unrounded (multiply-accumulate)."""

    kinds = (NodeKind.SUM,)
    plan_types = (SumPlan,)
    commutative = True

    def double(self, design: Design, node: Node, operands: list[float]) -> float:
        return math.fsum(operands)

    def format(self, formats: FormatContext, index: int, node: Node) -> int | None:
        return formats.observed(index)

    def plan(self, planning: PlanContext, index: int, node: Node) -> Plan:
        fracs, word = planning.fracs, planning.word
        terms = []  # (operand, factor, sign, frac of the exact term, bound)
        for operand in node.operands:
            sign, a, b = planning.fused.get(operand, (1, operand, None))
            if b is None:
                terms.append((a, None, sign, fracs[a], planning.bound(a)))
            else:
                terms.append((a, b, sign, fracs[a] + fracs[b], planning.bound(a) * planning.bound(b)))
        total = math.fsum(term[4] for term in terms)
        wide_limit = (1 << (2 * word - 2)) - 1
        finest = max(term[3] for term in terms)
        # the finest working format whose worst-case sum (each rounding one unit) still fits
        work = finest if total == 0.0 else min(finest, math.floor(math.log2((wide_limit - len(terms) - 1) / (total * (1 + 2.0**-40)))))
        planned = tuple(SumTerm(a, b, sign, min(planning.most, term_frac - work)) for a, b, sign, term_frac, _ in terms)
        return SumPlan(planned, planning.clamp(work - fracs[index]), planning.may_overflow(index, total, len(terms) + 1))

    def interval(self, program: FixedProgram, index: int, node: Node, operands: list[Interval]) -> Interval:
        return (math.fsum(low for low, _ in operands), math.fsum(high for _, high in operands))

    def twin(self, program: FixedProgram, plan: SumPlan, values: dict[int, int], flags: list[int]) -> int:
        rounding = program.rounding
        total = 0
        for term in plan.terms:
            value = values[term.operand] if term.factor is None else values[term.operand] * values[term.factor]
            value = down(value, term.shift, rounding) if term.shift > 0 else value << -term.shift  # left shifts fit by construction
            total += value if term.sign > 0 else -value
        return fit(scale(total, plan.shift, rounding, program.wide_limit, flags), plan.checked, program.word, flags)


# ---------------------------------------------------------------- product


@dataclass(frozen=True)
class ProductPlan(Plan):
    """``a*b`` (exact in the wide type) brought to the node's format."""

    a: int
    b: int
    shift: int  # wide product to the node's format (s < 0 saturating)
    checked: bool  # as SumPlan.checked


class ProductRules(KindRules):
    """A product of two operands, exact in the wide type, then brought to the node's format."""

    kinds = (NodeKind.PRODUCT,)
    plan_types = (ProductPlan,)
    commutative = True

    def double(self, design: Design, node: Node, operands: list[float]) -> float:
        return operands[0] * operands[1]

    def format(self, formats: FormatContext, index: int, node: Node) -> int | None:
        return formats.observed(index)

    def plan(self, planning: PlanContext, index: int, node: Node) -> Plan:
        fracs = planning.fracs
        a, b = node.operands
        shift = planning.clamp(fracs[a] + fracs[b] - fracs[index])
        return ProductPlan(a, b, shift, planning.may_overflow(index, planning.bound(a) * planning.bound(b), 1))

    def interval(self, program: FixedProgram, index: int, node: Node, operands: list[Interval]) -> Interval:
        (a, b), (c, d) = operands
        corners = [a * c, a * d, b * c, b * d]
        return (min(corners), max(corners))

    def twin(self, program: FixedProgram, plan: ProductPlan, values: dict[int, int], flags: list[int]) -> int:
        product = values[plan.a] * values[plan.b]
        return fit(scale(product, plan.shift, program.rounding, program.wide_limit, flags), plan.checked, program.word, flags)


# ---------------------------------------------------------------- quotient


@dataclass(frozen=True)
class QuotientPlan(Plan):
    """``(numerator * 2**scale_up) / divisor'`` rounded, saturated, and divisor 0 saturating."""

    numerator: int
    divisor: int
    scale_up: int  # 0 <= scale_up <= word - 1: the numerator's left shift in the wide type
    rest: int  # divisor' = divisor shifted by rest (at most word - 1 up)


class QuotientRules(KindRules):
    """A quotient: the numerator scaled up in the wide type, one rounded, saturating division."""

    kinds = (NodeKind.QUOTIENT,)
    plan_types = (QuotientPlan,)

    def double(self, design: Design, node: Node, operands: list[float]) -> float:
        numerator, divisor = operands
        return numerator / divisor if divisor != 0.0 else math.copysign(math.inf, numerator)

    def format(self, formats: FormatContext, index: int, node: Node) -> int | None:
        return formats.observed(index)

    def plan(self, planning: PlanContext, index: int, node: Node) -> Plan:
        fracs, word = planning.fracs, planning.word
        a, b = node.operands
        total = fracs[index] + fracs[b] - fracs[a]  # quotient integer = a * 2**total / b
        scale_up = max(0, min(total, word - 1))
        rest = total - scale_up  # > 0: divisor shifted down; < 0: divisor shifted up (at most word - 1)
        return QuotientPlan(a, b, scale_up, max(-(word - 1), min(planning.most, rest)))

    def interval(self, program: FixedProgram, index: int, node: Node, operands: list[Interval]) -> Interval:
        (a, b), (c, d) = operands
        if c <= 0.0 <= d:
            return (-math.inf, math.inf)
        corners = [a / c, a / d, b / c, b / d]
        return (min(corners), max(corners))

    def twin(self, program: FixedProgram, plan: QuotientPlan, values: dict[int, int], flags: list[int]) -> int:
        numerator = values[plan.numerator] << plan.scale_up
        divisor = values[plan.divisor]
        divisor = down(divisor, plan.rest, program.rounding) if plan.rest > 0 else divisor << -plan.rest
        return divide(numerator, divisor, program.limit, program.rounding, flags)


# ---------------------------------------------------------------- negation


@dataclass(frozen=True)
class NegatePlan(Plan):
    """``-operand`` in the operand's format (saturation is symmetric: it cannot overflow)."""

    operand: int


class NegateRules(KindRules):
    """Negation, in the operand's format: exact, since every value is symmetric-saturated."""

    kinds = (NodeKind.NEGATE,)
    plan_types = (NegatePlan,)

    def double(self, design: Design, node: Node, operands: list[float]) -> float:
        return -operands[0]

    def format(self, formats: FormatContext, index: int, node: Node) -> int | None:
        return formats.known.get(node.operands[0])

    def plan(self, planning: PlanContext, index: int, node: Node) -> Plan:
        return NegatePlan(node.operands[0])

    def interval(self, program: FixedProgram, index: int, node: Node, operands: list[Interval]) -> Interval:
        return (-operands[0][1], -operands[0][0])

    def twin(self, program: FixedProgram, plan: NegatePlan, values: dict[int, int], flags: list[int]) -> int:
        return -values[plan.operand]
