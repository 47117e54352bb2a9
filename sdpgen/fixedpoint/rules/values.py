"""The values read in place: loads of the state or the inputs, and constants."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..formats import frac_bits, to_integer
from ..ir import Node, NodeKind, slot_of
from .base import ConstPlan, FormatContext, Interval, KindRules, LoadPlan, Plan, PlanContext

if TYPE_CHECKING:
    from ...design import Design
    from ..plans import FixedProgram

__all__ = ["LoadRules", "ConstRules"]


class LoadRules(KindRules):
    """A stored or input value: the state machine reads it (``StateMachine._load``), the C names its place."""

    kinds = (NodeKind.LOAD,)
    plan_types = (LoadPlan,)

    def double(self, design: Design, node: Node, operands: list[float]) -> float:
        raise AssertionError("a load is read by the state machine, never evaluated")

    def format(self, formats: FormatContext, index: int, node: Node) -> int | None:
        place = slot_of(node.ref)
        writer = formats.writers.get(place)
        if place not in formats.slot_fracs and writer in formats.known:
            formats.slot_fracs[place] = formats.known[writer]
        return formats.slot_fracs.get(place)

    def plan(self, planning: PlanContext, index: int, node: Node) -> Plan:
        return LoadPlan(node.ref)

    def interval(self, program: FixedProgram, index: int, node: Node, operands: list[Interval]) -> Interval:
        return program.observed[index]

    def twin(self, program: FixedProgram, plan: Plan, values: dict[int, int], flags: list[int]) -> int:
        raise AssertionError("a load is read by the state machine, never evaluated")


class ConstRules(KindRules):
    """A constant, in the finest format that holds it, written as a literal where it is used."""

    kinds = (NodeKind.CONST,)
    plan_types = (ConstPlan,)

    def double(self, design: Design, node: Node, operands: list[float]) -> float:
        return node.value

    def format(self, formats: FormatContext, index: int, node: Node) -> int | None:
        return frac_bits(abs(node.value), formats.word) if node.value else formats.word - 1

    def plan(self, planning: PlanContext, index: int, node: Node) -> Plan:
        return ConstPlan(to_integer(node.value, planning.fracs[index], planning.word))

    def interval(self, program: FixedProgram, index: int, node: Node, operands: list[Interval]) -> Interval:
        return (node.value, node.value)

    def twin(self, program: FixedProgram, plan: ConstPlan, values: dict[int, int], flags: list[int]) -> int:
        return plan.value
