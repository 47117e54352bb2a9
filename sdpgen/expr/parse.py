"""The whitelisted parser: model-file expression text to an :data:`~sdpgen.expr.tree.Expr` tree.

Text is parsed with :mod:`ast` and only a fixed set of node types is
accepted; nothing the user wrote is ever evaluated as code. Constant
sub-expressions are folded in double precision on the way, so non-finite
constants and huge integer exponents are refused before SymPy sees them.
"""

from __future__ import annotations

import ast
import io
import math
import re
import sys
import tokenize
from typing import Callable

from ..errors import SpecError, located
from .functions import FUNCTIONS, FUNCTION_ARITY, STRICT_BINARY
from .numbers import DECIMAL
from .tree import (
    MAX_DEPTH, MAX_EXPONENT, MAX_LAG, MAX_TEXT, Binary, Call, Expr, NamedConstant, Number, Signal, Table, TableReader, Unary, table_problem,
)

__all__ = ["parse_expression", "number_expression"]

_BINARY_OPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_UNARY_OPS = {ast.USub: "-", ast.UAdd: "+"}
# + - and * / chain: a run of one of these is one nesting level, however long.
_CHAIN_LEVEL = {ast.Add: 1, ast.Sub: 1, ast.Mult: 2, ast.Div: 2}
_INVERSE = {"+": "-", "-": "+", "*": "/", "/": "*"}
# Chains of up to this many operands stay left-deep, as written; longer ones
# become balanced trees, so no consumer recurses once per operand.
_LEFT_DEEP = 32
# How much of a bad text or value a message quotes.
EXCERPT = 60
SHORT = 20
# Inline table data, x=[...] or v=[...] of plain numbers, is not counted in MAX_TEXT. It is found
# in linear time, without a pattern that repeats a group of repetitions (one such backtracked
# exponentially over a list without its closing bracket): the key, the run of characters a list
# of numbers can hold after it, a closing bracket, and then the run split at its commas.
_TABLE_KEY = re.compile(r"(?<![A-Za-z0-9_])[xv][ \t\n\r\f\v]*=[ \t\n\r\f\v]*\[")
_NUMBER_LIST_RUN = re.compile(r"[-+0-9.eE, \t\n\r\f\v]*")


def excerpt(text: str, limit: int = EXCERPT) -> str:
    """``repr`` of ``text``, cut to its first ``limit`` characters with ``...`` when longer."""
    return repr(text) if len(text) <= limit else repr(text[:limit]) + "..."


def short(text: object) -> str:
    """At most SHORT characters of ``text`` (a name or a value), with ``...`` when cut."""
    shown = str(text)
    return shown if len(shown) <= SHORT else shown[:SHORT] + "..."


def counted_length(text: str) -> int:
    """The length MAX_TEXT limits: the text without the numbers of inline table data (linear time)."""
    data = 0
    for key in _TABLE_KEY.finditer(text):
        run = _NUMBER_LIST_RUN.match(text, key.end())
        if text.startswith("]", run.end()) and _is_number_list(run.group()):
            data += len(run.group())
    return len(text) - data


def _is_number_list(inside: str) -> bool:
    """Whether ``inside`` of ``[...]`` is empty or numbers separated by commas (one trailing comma allowed)."""
    if not inside.strip():
        return True
    items = inside.split(",")
    if len(items) > 1 and not items[-1].strip():
        items.pop()
    return all(DECIMAL.fullmatch(item.strip()) for item in items)


class _Refused(Exception):
    """Internal: carries a reason out of the recursive walk (never escapes this module)."""


def number_expression(value: float, source: str, field: str) -> Number:
    """Wrap a plain TOML number as an expression, refusing non-finite values."""
    try:
        number = float(value)
    except OverflowError:  # an integer too large for a double
        number = math.inf
    if not math.isfinite(number):
        raise SpecError(located(source, field, f"constant is not a finite double (expected a finite number, got {short(repr(value))})"))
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
        return SpecError(located(source, field, f"invalid expression {excerpt(text)}: {reason}"))

    too_deep = f"nested too deeply (expected at most {MAX_DEPTH} levels of parentheses, calls, signs and powers"
    length = counted_length(text)
    if length > MAX_TEXT:
        raise SpecError(located(source, field, f"expression too long (expected at most {MAX_TEXT} characters, got {length})"))
    if not text.strip():
        raise SpecError(located(source, field, "empty expression (expected an SDP expression, got '')"))
    try:
        tree = _parse(text.strip())
    except SyntaxError as exc:
        if "too many nested parentheses" in str(exc.msg):
            raise refuse(f"{too_deep}, got more than 200 parentheses)") from None
        raise refuse(f"syntax error: {str(exc.msg)[:EXCERPT]}") from None
    except (RecursionError, MemoryError):
        raise refuse(f"{too_deep}, got more)") from None
    except ValueError as exc:
        raise refuse(f"malformed ({str(exc)[:EXCERPT]})") from None
    foreign = _foreign_character(text)
    if foreign is not None:
        raise refuse(
            f"character {foreign!r} (U+{ord(foreign):04X}) is not ASCII "
            f"(expected names, digits 0-9 and operators in ASCII; only a table's file name may hold other characters)"
        )
    depth = _depth(tree.body)
    if depth > MAX_DEPTH:
        raise refuse(f"{too_deep}, got {depth})")
    try:
        return _Builder(signals, read_table).build(tree.body)
    except _Refused as exc:
        raise refuse(str(exc)) from None


def _parse(text: str) -> ast.Expression:
    """ast.parse with room for the longest chain MAX_TEXT allows.

    CPython builds the ``ast`` objects recursively, one level per operator
    of a left-deep chain, bounded by the recursion limit: it is raised for
    the call (the chain is at most MAX_TEXT/2 operators; the C frames are small).
    """
    old = sys.getrecursionlimit()
    sys.setrecursionlimit(max(old, 2 * MAX_TEXT))
    try:
        return ast.parse(text, mode="eval")
    finally:
        sys.setrecursionlimit(old)


def _foreign_character(text: str) -> str | None:
    """The first non-ASCII character outside a string literal of parsed ``text``, or None.

    ``ast`` normalises identifiers (NFKC), so a fullwidth ``ｙ[k-1]`` would
    read as ``y[k-1]``; only a file name in ``table(..., file="...")`` may
    hold other characters.
    """
    if text.isascii():
        return None
    try:
        for token in tokenize.generate_tokens(io.StringIO(text).readline):
            if token.type != tokenize.STRING and not token.string.isascii():
                return next(character for character in token.string if not character.isascii())
    except (tokenize.TokenError, SyntaxError):
        pass  # ast.parse read the text: tokenize gives up only past its end
    return None


def _depth(root: ast.AST) -> int:
    """Nesting depth of an ``ast`` tree, a chain of + - (or * /) counting once; stops past MAX_DEPTH."""
    deepest = 0
    stack = [(root, 1)]
    while stack:
        node, depth = stack.pop()
        deepest = max(deepest, depth)
        if deepest > MAX_DEPTH:
            break
        if isinstance(node, ast.BinOp) and type(node.op) in _CHAIN_LEVEL:
            level = _CHAIN_LEVEL[type(node.op)]
            left = node.left
            same = isinstance(left, ast.BinOp) and _CHAIN_LEVEL.get(type(left.op)) == level
            stack.append((left, depth if same else depth + 1))
            stack.append((node.right, depth + 1))
            continue
        if isinstance(node, (ast.Subscript, ast.Constant, ast.Name)):
            continue  # a signal, number or name: a leaf of the expression
        stack.extend((child, depth + 1) for child in ast.iter_child_nodes(node) if not isinstance(child, (ast.operator, ast.unaryop, ast.expr_context)))
    return deepest


class _Builder:
    """Turns whitelisted ``ast`` nodes into :data:`Expr`.

    Alongside each node it folds the value of constant sub-expressions in
    double precision, so non-finite constants and huge integer exponents are
    refused before SymPy ever sees them.
    """

    def __init__(self, signals: tuple[str, ...], read_table: TableReader | None = None):
        self.signals = signals  # in order, for messages
        self.known = frozenset(signals)  # for membership: a model may declare many signals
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
            if node.id in self.known:
                raise _Refused(f"signal '{node.id}' needs a lag (expected {node.id}[k-L])")
            if node.id in FUNCTION_ARITY:
                raise _Refused(f"function '{node.id}' used without arguments")
            raise _Refused(
                f"unknown name '{short(node.id)}' (expected a number, pi, a function call "
                f"or a signal {_listed(self.signals, '/')}[k-L])"
            )
        if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY_OPS:
            operand, value = self._node(node.operand)
            op = _UNARY_OPS[type(node.op)]
            folded = None if value is None else (-value if op == "-" else value)
            return Unary(op, operand), folded
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.BitXor):
            raise _Refused("'^' is not a power: use ** for powers (expected e.g. y[k-1]**2, got '^')")
        if isinstance(node, ast.BinOp) and type(node.op) in _CHAIN_LEVEL:
            return self._chain(node)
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
                folded = _fold(STRICT_BINARY[op], left_value, right_value)
            return Binary(op, left, right), folded
        if isinstance(node, ast.Call):
            return self._call(node)
        if isinstance(node, ast.Subscript):
            return self._signal(node), None
        raise _Refused(
            f"unsupported syntax {type(node).__name__} (expected numbers, pi, + - * / **, "
            f"parentheses, functions {', '.join(FUNCTION_ARITY)} and signals)"
        )

    def _chain(self, node: ast.BinOp) -> tuple[Expr, float | None]:
        """A run of + - (or * /) operators, walked without recursion along its left spine.

        Constants fold left to right as written. Up to ``_LEFT_DEEP`` operands
        the tree is left-deep as written; a longer chain becomes a balanced
        tree of the same value (``a - b - c`` = ``a - (b + c)``), so its depth
        is logarithmic in its length.
        """
        level = _CHAIN_LEVEL[type(node.op)]
        rights: list[tuple[str, ast.AST]] = []
        current: ast.AST = node
        while isinstance(current, ast.BinOp) and _CHAIN_LEVEL.get(type(current.op)) == level:
            rights.append((_BINARY_OPS[type(current.op)], current.right))
            current = current.left
        first, value = self._node(current)
        items: list[tuple[str, Expr]] = [("", first)]
        for op, right_node in reversed(rights):
            right, right_value = self._node(right_node)
            value = None if value is None or right_value is None else _fold(STRICT_BINARY[op], value, right_value)
            items.append((op, right))
        if len(items) <= _LEFT_DEEP:
            tree = first
            for op, right in items[1:]:
                tree = Binary(op, tree, right)
            return tree, value
        return _balanced(items), value

    def _constant(self, value: object) -> Number:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _Refused(f"unsupported constant {short(repr(value))} (expected a real number)")
        try:
            number = float(value)
        except OverflowError:
            raise _Refused(f"constant is not a finite double (expected a finite number, got {short(value)})") from None
        if not math.isfinite(number):
            raise _Refused(f"constant is not a finite double (expected a finite number, got {short(value)})")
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
            raise _Refused(f"unknown function '{short(name)}' (expected one of {', '.join(FUNCTION_ARITY)}, table)")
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
            folded = _fold(FUNCTIONS[name].strict, *values)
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
            raise _Refused(f"table data must be x= and v=, or file= (expected {usage}, got {short(', '.join(sorted(map(str, keywords)))) or 'none'})")
        reason = table_problem(x, v)
        if reason:
            raise _Refused(f"table {reason}")
        return Table(arg, x, v)

    def _signal(self, node: ast.Subscript) -> Signal:
        if isinstance(node.value, ast.Name) and node.value.id not in self.known and node.value.id not in FUNCTION_ARITY:
            raise _Refused(
                f"unknown signal '{short(node.value.id)}': declare measured signals in [model] signals "
                f"(expected one of {_listed(self.signals)}, got {short(node.value.id)!r})"
            )
        if not isinstance(node.value, ast.Name) or node.value.id not in self.known:
            raise _Refused(f"only signals {_listed(self.signals)} may be indexed")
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


def _listed(names: tuple[str, ...], separator: str = ", ", limit: int = 12) -> str:
    """The first ``limit`` names joined, with ``...`` when there are more (a model may declare many signals)."""
    return separator.join(names[:limit]) + (f"{separator}..." if len(names) > limit else "")


def _balanced(items: list[tuple[str, Expr]]) -> Expr:
    """``items[0] op1 items[1] op2 ...`` as a balanced tree (recursion depth log2 of the length)."""
    if len(items) == 1:
        return items[0][1]
    middle = len(items) // 2
    op, head = items[middle]
    flip = op in ("-", "/")  # a - (b + c) = a - b - c: the right half's operators invert
    rest = [(_INVERSE[o] if flip else o, e) for o, e in items[middle + 1:]]
    return Binary(op, _balanced(items[:middle]), _balanced([("", head)] + rest))


def _fold(func: Callable[..., float], *values: float) -> float:
    """Evaluate a constant operation in double precision; refuse a non-finite result."""
    try:
        result = float(func(*values))
    except (ArithmeticError, ValueError, TypeError):
        raise _Refused("a constant sub-expression is not a finite double (expected a finite value, got an error)") from None
    if not math.isfinite(result):
        raise _Refused(f"a constant sub-expression is not a finite double (expected a finite value, got {result})")
    return result

