"""The interval cross-check of the scaling run: naive interval propagation over the program."""

from __future__ import annotations

import math
from typing import Callable

from .formats import to_real
from .ir import Node
from .plans import FixedProgram

__all__ = ["interval_ranges", "interval_widening_bits"]


def interval_ranges(program: FixedProgram) -> tuple[tuple[float, float], ...]:
    """Naive interval propagation: each node's range from its operands' intervals.

    Loads start from their observed ranges; every other node's interval
    follows from its operands' intervals alone (a function node from its
    table's values). It encloses every observed value, and through the f-bar
    recursion it is far wider than what the run saw, which is why formats
    come from the run: this is only a cross-check of the scaling run.

    Parameters
    ----------
    program : FixedProgram

    Returns
    -------
    tuple of (low, high)
        Per node, in real units.
    """
    intervals: list[tuple[float, float]] = []
    for index, node in enumerate(program.nodes):
        operands = [intervals[i] for i in node.operands]
        intervals.append(_INTERVAL_RULES[node.kind](program, index, node, operands))
    return tuple(intervals)


Interval = tuple[float, float]


def _product(program: FixedProgram, index: int, node: Node, operands: list[Interval]) -> Interval:
    (a, b), (c, d) = operands
    corners = [a * c, a * d, b * c, b * d]
    return (min(corners), max(corners))


def _quotient(program: FixedProgram, index: int, node: Node, operands: list[Interval]) -> Interval:
    (a, b), (c, d) = operands
    if c <= 0.0 <= d:
        return (-math.inf, math.inf)
    corners = [a / c, a / d, b / c, b / d]
    return (min(corners), max(corners))


def _abs(program: FixedProgram, index: int, node: Node, operands: list[Interval]) -> Interval:
    low, high = operands[0]
    return (0.0 if low <= 0.0 <= high else min(abs(low), abs(high)), max(abs(low), abs(high)))


def _sign(program: FixedProgram, index: int, node: Node, operands: list[Interval]) -> Interval:
    low, high = operands[0]  # sign does not decrease: the interval's ends map to the result's
    return (float((low > 0.0) - (low < 0.0)), float((high > 0.0) - (high < 0.0)))


def _min_max(program: FixedProgram, index: int, node: Node, operands: list[Interval]) -> Interval:
    pick = min if node.kind == "min" else max
    return (pick(low for low, _ in operands), pick(high for _, high in operands))


def _function(program: FixedProgram, index: int, node: Node, operands: list[Interval]) -> Interval:
    values = [to_real(value, program.fracs[index]) for value in program.tables[index].values]
    return (min(values), max(values))


#: Node kind -> its interval from its operands' (a load: its observed range).
_INTERVAL_RULES: dict[str, Callable[[FixedProgram, int, Node, list[Interval]], Interval]] = {
    "load": lambda program, index, node, operands: program.observed[index],
    "const": lambda program, index, node, operands: (node.value, node.value),
    "sum": lambda program, index, node, operands: (math.fsum(low for low, _ in operands), math.fsum(high for _, high in operands)),
    "product": _product,
    "quotient": _quotient,
    "negate": lambda program, index, node, operands: (-operands[0][1], -operands[0][0]),
    "abs": _abs,
    "sign": _sign,
    "min": _min_max,
    "max": _min_max,
    "function": _function,
}


def interval_widening_bits(program: FixedProgram) -> tuple[float, int]:
    """The most bits naive intervals would add to any node's format, and that node.

    Parameters
    ----------
    program : FixedProgram

    Returns
    -------
    (bits, node) : (float, int)
        ``bits`` may be inf (an interval through a division by zero); node -1
        when no computed node was ever non-zero.
    """
    worst, where = 0.0, -1
    for index, ((low, high), (seen_low, seen_high)) in enumerate(zip(interval_ranges(program), program.observed)):
        seen = max(abs(seen_low), abs(seen_high))
        if program.nodes[index].kind in ("load", "const") or not (seen > 0.0 and math.isfinite(seen)):
            continue
        bound = max(abs(low), abs(high))
        extra = math.inf if not math.isfinite(bound) else math.log2(max(bound, seen) / seen)
        if extra > worst:
            worst, where = extra, index
    return worst, where
