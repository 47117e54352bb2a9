"""SDP expressions: a whitelisted parser, a small immutable tree, a numeric evaluator.

Expression text from a model file is parsed with :mod:`ast` and only a fixed
set of node types is accepted; nothing the user wrote is ever evaluated as
code. The resulting tree (:class:`Expr`) is plain data. Two consumers walk it:
the model stage turns it into SymPy, and :func:`compile_numeric` turns it into
a Python closure that evaluates it with C's floating-point semantics (NaN or
infinity instead of exceptions) for the plant simulation and the reference
controller. The two paths are independent on purpose: the closed-loop test
compares them.
"""

from __future__ import annotations

import ast
import math
from dataclasses import dataclass
from typing import Callable, Union

from .errors import SpecError, located

__all__ = [
    "Number",
    "NamedConstant",
    "Signal",
    "Unary",
    "Binary",
    "Call",
    "Table",
    "Expr",
    "FUNCTION_ARITY",
    "MAX_EXPONENT",
    "MAX_LAG",
    "parse_expression",
    "number_expression",
    "signals_in",
    "tables_in",
    "table_lookup",
    "table_problem",
    "compile_numeric",
    "format_expression",
]

# Function name -> (minimum, maximum) number of arguments; None means unbounded.
FUNCTION_ARITY: dict[str, tuple[int, int | None]] = {
    "sin": (1, 1), "cos": (1, 1), "tan": (1, 1),
    "asin": (1, 1), "acos": (1, 1), "atan": (1, 1), "atan2": (2, 2),
    "sinh": (1, 1), "cosh": (1, 1), "tanh": (1, 1),
    "exp": (1, 1), "log": (1, 1), "sqrt": (1, 1), "abs": (1, 1),
    "min": (2, None), "max": (2, None),
}

# Integer powers beyond this are refused: SymPy would try to expand them.
MAX_EXPONENT = 64
# Lags beyond this would make absurdly large controller state; refused.
MAX_LAG = 10_000
# Longer expression texts are refused before parsing.
MAX_TEXT = 10_000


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
        return tuple((self.v[i + 1] - self.v[i]) / (self.x[i + 1] - self.x[i]) for i in range(len(self.x) - 1))

    @property
    def uniform_step(self) -> float | None:
        """1/dx when the breakpoints are uniform within round-off (direct indexing), else None."""
        steps = [self.x[i + 1] - self.x[i] for i in range(len(self.x) - 1)]
        mean = (self.x[-1] - self.x[0]) / len(steps)
        if all(abs(step - mean) <= 1e-9 * mean for step in steps):
            return 1.0 / mean
        return None


Expr = Union[Number, NamedConstant, Signal, Unary, Binary, Call, Table]
TableReader = Callable[[str], "tuple[tuple[float, ...], tuple[float, ...]]"]

_BINARY_OPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_UNARY_OPS = {ast.USub: "-", ast.UAdd: "+"}


class _Refused(Exception):
    """Internal: carries a reason out of the recursive walk (never escapes this module)."""


def number_expression(value: float, source: str, field: str) -> Number:
    """Wrap a plain TOML number as an expression, refusing non-finite values."""
    try:
        number = float(value)
    except OverflowError:  # an integer too large for a double
        number = math.inf
    if not math.isfinite(number):
        raise SpecError(located(source, field, f"constant is not a finite double (expected a finite number, got {value!r})"))
    return Number(number, integer=isinstance(value, int))


def parse_expression(
    text: str,
    source: str,
    field: str,
    signals: tuple[str, ...] = ("y", "u"),
    read_table: TableReader | None = None,
) -> Expr:
    """Parse SDP expression text into an :data:`Expr` tree.

    Parameters
    ----------
    text : str
        The expression as written in the model file, e.g. ``"0.2*y[k-3] - 0.7"``.
    source, field : str
        File name and dotted TOML field, used in error messages.
    signals : tuple of str
        Signal names that may be indexed as ``name[k-L]``.
    read_table : callable, optional
        ``read_table(file) -> (x, v)`` for ``table(..., file="...")``; the spec
        loader supplies it (it is the only code that reads files).

    Returns
    -------
    Expr
        The parsed tree. Constant sub-expressions have been checked to be finite
        doubles, and integer exponents to be at most ``MAX_EXPONENT`` in magnitude.

    Raises
    ------
    SpecError
        On any syntax outside the whitelist, naming the field and the text.
    """

    def refuse(reason: str) -> SpecError:
        return SpecError(located(source, field, f"invalid expression {text!r}: {reason}"))

    if len(text) > MAX_TEXT:
        raise SpecError(located(source, field, f"expression too long (expected at most {MAX_TEXT} characters, got {len(text)})"))
    if not text.strip():
        raise SpecError(located(source, field, "empty expression (expected an SDP expression, got '')"))
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise refuse(f"syntax error: {exc.msg}") from None
    except (RecursionError, MemoryError, ValueError):
        raise refuse("expression too deeply nested or malformed") from None
    try:
        return _Builder(signals, read_table).build(tree.body)
    except _Refused as exc:
        raise refuse(str(exc)) from None
    except RecursionError:
        raise refuse("expression too deeply nested") from None


class _Builder:
    """Turns whitelisted ``ast`` nodes into :data:`Expr`.

    Alongside each node it folds the value of constant sub-expressions in
    double precision, so non-finite constants and huge integer exponents are
    refused before SymPy ever sees them.
    """

    def __init__(self, signals: tuple[str, ...], read_table: TableReader | None = None):
        self.signals = signals
        self.read_table = read_table

    def build(self, node: ast.AST) -> Expr:
        return self._node(node)[0]

    def _node(self, node: ast.AST) -> tuple[Expr, float | None]:
        """Return the tree and, for a constant sub-expression, its value."""
        if isinstance(node, ast.Constant):
            number = self._constant(node.value)
            return number, number.value
        if isinstance(node, ast.Name):
            if node.id == "pi":
                return NamedConstant("pi"), math.pi
            if node.id in self.signals:
                raise _Refused(f"signal '{node.id}' needs a lag (expected {node.id}[k-L])")
            if node.id in FUNCTION_ARITY:
                raise _Refused(f"function '{node.id}' used without arguments")
            raise _Refused(
                f"unknown name '{node.id}' (expected a number, pi, a function call "
                f"or a signal {'/'.join(self.signals)}[k-L])"
            )
        if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY_OPS:
            operand, value = self._node(node.operand)
            op = _UNARY_OPS[type(node.op)]
            folded = None if value is None else (-value if op == "-" else value)
            return Unary(op, operand), folded
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY_OPS:
            left, left_value = self._node(node.left)
            right, right_value = self._node(node.right)
            op = _BINARY_OPS[type(node.op)]
            if op == "**" and right_value is not None and right_value == int(right_value):
                if abs(right_value) > MAX_EXPONENT:
                    raise _Refused(
                        f"integer power too large (expected |exponent| <= {MAX_EXPONENT}, got {right_value:g})"
                    )
            folded = None
            if left_value is not None and right_value is not None:
                folded = _fold(_STRICT_BINARY[op], left_value, right_value)
            return Binary(op, left, right), folded
        if isinstance(node, ast.Call):
            return self._call(node)
        if isinstance(node, ast.Subscript):
            return self._signal(node), None
        raise _Refused(
            f"unsupported syntax {type(node).__name__} (expected numbers, pi, + - * / **, "
            f"parentheses, functions {', '.join(FUNCTION_ARITY)} and signals)"
        )

    def _constant(self, value: object) -> Number:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _Refused(f"unsupported constant {value!r} (expected a real number)")
        try:
            number = float(value)
        except OverflowError:
            raise _Refused(f"constant is not a finite double (expected a finite number, got {value})") from None
        if not math.isfinite(number):
            raise _Refused(f"constant is not a finite double (expected a finite number, got {value})")
        # Integers that a double cannot hold exactly are kept as doubles.
        exact = isinstance(value, int) and abs(value) <= 2**53
        return Number(number, integer=exact)

    def _call(self, node: ast.Call) -> tuple[Expr, float | None]:
        if not isinstance(node.func, ast.Name):
            raise _Refused("only plain function names may be called")
        name = node.func.id
        if name == "table":
            return self._table(node), None
        if name not in FUNCTION_ARITY:
            raise _Refused(f"unknown function '{name}' (expected one of {', '.join(FUNCTION_ARITY)}, table)")
        if node.keywords:
            raise _Refused(f"function '{name}' takes no keyword arguments")
        if any(isinstance(arg, ast.Starred) for arg in node.args):
            raise _Refused("starred arguments are not allowed")
        low, high = FUNCTION_ARITY[name]
        count = len(node.args)
        if count < low or (high is not None and count > high):
            wanted = f"{low}" if low == high else f"at least {low}"
            raise _Refused(f"function '{name}' takes {wanted} argument(s), got {count}")
        built = [self._node(arg) for arg in node.args]
        values = [value for _, value in built]
        folded = None
        if all(value is not None for value in values):
            folded = _fold(STRICT_FUNCTIONS[name], *values)
        return Call(name, tuple(arg for arg, _ in built)), folded

    def _numbers(self, node: ast.AST, key: str) -> tuple[float, ...]:
        if not isinstance(node, (ast.List, ast.Tuple)):
            raise _Refused(f"table {key}= must be a list of numbers")
        values = []
        for element in node.elts:
            _, value = self._node(element)
            if value is None:
                raise _Refused(f"table {key}= must hold constant numbers")
            values.append(value)
        return tuple(values)

    def _table(self, node: ast.Call) -> Table:
        usage = 'table(ARG, x=[...], v=[...]) or table(ARG, file="name.csv")'
        if len(node.args) != 1 or any(isinstance(arg, ast.Starred) for arg in node.args):
            raise _Refused(f"table takes one argument and its data (expected {usage})")
        keywords = {keyword.arg: keyword.value for keyword in node.keywords}
        if None in keywords or len(keywords) != len(node.keywords):
            raise _Refused(f"table takes named data only (expected {usage})")
        arg, _ = self._node(node.args[0])
        if set(keywords) == {"x", "v"}:
            x, v = self._numbers(keywords["x"], "x"), self._numbers(keywords["v"], "v")
        elif set(keywords) == {"file"}:
            file = keywords["file"]
            if not (isinstance(file, ast.Constant) and isinstance(file.value, str)):
                raise _Refused(f'table file= must be a string (expected {usage})')
            if self.read_table is None:
                raise _Refused("table file= needs a model file to be relative to")
            x, v = self.read_table(file.value)
        else:
            raise _Refused(f"table data must be x= and v=, or file= (expected {usage}, got {', '.join(sorted(map(str, keywords))) or 'none'})")
        reason = table_problem(x, v)
        if reason:
            raise _Refused(f"table {reason}")
        return Table(arg, x, v)

    def _signal(self, node: ast.Subscript) -> Signal:
        if not isinstance(node.value, ast.Name) or node.value.id not in self.signals:
            raise _Refused(f"only signals {', '.join(self.signals)} may be indexed")
        name = node.value.id
        index = node.slice
        lag = None
        if isinstance(index, ast.Name) and index.id == "k":
            lag = 0
        elif (
            isinstance(index, ast.BinOp)
            and isinstance(index.op, (ast.Sub, ast.Add))
            and isinstance(index.left, ast.Name)
            and index.left.id == "k"
            and isinstance(index.right, ast.Constant)
            and type(index.right.value) is int
        ):
            lag = index.right.value if isinstance(index.op, ast.Sub) else -index.right.value
        if lag is None:
            raise _Refused(f"signal index must be k-L with an integer literal L (expected {name}[k-L])")
        if abs(lag) > MAX_LAG:
            raise _Refused(f"lag too large (expected at most {MAX_LAG}, got {lag})")
        return Signal(name, lag)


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
    return None


def _fold(func: Callable[..., float], *values: float) -> float:
    """Evaluate a constant operation in double precision; refuse a non-finite result."""
    try:
        result = float(func(*values))
    except (ArithmeticError, ValueError, TypeError):
        raise _Refused("a constant sub-expression is not a finite double (expected a finite value, got an error)") from None
    if not math.isfinite(result):
        raise _Refused(f"a constant sub-expression is not a finite double (expected a finite value, got {result})")
    return result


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


# ---------------------------------------------------------------- numeric evaluation

Lookup = Callable[[str, int], float]
Numeric = Callable[[Lookup], float]


def _c_div(a: float, b: float) -> float:
    try:
        return a / b
    except ZeroDivisionError:
        if a == 0.0 or math.isnan(a):
            return math.nan
        return math.copysign(math.inf, a) * math.copysign(1.0, b)


def _c_pow(a: float, b: float) -> float:
    try:
        return math.pow(a, b)
    except ValueError:
        return math.nan
    except OverflowError:
        negative = a < 0 and b == int(b) and int(b) % 2 == 1
        return -math.inf if negative else math.inf


def _c_log(a: float) -> float:
    if a == 0.0:
        return -math.inf
    try:
        return math.log(a)
    except ValueError:
        return math.nan


def _c_fmin(*values: float) -> float:
    # C's fmin ignores a NaN argument.
    result = values[0]
    for value in values[1:]:
        if math.isnan(result) or value < result:
            result = value
    return result


def _c_fmax(*values: float) -> float:
    result = values[0]
    for value in values[1:]:
        if math.isnan(result) or value > result:
            result = value
    return result


def _c_function(func: Callable[..., float]) -> Callable[..., float]:
    def wrapped(*args: float) -> float:
        try:
            return func(*args)
        except ValueError:
            return math.nan
        except OverflowError:
            return math.inf

    return wrapped


_C_FUNCTIONS: dict[str, Callable[..., float]] = {
    "sin": _c_function(math.sin), "cos": _c_function(math.cos), "tan": _c_function(math.tan),
    "asin": _c_function(math.asin), "acos": _c_function(math.acos), "atan": math.atan,
    "atan2": math.atan2, "sinh": _c_function(math.sinh), "cosh": _c_function(math.cosh),
    "tanh": math.tanh, "exp": _c_function(math.exp), "log": _c_log,
    "sqrt": _c_function(math.sqrt), "abs": math.fabs, "min": _c_fmin, "max": _c_fmax,
}

# The functions as Python's math module computes them (errors raise, as in
# constant folding and the fixed-point build's tables).
STRICT_FUNCTIONS: dict[str, Callable[..., float]] = {
    "sin": math.sin, "cos": math.cos, "tan": math.tan, "asin": math.asin, "acos": math.acos,
    "atan": math.atan, "atan2": math.atan2, "sinh": math.sinh, "cosh": math.cosh,
    "tanh": math.tanh, "exp": math.exp, "log": math.log, "sqrt": math.sqrt,
    "abs": math.fabs, "min": min, "max": max,
}

_STRICT_BINARY: dict[str, Callable[[float, float], float]] = {
    "+": lambda a, b: a + b, "-": lambda a, b: a - b, "*": lambda a, b: a * b,
    "/": lambda a, b: a / b, "**": math.pow,
}


def compile_numeric(expr: Expr) -> Numeric:
    """Turn ``expr`` into a closure ``f(lookup) -> float``.

    ``lookup(name, lag)`` returns the value of ``name[k-lag]``. Arithmetic
    follows C: domain errors give NaN, overflow gives infinity, never an
    exception.
    """
    functions = _C_FUNCTIONS
    div = _c_div
    power = _c_pow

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
            func = functions[node.func]
            args = tuple(build(arg) for arg in node.args)
            return lambda lookup: func(*(arg(lookup) for arg in args))
        if isinstance(node, Table):
            interpolate = table_lookup(node)
            arg = build(node.arg)
            return lambda lookup: interpolate(arg(lookup))
        raise TypeError(f"not an expression node: {node!r}")

    return build(expr)


def format_expression(expr: Expr) -> str:
    """Readable text of ``expr`` with full parentheses where precedence needs them."""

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
        if isinstance(node, Table):
            return f"table({fmt(node.arg, 0)}, {len(node.x)} points on [{node.x[0]!r}, {node.x[-1]!r}])"
        raise TypeError(f"not an expression node: {node!r}")

    return fmt(expr, 0)
