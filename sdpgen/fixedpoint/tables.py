"""Tables: a one-argument function tabulated on a power-of-two grid of its argument's integers.

The planner tabulates every function node (atan, a [[table]], a non-integer
power) over its argument's widened observed range; the C and the twin
interpolate it linearly. :func:`true_function` is the function a node
stands for, in double arithmetic (the scaling run and the tables read it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from ..design import Design
from ..errors import DesignError
from ..expr import table_lookup
from ..expr.functions import TABULATED_FUNCTIONS
from .arithmetic import interpolate
from .formats import frac_bits, to_integer, to_real
from .ir import Node

__all__ = ["FunctionTable", "make_table", "interpolation_error", "true_function", "describe_function"]


@dataclass(frozen=True)
class FunctionTable:
    """A one-argument function tabulated on a power-of-two grid of its argument's integers."""

    function: str  # what it replaces, for comments ("atan(x)", "table0(x)", "x**0.5")
    start: int  # argument integer of entry 0
    step_bits: int  # entries are 2**step_bits argument integers apart
    values: tuple[int, ...]  # function values, with value_frac fraction bits
    low: float  # the real span covered
    high: float
    max_error: float  # largest |table - function| over the span, in real units
    argument_frac: int  # fraction bits of the argument the table is indexed by
    value_frac: int  # fraction bits of the values (a function node's own format)


def true_function(design: Design, node: Node) -> Callable[[float], float]:
    """The one-argument function a function node stands for, in strict double arithmetic (domain errors raise)."""
    name = node.function
    if name == "power":
        exponent = node.value
        return lambda x: math.pow(x, exponent)
    if name == "exponential":
        base = node.value
        return lambda x: math.pow(base, x)
    if name.startswith("table"):
        return table_lookup(design.model.tables[int(name[5:])])
    return TABULATED_FUNCTIONS[name]


def describe_function(node: Node) -> str:
    """A function node as its messages and comments name it: ``atan(x)``, ``x**0.5``, ``2.0**x``."""
    if node.function == "power":
        return f"x**{node.value!r}"
    if node.function == "exponential":
        return f"{node.value!r}**x"
    return f"{node.function}(x)"


def make_table(design: Design, node: Node, arg_frac: int, low: float, high: float, out_magnitude: float, options, word: int):
    """A function node tabulated over its argument's widened range: the :class:`FunctionTable` and its values' fraction bits."""
    function = true_function(design, node)
    size = options.table_size
    limit = (1 << (word - 1)) - 1
    if not (math.isfinite(low) and math.isfinite(high)):
        low = high = 0.0
    centre, half = (low + high) / 2.0, (high - low) / 2.0
    resolution = math.ldexp(1.0, -arg_frac)
    half = max(half, resolution * (size - 1) / 2.0) * options.headroom
    reach = to_real(limit, arg_frac)  # the largest |argument| its format holds

    def grid(span_low: float, span_high: float):
        count = max(1.0, math.ldexp(span_high - span_low, arg_frac) / (size - 1))
        step_bits = min(word - 3, max(0, math.ceil(math.log2(count))))  # (v[i+1]-v[i]) * rest stays in the wide type
        start = max(-limit, min(limit, math.floor(math.ldexp(span_low, arg_frac))))
        # the power-of-two step may cover the span in fewer than table_size entries: keep only those
        needed = math.ceil((math.ldexp(span_high, arg_frac) - start) / (1 << step_bits)) + 1
        points = [to_real(start + (i << step_bits), arg_frac) for i in range(max(2, min(size, needed)))]
        # entries the argument cannot reach hold the reachable end's value: they must not widen the output format
        values = [function(max(-reach, min(reach, x))) for x in points]
        if not all(math.isfinite(v) for v in values):
            raise ValueError
        return start, step_bits, points, values

    # Widened, but never across zero where the run stayed on one side (exp(-u**2),
    # sqrt, log: the far side would only waste the table and the output format),
    # and never past the argument format's own range.
    span_low, span_high = centre - half, centre + half
    if low >= 0.0:
        span_low = max(span_low, 0.0)
    if high <= 0.0:
        span_high = min(span_high, 0.0)
    span_low, span_high = max(span_low, -reach), min(span_high, reach)
    try:
        start, step_bits, points, values = grid(span_low, span_high)
    except (ValueError, OverflowError, ZeroDivisionError):
        try:  # outside the function's domain: the observed range only
            start, step_bits, points, values = grid(low, max(high, low + resolution * (size - 1)))
        except (ValueError, OverflowError, ZeroDivisionError):
            raise DesignError(
                f"{design.model.source}: codegen.fixed: {describe_function(node)} cannot be tabulated over its observed "
                f"argument range (expected a function finite on [{low!r}, {high!r}], got a non-finite value)"
            ) from None
    frac = frac_bits(max([out_magnitude] + [abs(v) for v in values]), word)
    integers = tuple(to_integer(v, frac, word) for v in values)
    error = interpolation_error(function, integers, start, step_bits, arg_frac, frac, options.rounding, limit)
    table = FunctionTable(
        function=describe_function(node), start=start, step_bits=step_bits, values=integers,
        low=points[0], high=points[-1], max_error=error, argument_frac=arg_frac, value_frac=frac,
    )
    return table, frac


def interpolation_error(function: Callable[[float], float], values: tuple[int, ...], start: int, step_bits: int,
                        arg_frac: int, frac: int, rounding: str, limit: int) -> float:
    """The largest |interpolated table - function| in real units, 8 points per interval (the reachable ones)."""
    error = 0.0
    for i in range(len(values) - 1):
        for j in range(8):
            offset = (j << step_bits) // 8
            x_int = start + (i << step_bits) + offset
            if abs(x_int) > limit:
                continue  # not reachable
            x = to_real(x_int, arg_frac)
            try:
                exact = function(x)
            except (ValueError, OverflowError, ZeroDivisionError):
                continue
            approx = to_real(interpolate(values, start, step_bits, x_int, rounding, [0]), frac)
            error = max(error, abs(approx - exact))
    return error
