"""One-argument functions (atan, tanh, exp, ..., a model file's tables, non-integer powers): lookup tables.

The lowering makes a function node of every call the registry marks
``tabulated`` (:data:`sdpgen.expr.functions.TABULATED_FUNCTIONS`), of every
``table<i>`` and of powers with a constant non-integer exponent or a constant
base (:mod:`sdpgen.fixedpoint.lowering`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ...expr.functions import TABULATED_FUNCTIONS
from ..arithmetic import interpolate
from ..formats import to_real
from ..ir import Node, NodeKind
from ..tables import make_table, true_function
from .base import FormatContext, Interval, KindRules, Plan, PlanContext

if TYPE_CHECKING:
    from ...design import Design
    from ..plans import FixedProgram

__all__ = ["LookupPlan", "FunctionRules"]


@dataclass(frozen=True)
class LookupPlan(Plan):
    """A one-argument function, linearly interpolated in its table."""

    argument: int
    table: int  # index into FixedProgram.tables (the node's own index)


class FunctionRules(KindRules):
    """A one-argument function, tabulated over its argument's widened observed range (its values' format follows)."""

    kinds = (NodeKind.FUNCTION,)
    plan_types = (LookupPlan,)

    def lower_call(self, name: str, operands: tuple[int, ...]) -> Node | None:
        if len(operands) == 1 and (name in TABULATED_FUNCTIONS or (name.startswith("table") and name[5:].isdigit())):
            return Node(NodeKind.FUNCTION, operands, function=name)
        return None

    def double(self, design: Design, node: Node, operands: list[float]) -> float:
        try:
            return true_function(design, node)(operands[0])
        except (ValueError, OverflowError, ZeroDivisionError):  # outside the function's domain
            return math.nan

    def format(self, formats: FormatContext, index: int, node: Node) -> int | None:
        argument = node.operands[0]
        if argument not in formats.known:
            return None
        formats.tables[index], frac = make_table(
            formats.lowered.design, node, formats.known[argument], formats.low[argument], formats.high[argument],
            formats.magnitude(index) * formats.headroom, formats.options, formats.word,
        )
        return frac

    def plan(self, planning: PlanContext, index: int, node: Node) -> Plan:
        return LookupPlan(node.operands[0], index)

    def interval(self, program: FixedProgram, index: int, node: Node, operands: list[Interval]) -> Interval:
        values = [to_real(value, program.fracs[index]) for value in program.tables[index].values]
        return (min(values), max(values))

    def twin(self, program: FixedProgram, plan: LookupPlan, values: dict[int, int], flags: list[int]) -> int:
        table = program.tables[plan.table]
        return interpolate(table.values, table.start, table.step_bits, values[plan.argument], program.rounding, flags)
