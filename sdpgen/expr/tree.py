"""The expression tree: small immutable nodes, and the walks every stage shares.

A model file's expression text becomes this tree in :mod:`sdpgen.expr.parse`;
the design stage turns it into SymPy, :mod:`sdpgen.expr.numeric` into a Python
closure with C's floating-point semantics. Nothing here evaluates user text.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Union

__all__ = [
    "Number", "NamedConstant", "Signal", "Unary", "Binary", "Call", "Table", "Expr", "TableReader",
    "MAX_EXPONENT", "MAX_LAG", "MAX_TEXT", "MAX_DEPTH",
    "signals_in", "tables_in", "table_lookup", "table_problem", "format_expression",
]

# Integer powers beyond this are refused: SymPy would try to expand them.
MAX_EXPONENT = 64
# Lags beyond this would make absurdly large controller state; refused.
MAX_LAG = 10_000
# Longer expression texts are refused before parsing (inline table data not counted).
MAX_TEXT = 10_000
# Deeper nesting (parentheses, calls, signs, powers) is refused; a chain of
# + - or * / operands is one level however long.
MAX_DEPTH = 100


@dataclass(frozen=True)
class Number:
    """A finite double constant; ``integer`` when written as an integer literal."""

    value: float
    integer: bool = False


@dataclass(frozen=True)
class NamedConstant:
    """A named mathematical constant (only ``pi``)."""

    name: str


@dataclass(frozen=True)
class Signal:
    """A lagged signal ``name[k-lag]``; lag may be < 1 here, the spec refuses it."""

    name: str
    lag: int


@dataclass(frozen=True)
class Unary:
    """``-operand`` or ``+operand``."""

    op: str
    operand: "Expr"


@dataclass(frozen=True)
class Binary:
    """``left op right`` with op one of ``+ - * / **``."""

    op: str
    left: "Expr"
    right: "Expr"


@dataclass(frozen=True)
class Call:
    """A whitelisted function applied to its arguments."""

    func: str
    args: tuple["Expr", ...]


@dataclass(frozen=True)
class Table:
    """``table(arg, x=[...], v=[...])``: piecewise-linear in ``arg``, clamped to the end values."""

    arg: "Expr"
    x: tuple[float, ...]  # breakpoints, strictly increasing, at least 2
    v: tuple[float, ...]  # values at the breakpoints

    @property
    def slopes(self) -> tuple[float, ...]:
        """(v[i+1] - v[i]) / (x[i+1] - x[i]): precomputed, so a lookup divides nothing."""
        return _slopes(self.x, self.v)

    @property
    def uniform_step(self) -> float | None:
        """1/dx when the breakpoints are uniform within round-off (direct indexing), else None."""
        return _uniform_step(self.x)


def _slopes(x: tuple[float, ...], v: tuple[float, ...]) -> tuple[float, ...]:
    return tuple((v[i + 1] - v[i]) / (x[i + 1] - x[i]) for i in range(len(x) - 1))


def _uniform_step(x: tuple[float, ...]) -> float | None:
    steps = [x[i + 1] - x[i] for i in range(len(x) - 1)]
    mean = (x[-1] - x[0]) / len(steps)
    if all(abs(step - mean) <= 1e-9 * mean for step in steps):
        return 1.0 / mean
    return None


Expr = Union[Number, NamedConstant, Signal, Unary, Binary, Call, Table]
TableReader = Callable[[str], "tuple[tuple[float, ...], tuple[float, ...]]"]


def table_problem(x: tuple[float, ...], v: tuple[float, ...]) -> str | None:
    """What is wrong with table data, or None (the rules for inline and CSV tables)."""
    if len(x) != len(v):
        return f"x and v differ in length (expected equal lengths, got {len(x)} and {len(v)})"
    if len(x) < 2:
        return f"needs at least 2 points (expected >= 2, got {len(x)})"
    for label, values in (("x", x), ("v", v)):
        for index, value in enumerate(values):
            if not math.isfinite(value):
                return f"{label}[{index}] is not finite (expected a finite number, got {value})"
    for index in range(1, len(x)):
        if not x[index] > x[index - 1]:
            return f"breakpoints must be strictly increasing (expected x[{index}] > {x[index - 1]!r}, got {x[index]!r})"
    # What the C stores and computes from the data must be finite doubles too.
    span = x[-1] - x[0]
    if not math.isfinite(span):
        return f"x span x[{len(x) - 1}] - x[0] is not a finite double (expected breakpoints less than 1.7e308 apart, got {span})"
    for index, slope in enumerate(_slopes(x, v)):
        if not math.isfinite(slope):
            return (
                f"slope between x[{index}] and x[{index + 1}] is not a finite double "
                f"(expected (v[{index + 1}] - v[{index}]) / (x[{index + 1}] - x[{index}]) finite, got {slope})"
            )
    inverse = _uniform_step(x)
    if inverse is not None and not math.isfinite(inverse):
        return f"inverse of the uniform breakpoint step is not a finite double (expected a step above 5.6e-309, got 1/{span / (len(x) - 1)!r})"
    return None


def signals_in(expr: Expr) -> tuple[Signal, ...]:
    """All distinct signals in ``expr``, sorted by name then lag."""
    found: set[Signal] = set()
    stack = [expr]
    while stack:
        node = stack.pop()
        if isinstance(node, Signal):
            found.add(node)
        elif isinstance(node, Unary):
            stack.append(node.operand)
        elif isinstance(node, Binary):
            stack.extend((node.left, node.right))
        elif isinstance(node, Call):
            stack.extend(node.args)
        elif isinstance(node, Table):
            stack.append(node.arg)
    return tuple(sorted(found, key=lambda s: (s.name, s.lag)))


def tables_in(expr: Expr) -> tuple[Table, ...]:
    """The table nodes of ``expr``, left to right, each once."""
    found: list[Table] = []

    def visit(node: Expr) -> None:
        if isinstance(node, Table):
            visit(node.arg)
            if node not in found:
                found.append(node)
        elif isinstance(node, Unary):
            visit(node.operand)
        elif isinstance(node, Binary):
            visit(node.left)
            visit(node.right)
        elif isinstance(node, Call):
            for arg in node.args:
                visit(arg)

    visit(expr)
    return tuple(found)


def table_lookup(table: Table) -> Callable[[float], float]:
    """The interpolation the generated C performs, in the same order of operations."""
    x, v, slopes, inverse = table.x, table.v, table.slopes, table.uniform_step
    last = len(x) - 1

    def lookup(a: float) -> float:
        if math.isnan(a):
            return a
        if a <= x[0]:
            return v[0]
        if a >= x[last]:
            return v[last]
        if inverse is not None:
            index = min(max(int((a - x[0]) * inverse), 0), last - 1)
        else:
            low, high = 0, last
            while high - low > 1:
                middle = (low + high) // 2
                if a < x[middle]:
                    high = middle
                else:
                    low = middle
            index = low
        return v[index] + slopes[index] * (a - x[index])

    return lookup


def format_expression(expr: Expr, inline_tables: bool = False) -> str:
    """Readable text of ``expr`` with full parentheses where precedence needs them.

    With ``inline_tables`` a table is written with its data, ``table(ARG,
    x=[...], v=[...])`` in 17-digit floats: the text parses back to an equal
    tree (what the model-file writer needs); without, it is summarised.
    """

    def fmt(node: Expr, parent: int) -> str:
        if isinstance(node, Number):
            text = repr(int(node.value)) if node.integer else repr(node.value)
            return text
        if isinstance(node, NamedConstant):
            return node.name
        if isinstance(node, Signal):
            if node.lag == 0:
                return f"{node.name}[k]"
            sign = "-" if node.lag > 0 else "+"
            return f"{node.name}[k{sign}{abs(node.lag)}]"
        if isinstance(node, Unary):
            text = node.op + fmt(node.operand, 3)
            return f"({text})" if parent > 2 else text
        if isinstance(node, Binary):
            level = {"+": 1, "-": 1, "*": 2, "/": 2, "**": 4}[node.op]
            left = fmt(node.left, level + (1 if node.op == "**" else 0))
            right = fmt(node.right, level if node.op == "**" else level + 1)
            text = f"{left} {node.op} {right}" if level == 1 else f"{left}{node.op}{right}"
            return f"({text})" if level < parent else text
        if isinstance(node, Call):
            return f"{node.func}({', '.join(fmt(arg, 0) for arg in node.args)})"
        if isinstance(node, Table) and inline_tables:
            return f"table({fmt(node.arg, 0)}, x=[{', '.join(map(repr, node.x))}], v=[{', '.join(map(repr, node.v))}])"
        if isinstance(node, Table):
            return f"table({fmt(node.arg, 0)}, {len(node.x)} points on [{node.x[0]!r}, {node.x[-1]!r}])"
        raise TypeError(f"not an expression node: {node!r}")

    return fmt(expr, 0)
