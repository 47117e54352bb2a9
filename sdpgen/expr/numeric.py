"""Numeric evaluation of an expression tree with C's floating-point semantics.

:func:`compile_numeric` gives the plant simulation and the reference
controller a closure that evaluates a tree as C would (NaN or infinity
instead of exceptions). It is independent of the SymPy path on purpose: the
closed-loop test compares the two.
"""

from __future__ import annotations

import math
from typing import Callable

from .functions import FUNCTIONS, c_divide, c_power
from .tree import Binary, Call, Expr, NamedConstant, Number, Signal, Table, Unary, table_lookup

__all__ = ["Lookup", "Numeric", "compile_numeric"]

Lookup = Callable[[str, int], float]
Numeric = Callable[[Lookup], float]


def compile_numeric(expr: Expr) -> Numeric:
    """Turn ``expr`` into a closure ``f(lookup) -> float``.

    ``lookup(name, lag)`` returns the value of ``name[k-lag]``. Arithmetic
    follows C: domain errors give NaN, overflow gives infinity, never an
    exception.
    """
    div = c_divide
    power = c_power

    def build(node: Expr) -> Numeric:
        if isinstance(node, Number):
            value = node.value
            return lambda lookup: value
        if isinstance(node, NamedConstant):
            return lambda lookup: math.pi
        if isinstance(node, Signal):
            name, lag = node.name, node.lag
            return lambda lookup: lookup(name, lag)
        if isinstance(node, Unary):
            operand = build(node.operand)
            if node.op == "-":
                return lambda lookup: -operand(lookup)
            return operand
        if isinstance(node, Binary):
            left, right = build(node.left), build(node.right)
            if node.op == "+":
                return lambda lookup: left(lookup) + right(lookup)
            if node.op == "-":
                return lambda lookup: left(lookup) - right(lookup)
            if node.op == "*":
                return lambda lookup: left(lookup) * right(lookup)
            if node.op == "/":
                return lambda lookup: div(left(lookup), right(lookup))
            return lambda lookup: power(left(lookup), right(lookup))
        if isinstance(node, Call):
            func = FUNCTIONS[node.func].c_semantics
            args = tuple(build(arg) for arg in node.args)
            return lambda lookup: func(*(arg(lookup) for arg in args))
        if isinstance(node, Table):
            interpolate = table_lookup(node)
            arg = build(node.arg)
            return lambda lookup: interpolate(arg(lookup))
        raise TypeError(f"not an expression node: {node!r}")

    return build(expr)

