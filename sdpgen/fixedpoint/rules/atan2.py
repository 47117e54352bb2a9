"""atan2(y, x): the two operands in one format, the ratio of the lesser magnitude to the greater, a table of atan.

The integer form (``NAME_atan2`` in ``templates/fixed.c.j2``, mirrored by
:func:`atan2_integer`): with ``a = min(|y|, |x|) / max(|y|, |x|)`` in [0, 1]
(one rounded division, ``word - 2`` fraction bits, so 1 is exact), the angle
is ``atan(a)`` from a table on [0, 1] (values in ``word - 1`` fraction bits:
atan(1) = pi/4 < 1), ``pi/2 - atan(a)`` where ``|y| > |x|``, ``pi - angle``
where ``x < 0``, and negated where ``y < 0``; atan2(0, 0) is 0. The angle is
then brought to the node's format, which holds pi (or the observed range times
the headroom, where that is smaller). Its error, given the operands in their
common format, is the table's interpolation error, the ratio's rounding
(atan's slope is at most 1), pi/2's rounding (twice at most) and the rounding
to the node's format: :attr:`FunctionTable.max_error` of its table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..arithmetic import divide, down, interpolate, narrow, scale
from ..formats import frac_bits, to_integer, to_real
from ..ir import Node, NodeKind
from ..tables import FunctionTable, interpolation_error
from .base import FormatContext, Interval, KindRules, Plan, PlanContext

if TYPE_CHECKING:
    from ...design import Design
    from ..plans import FixedProgram

__all__ = ["Atan2Plan", "Atan2Rules", "atan2_integer", "atan2_table"]


@dataclass(frozen=True)
class Atan2Plan(Plan):
    """``atan2(y, x)``: y and x in their common format, the angle from the atan table, then the node's format."""

    y: int
    x: int
    align_y: int  # >= 0: y divided by 2**align_y (rounded) to the common format, the coarser of the two
    align_x: int
    table: int  # index into FixedProgram.tables (the node's own): atan on the ratio, in [0, 1]
    ratio_bits: int  # fraction bits of the ratio min/max (word - 2: 1 is exact)
    half_pi: int  # pi/2 in the table's format (word - 1 fraction bits); pi is twice it
    shift: int  # table's format to the node's (s < 0 saturating), then saturated to word bits


def atan2_integer(y: int, x: int, table: FunctionTable, ratio_bits: int, half_pi: int, rounding: str, limit: int,
                  flags: list[int]) -> int:
    """``NAME_atan2``: atan2 of two integers in one format, in the table's format (``table.value_frac``)."""
    magnitude_y, magnitude_x = abs(y), abs(x)
    if magnitude_y == 0 and magnitude_x == 0:
        return 0
    if magnitude_y <= magnitude_x:
        ratio = divide(magnitude_y << ratio_bits, magnitude_x, limit, rounding, flags)
        angle = interpolate(table.values, table.start, table.step_bits, ratio, rounding, flags)
    else:
        ratio = divide(magnitude_x << ratio_bits, magnitude_y, limit, rounding, flags)
        angle = half_pi - interpolate(table.values, table.start, table.step_bits, ratio, rounding, flags)
    if x < 0:
        angle = 2 * half_pi - angle
    return -angle if y < 0 else angle


def _ratio_bits(word: int) -> int:
    return word - 2  # the ratio min/max in [0, 1]: 1 exact, and |y| * 2**ratio_bits stays in the wide type


def _angle_frac(word: int) -> int:
    return word - 1  # the table's values: atan on [0, 1] is at most pi/4 < 1


def _half_pi(word: int) -> int:
    return math.floor(math.ldexp(math.pi / 2, _angle_frac(word)) + 0.5)  # rounded to nearest; wider than the word


def atan2_table(word: int, table_size: int, rounding: str, node_frac: int) -> FunctionTable:
    """The table of atan on the ratio's grid over [0, 1], with at most ``table_size`` entries.

    Its ``max_error`` bounds atan2's own error (see the module): the table's
    interpolation error plus the roundings of the ratio, of pi/2 and of the
    angle into the node's format (``node_frac`` fraction bits).
    """
    ratio_bits, frac = _ratio_bits(word), _angle_frac(word)
    step_bits = max(0, ratio_bits - ((table_size - 1).bit_length() - 1))  # at most table_size - 1 intervals
    count = (1 << (ratio_bits - step_bits)) + 1
    values = tuple(to_integer(math.atan(to_real(i << step_bits, ratio_bits)), frac, word) for i in range(count))
    nearest = rounding == "nearest"
    error = interpolation_error(math.atan, values, 0, step_bits, ratio_bits, frac, rounding, (1 << (word - 1)) - 1)
    error += math.ldexp(1.0, -ratio_bits - nearest)  # the ratio, rounded (atan's slope is at most 1)
    error += math.ldexp(1.0, -frac)  # pi/2 rounded to nearest, at most twice (pi - (pi/2 - atan))
    if frac > node_frac:
        error += math.ldexp(1.0, -node_frac - nearest)  # the angle rounded into the node's format
    return FunctionTable(
        function="atan2(y, x) via atan(min(|y|, |x|) / max(|y|, |x|))", start=0, step_bits=step_bits, values=values,
        low=0.0, high=1.0, max_error=error, argument_frac=ratio_bits, value_frac=frac,
    )


class Atan2Rules(KindRules):
    """``atan2(y, x)`` (both arguments' signs: the full circle), exact octant logic around one table of atan."""

    kinds = (NodeKind.ATAN2,)
    plan_types = (Atan2Plan,)
    calls = {"atan2": NodeKind.ATAN2}

    def double(self, design: Design, node: Node, operands: list[float]) -> float:
        return math.atan2(operands[0], operands[1])

    def format(self, formats: FormatContext, index: int, node: Node) -> int | None:
        # |atan2| <= pi: no coarser format than pi's is ever needed; a finer one where the run stayed smaller
        frac = max(formats.observed(index), frac_bits(math.pi, formats.word))
        options = formats.options
        formats.tables[index] = atan2_table(formats.word, options.table_size, options.rounding, frac)
        return frac

    def plan(self, planning: PlanContext, index: int, node: Node) -> Plan:
        y, x = node.operands
        common = min(planning.fracs[y], planning.fracs[x])  # the coarser: both stay word-sized, the ratio fits
        word = planning.word
        return Atan2Plan(
            y=y, x=x, align_y=min(planning.most, planning.fracs[y] - common), align_x=min(planning.most, planning.fracs[x] - common),
            table=index, ratio_bits=_ratio_bits(word), half_pi=_half_pi(word),
            shift=planning.clamp(_angle_frac(word) - planning.fracs[index]),
        )

    def interval(self, program: FixedProgram, index: int, node: Node, operands: list[Interval]) -> Interval:
        (y_low, y_high), (x_low, x_high) = operands
        if any(math.isnan(end) for end in (y_low, y_high, x_low, x_high)):
            return (-math.pi, math.pi)
        if y_low <= 0.0 <= y_high and x_low <= 0.0:  # the box meets the origin or the cut along the negative x axis
            return (-math.pi, math.pi)
        corners = [math.atan2(y, x) for y in (y_low, y_high) for x in (x_low, x_high)]
        return (min(corners), max(corners))  # off the cut the angle is extreme at a corner of the box

    def twin(self, program: FixedProgram, plan: Atan2Plan, values: dict[int, int], flags: list[int]) -> int:
        rounding = program.rounding
        y = down(values[plan.y], plan.align_y, rounding) if plan.align_y else values[plan.y]
        x = down(values[plan.x], plan.align_x, rounding) if plan.align_x else values[plan.x]
        angle = atan2_integer(y, x, program.tables[plan.table], plan.ratio_bits, plan.half_pi, rounding, program.limit, flags)
        return narrow(scale(angle, plan.shift, rounding, program.wide_limit, flags), program.limit, flags)
