"""The symbolic model: a validated spec becomes SymPy expressions in lagged signals.

A signal value ``y[k-L]`` is the SymPy symbol returned by :func:`signal_symbol`.
Forward-shifting an SDP by ``s`` samples (its value at chi_{k+s}) replaces
every ``x[k-L]`` by ``x[k+s-L]`` (:func:`shift`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import sympy as sp

from .. import expr as ex
from ..errors import DesignError
from ..expr.functions import FUNCTIONS
from ..spec import CodegenSection, Spec

__all__ = [
    "Sdp", "SymbolicModel", "signal_symbol", "signal_of", "shift", "table_function", "to_sympy", "symbolic_model",
    "non_finite_number",
]


@lru_cache(maxsize=None)
def signal_symbol(name: str, lag: int) -> sp.Symbol:
    """The SymPy symbol standing for ``name[k-lag]`` (real-valued)."""
    if lag == 0:
        text = f"{name}[k]"
    elif lag > 0:
        text = f"{name}[k-{lag}]"
    else:
        text = f"{name}[k+{-lag}]"
    symbol = sp.Symbol(text, real=True)
    _SIGNALS[symbol] = (name, lag)
    return symbol


# Every signal symbol ever made, back to (name, lag).
_SIGNALS: dict[sp.Symbol, tuple[str, int]] = {}


def signal_of(symbol: sp.Basic) -> tuple[str, int] | None:
    """``(name, lag)`` if ``symbol`` stands for a lagged signal, else None."""
    return _SIGNALS.get(symbol)


def shift(expression: sp.Expr, steps: int) -> sp.Expr:
    """Evaluate ``expression`` at chi_{k+steps}: every ``x[k-L]`` becomes ``x[k+steps-L]``."""
    if steps == 0:
        return expression
    mapping = {}
    for symbol in sorted(expression.free_symbols, key=lambda s: s.name):
        signal = signal_of(symbol)
        if signal is not None:
            mapping[symbol] = signal_symbol(signal[0], signal[1] - steps)
    return expression.xreplace(mapping)




def table_function(index: int) -> sp.FunctionClass:
    """The SymPy function standing for the model's table number ``index``."""
    return sp.Function(f"table{index}")


_PAIRWISE = 32  # chains up to this many operands are combined one at a time, longer ones n-ary
_CHAINS = {"+": ("+", "-"), "-": ("+", "-"), "*": ("*", "/"), "/": ("*", "/")}
_INVERT = {"+": lambda e: -e, "-": lambda e: -e, "*": lambda e: 1 / e, "/": lambda e: 1 / e}


def _chain(node: ex.Binary) -> list[tuple[ex.Expr, bool]]:
    """The operands of the + - (or * /) chain at ``node``, left to right, each with
    whether it is subtracted (divided by); walked with a stack, not recursion."""
    ops = _CHAINS[node.op]
    operands: list[tuple[ex.Expr, bool]] = []
    stack: list[tuple[ex.Expr, bool]] = [(node, False)]
    while stack:
        current, inverted = stack.pop()
        if isinstance(current, ex.Binary) and current.op in ops:
            stack.append((current.right, inverted != (current.op == ops[1])))
            stack.append((current.left, inverted))
        else:
            operands.append((current, inverted))
    return operands


def to_sympy(node: ex.Expr, tables: dict[ex.Table, int] | None = None) -> sp.Expr:
    """Build the SymPy expression of an expression tree (no parsing of text).

    ``tables`` numbers the model's lookup tables; each becomes a SymPy
    function ``table<i>`` of its argument.
    """
    tables = {} if tables is None else tables
    to_sympy_here = lambda child: to_sympy(child, tables)  # noqa: E731
    if isinstance(node, ex.Number):
        return sp.Integer(int(node.value)) if node.integer else sp.Float(node.value)
    if isinstance(node, ex.NamedConstant):
        return sp.pi
    if isinstance(node, ex.Signal):
        return signal_symbol(node.name, node.lag)
    if isinstance(node, ex.Unary):
        operand = to_sympy_here(node.operand)
        return -operand if node.op == "-" else operand
    if isinstance(node, ex.Table):
        return table_function(tables[node])(to_sympy_here(node.arg))
    if isinstance(node, ex.Binary) and node.op in _CHAINS:
        # a chain of + - (or * /) becomes one n-ary Add (Mul), collected without recursion
        operands = [to_sympy_here(child) if not inverted else _INVERT[node.op](to_sympy_here(child)) for child, inverted in _chain(node)]
        if len(operands) > _PAIRWISE:
            return sp.Add(*operands) if node.op in "+-" else sp.Mul(*operands)
        result = operands[0]  # as written, one operation at a time (SymPy distributes a*(b+c) only then)
        for operand in operands[1:]:
            result = result + operand if node.op in "+-" else result * operand
        return result
    if isinstance(node, ex.Binary):
        return to_sympy_here(node.left) ** to_sympy_here(node.right)
    if isinstance(node, ex.Call):
        return getattr(sp, FUNCTIONS[node.func].sympy)(*(to_sympy_here(arg) for arg in node.args))
    raise TypeError(f"not an expression node: {node!r}")


def non_finite_number(*expressions: sp.Basic) -> str | None:
    """The first number in ``expressions`` that C cannot write as a double literal
    (beyond 1.8e308, or non-zero but below the smallest double), as short text; else None."""
    for expression in expressions:
        for atom in sorted(sp.sympify(expression).atoms(sp.Number), key=sp.default_sort_key):
            if atom in (sp.nan, sp.zoo, sp.oo, -sp.oo):
                return str(atom)
            try:
                value = float(atom)
            except (OverflowError, TypeError, ValueError):
                value = math.inf
            if not math.isfinite(value) or (value == 0.0 and not atom.is_zero):
                text = sp.sstr(sp.N(atom, 6), full_prec=False)
                return text if len(text) <= 20 else text[:20] + "..."
    return None


@dataclass(frozen=True)
class Sdp:
    """One state dependent parameter of the model."""

    label: str  # "a1" .. "an" or "b": the C-safe name of the parameter
    field: str  # where it was written, e.g. "model.a[0]"
    tree: ex.Expr  # the validated expression tree (numeric evaluation)
    expression: sp.Expr  # the same, in SymPy, in terms of signal_symbol(name, lag)

    @property
    def constant(self) -> bool:
        """True when the parameter depends on no signal."""
        return not self.expression.free_symbols


@dataclass(frozen=True)
class SymbolicModel:
    """The SDP model y_k = -sum_m a_m{chi_k} y_{k-m} + b{chi_k} u_{k-delay}."""

    name: str  # C prefix
    n: int  # number of a-parameters
    delay: int  # tau
    a: tuple[Sdp, ...]  # a_1 .. a_n
    b: Sdp  # b_tau
    codegen: CodegenSection  # C options: real type, input limits, b_min
    tables: tuple[ex.Table, ...]  # lookup tables; number i is SymPy's table<i>
    signals: tuple[str, ...]  # declared measured signals, after y and r in NAME_step
    future_outputs: str  # "error", "design" or "model": how y lags < tau are predicted
    source: str  # model file, for messages
    operating_point: tuple[float, float, tuple[float, ...]] | None = None  # [operating_point] y0, u0, signals (None: zero history)
    sample_time: float | None = None  # seconds per sample (None: not given)
    units: tuple[tuple[str, str], ...] = ()  # (signal, unit) from [units]

    @property
    def start(self) -> tuple[float, float, tuple[float, ...]]:
        """(y0, u0, signal values) NAME_init settles at: the operating point, else zeros."""
        if self.operating_point is None:
            return 0.0, 0.0, tuple(0.0 for _ in self.signals)
        return self.operating_point

    @property
    def real(self) -> str:
        """The C real type, "double" or "float"."""
        return self.codegen.real

    @property
    def parameters(self) -> tuple[Sdp, ...]:
        """a_1 .. a_n then b."""
        return self.a + (self.b,)

    def max_lag(self, signal: str) -> int:
        """The largest lag of ``signal`` in any SDP (0 if it does not appear)."""
        lags = [s.lag for p in self.parameters for s in ex.signals_in(p.tree) if s.name == signal]
        return max(lags, default=0)


def _sdp(spec: Spec, label: str, field: str, tree: ex.Expr, tables: dict[ex.Table, int]) -> Sdp:
    expression = to_sympy(tree, tables)
    # SymPy may prove a user expression complex or infinite for every real
    # input (sqrt(-1 - y**2) becomes I*sqrt(...)): no real controller exists.
    for bad, what in ((sp.I, "not real-valued"), (sp.zoo, "infinite"), (sp.oo, "infinite"), (sp.nan, "undefined")):
        if expression.has(bad):
            raise DesignError(
                f"{spec.source}: {field}: the SDP is {what} for real signals "
                f"(expected a real expression, got {sp.sstr(expression)!r})"
            )
    # SymPy folds constants in arbitrary precision (1e200*y*1e200 is 1e400*y): C needs doubles.
    bad_number = non_finite_number(expression)
    if bad_number is not None:
        raise DesignError(
            f"{spec.source}: {field}: a constant of the SDP, as SymPy folds it, is not a finite double "
            f"(expected magnitudes from 4.9e-324 to 1.8e308, got {bad_number})"
        )
    return Sdp(label=label, field=field, tree=tree, expression=expression)


def symbolic_model(spec: Spec) -> SymbolicModel:
    """Turn a validated :class:`~sdpgen.spec.Spec` into a :class:`SymbolicModel`.

    Raises
    ------
    DesignError
        If SymPy shows an SDP to be complex, infinite or undefined for real signals.
    """
    tables: dict[ex.Table, int] = {}
    for tree in spec.model.a + (spec.model.b,):
        for table in ex.tables_in(tree):
            tables.setdefault(table, len(tables))
    a = tuple(_sdp(spec, f"a{m + 1}", f"model.a[{m}]", tree, tables) for m, tree in enumerate(spec.model.a))
    b = _sdp(spec, "b", "model.b", spec.model.b, tables)
    return SymbolicModel(
        name=spec.name,
        n=spec.model.n,
        delay=spec.model.delay,
        a=a,
        b=b,
        codegen=spec.codegen,
        tables=tuple(tables),
        signals=spec.model.signals,
        future_outputs=spec.design.future_outputs,
        source=spec.source,
        operating_point=None if spec.operating_point is None else spec.start,
        sample_time=spec.sample_time,
        units=spec.units,
    )

