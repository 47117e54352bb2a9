"""The exact comparisons: abs, sign, min and max (integer comparisons, no table)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..arithmetic import down, narrow, scale
from ..formats import frac_bits
from ..ir import Node, NodeKind
from .base import FormatContext, Interval, KindRules, Plan, PlanContext

if TYPE_CHECKING:
    from ...design import Design
    from ..plans import FixedProgram

__all__ = ["AbsPlan", "AbsRules", "SignPlan", "SignRules", "Aligned", "MinMaxPlan", "MinMaxRules"]


# ---------------------------------------------------------------- abs


@dataclass(frozen=True)
class AbsPlan(Plan):
    """``|operand|`` in the operand's format."""

    operand: int


class AbsRules(KindRules):
    """``abs``: the operand's format; with symmetric saturation it cannot overflow."""

    kinds = (NodeKind.ABS,)
    plan_types = (AbsPlan,)
    calls = {"Abs": NodeKind.ABS}

    def double(self, design: Design, node: Node, operands: list[float]) -> float:
        return abs(operands[0])

    def format(self, formats: FormatContext, index: int, node: Node) -> int | None:
        return formats.known.get(node.operands[0])

    def plan(self, planning: PlanContext, index: int, node: Node) -> Plan:
        return AbsPlan(node.operands[0])

    def interval(self, program: FixedProgram, index: int, node: Node, operands: list[Interval]) -> Interval:
        low, high = operands[0]
        return (0.0 if low <= 0.0 <= high else min(abs(low), abs(high)), max(abs(low), abs(high)))

    def twin(self, program: FixedProgram, plan: AbsPlan, values: dict[int, int], flags: list[int]) -> int:
        return abs(values[plan.operand])


# ---------------------------------------------------------------- sign


@dataclass(frozen=True)
class SignPlan(Plan):
    """``sign(operand)``: ``one``, 0 or ``-one`` (``one`` is 1 in the node's format, exact)."""

    operand: int
    one: int  # 1.0 in the node's format: 2**frac


class SignRules(KindRules):
    """``sign`` (Coulomb friction): 1, 0 or -1 in the finest format that holds 1, two integer comparisons."""

    kinds = (NodeKind.SIGN,)
    plan_types = (SignPlan,)
    calls = {"sign": NodeKind.SIGN}

    def double(self, design: Design, node: Node, operands: list[float]) -> float:
        return float((operands[0] > 0.0) - (operands[0] < 0.0))

    def format(self, formats: FormatContext, index: int, node: Node) -> int | None:
        return frac_bits(1.0, formats.word)  # -1, 0, 1: the finest format that holds 1 exactly

    def plan(self, planning: PlanContext, index: int, node: Node) -> Plan:
        return SignPlan(node.operands[0], 1 << planning.fracs[index])

    def interval(self, program: FixedProgram, index: int, node: Node, operands: list[Interval]) -> Interval:
        low, high = operands[0]  # sign does not decrease: the interval's ends map to the result's
        return (float((low > 0.0) - (low < 0.0)), float((high > 0.0) - (high < 0.0)))

    def twin(self, program: FixedProgram, plan: SignPlan, values: dict[int, int], flags: list[int]) -> int:
        value = values[plan.operand]
        return plan.one if value > 0 else -plan.one if value < 0 else 0


# ---------------------------------------------------------------- min and max


@dataclass(frozen=True)
class Aligned:
    """A min/max operand brought to the plan's common format, in the wide type."""

    operand: int
    align: int  # >= 0: times 2**align (at most word - 1: exact); < 0: divided by 2**-align (rounded)


@dataclass(frozen=True)
class MinMaxPlan(Plan):
    """The least or greatest of the operands, compared in one common format, then brought to the node's.

    The common format is the finest of the operands' (or, where their formats
    lie more than ``word - 1`` bits apart, the coarsest's plus ``word - 1``),
    so aligning an operand never saturates; only the result is saturated, and
    only where it exceeds its own format.
    """

    pick: str  # "min" or "max", as the node kind and the C helper NAME_min / NAME_max
    operands: tuple[Aligned, ...]
    shift: int  # common format to the node's format (s < 0 saturating), then saturated to word bits


class MinMaxRules(KindRules):
    """``min`` and ``max`` (one rules object, one plan type): compared in a common format, then the pick's."""

    kinds = (NodeKind.MIN, NodeKind.MAX)
    plan_types = (MinMaxPlan,)
    calls = {"Min": NodeKind.MIN, "Max": NodeKind.MAX}
    commutative = True

    def double(self, design: Design, node: Node, operands: list[float]) -> float:
        return min(operands) if node.kind == NodeKind.MIN else max(operands)

    def format(self, formats: FormatContext, index: int, node: Node) -> int | None:
        return formats.observed(index)

    def plan(self, planning: PlanContext, index: int, node: Node) -> Plan:
        fracs = [planning.fracs[operand] for operand in node.operands]
        common = min(max(fracs), min(fracs) + planning.word - 1)  # every left alignment fits the wide type
        aligned = tuple(Aligned(operand, max(-planning.most, common - frac)) for operand, frac in zip(node.operands, fracs))
        return MinMaxPlan(node.kind.value, aligned, planning.clamp(common - planning.fracs[index]))

    def interval(self, program: FixedProgram, index: int, node: Node, operands: list[Interval]) -> Interval:
        pick = min if node.kind == NodeKind.MIN else max
        return (pick(low for low, _ in operands), pick(high for _, high in operands))

    def twin(self, program: FixedProgram, plan: MinMaxPlan, values: dict[int, int], flags: list[int]) -> int:
        candidates = [
            values[term.operand] << term.align if term.align >= 0 else down(values[term.operand], -term.align, program.rounding)
            for term in plan.operands
        ]  # in the common format: exact left shifts, rounded right shifts
        picked = min(candidates) if plan.pick == "min" else max(candidates)
        return narrow(scale(picked, plan.shift, program.rounding, program.wide_limit, flags), program.limit, flags)
