"""The interval cross-check of the scaling run: naive interval propagation over the program."""

from __future__ import annotations

import math

from .formats import to_real
from .plans import FixedProgram

__all__ = ["interval_ranges", "interval_widening_bits"]


def interval_ranges(program: FixedProgram) -> tuple[tuple[float, float], ...]:
    """Naive interval propagation: each node's range from its operands' intervals.

    Loads start from their observed ranges; every other node's interval
    follows from its operands' intervals alone (a function node from its
    table's values). It encloses every observed value, and through the f-bar
    recursion it is far wider than what the run saw, which is why formats
    come from the run: this is only a cross-check of the scaling run.
    """
    intervals: list[tuple[float, float]] = []
    for index, node in enumerate(program.nodes):
        operands = [intervals[i] for i in node.operands]
        kind = node.kind
        if kind == "load":
            interval = program.observed[index]
        elif kind == "const":
            interval = (node.value, node.value)
        elif kind == "sum":
            interval = (math.fsum(low for low, _ in operands), math.fsum(high for _, high in operands))
        elif kind == "product":
            (a, b), (c, d) = operands
            corners = [a * c, a * d, b * c, b * d]
            interval = (min(corners), max(corners))
        elif kind == "quotient":
            (a, b), (c, d) = operands
            if c <= 0.0 <= d:
                interval = (-math.inf, math.inf)
            else:
                corners = [a / c, a / d, b / c, b / d]
                interval = (min(corners), max(corners))
        elif kind == "negate":
            interval = (-operands[0][1], -operands[0][0])
        elif kind == "abs":
            low, high = operands[0]
            interval = (0.0 if low <= 0.0 <= high else min(abs(low), abs(high)), max(abs(low), abs(high)))
        elif kind in ("min", "max"):
            pick = min if kind == "min" else max
            interval = (pick(low for low, _ in operands), pick(high for _, high in operands))
        else:
            table = program.tables[index]
            values = [to_real(value, program.fracs[index]) for value in table.values]
            interval = (min(values), max(values))
        intervals.append(interval)
    return tuple(intervals)


def interval_widening_bits(program: FixedProgram) -> tuple[float, int]:
    """The most bits naive intervals would add to any node's format, and that node."""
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
