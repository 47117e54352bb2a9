"""The interval cross-check of the scaling run: naive interval propagation over the program."""

from __future__ import annotations

import math

from .ir import NodeKind
from .plans import FixedProgram
from .rules import RULES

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
        intervals.append(RULES[node.kind].interval(program, index, node, operands))
    return tuple(intervals)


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
        if program.nodes[index].kind in (NodeKind.LOAD, NodeKind.CONST) or not (seen > 0.0 and math.isfinite(seen)):
            continue
        bound = max(abs(low), abs(high))
        extra = math.inf if not math.isfinite(bound) else math.log2(max(bound, seen) / seen)
        if extra > worst:
            worst, where = extra, index
    return worst, where
