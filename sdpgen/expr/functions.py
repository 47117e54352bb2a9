"""The one function registry: every function an SDP expression may call.

Each entry says everything every stage needs to know about one function:
its arity (the parser), its value in strict double arithmetic (constant
folding, the fixed-point tables), its value with C's semantics (the numeric
evaluator: NaN or infinity instead of an exception), its NumPy form (the
batched Monte Carlo plants), its SymPy class (the symbolic model and the C
printers), and whether the fixed-point build replaces it by a lookup table.
Adding a function is one entry here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

__all__ = [
    "Function", "FUNCTIONS", "FUNCTION_ARITY", "STRICT_FUNCTIONS", "STRICT_BINARY",
    "TABULATED_FUNCTIONS", "SYMPY_NAMES", "c_divide", "c_power",
]


@dataclass(frozen=True, kw_only=True)
class Function:
    """One whitelisted function of the expression language (fields by keyword: an entry reads as what it says)."""

    name: str  # as written in a model file
    min_args: int  # fewest arguments
    max_args: int | None  # most arguments (None: unbounded)
    strict: Callable[..., float]  # Python's math: domain errors raise (constant folding, fixed-point tables)
    c_semantics: Callable[..., float]  # as C computes it: NaN or infinity, never an exception
    vector: Callable[..., Any]  # elementwise over NumPy arrays (batched plants)
    sympy: str  # name of the SymPy class in the symbolic model (sympy.<name>)
    tabulated: bool  # the fixed-point build replaces it by a lookup table (else a node kind of its own, or refused)


def _c_function(func: Callable[..., float]) -> Callable[..., float]:
    def wrapped(*args: float) -> float:
        try:
            return func(*args)
        except ValueError:
            return math.nan
        except OverflowError:
            return math.inf

    return wrapped


def c_divide(a: float, b: float) -> float:
    """a / b as IEEE 754 division: x/0 is a signed infinity, 0/0 NaN."""
    try:
        return a / b
    except ZeroDivisionError:
        if a == 0.0 or math.isnan(a):
            return math.nan
        return math.copysign(math.inf, a) * math.copysign(1.0, b)


def c_power(a: float, b: float) -> float:
    """C's pow: a domain error is NaN, an overflow a signed infinity."""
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


def _sign(a: float) -> float:
    # sign(0) = 0 (and -0.0 for -0.0); NaN in, NaN out, as the C form and np.sign
    if a > 0.0:
        return 1.0
    if a < 0.0:
        return -1.0
    return a


def _unary(name: str, strict: Callable[..., float], vector: Callable[..., Any], *, sympy: str | None = None,
           c_semantics: Callable[..., float] | None = None) -> Function:
    return Function(
        name=name, min_args=1, max_args=1, strict=strict, c_semantics=c_semantics or _c_function(strict),
        vector=vector, sympy=sympy or name, tabulated=True,
    )


_REGISTRY = (
    _unary("sin", math.sin, np.sin),
    _unary("cos", math.cos, np.cos),
    _unary("tan", math.tan, np.tan),
    _unary("asin", math.asin, np.arcsin),
    _unary("acos", math.acos, np.arccos),
    _unary("atan", math.atan, np.arctan, c_semantics=math.atan),
    # atan2 has two arguments, so no one-dimensional table: a node kind of its own in fixed point (a table of atan on [0, 1])
    Function(name="atan2", min_args=2, max_args=2, strict=math.atan2, c_semantics=math.atan2, vector=np.arctan2,
             sympy="atan2", tabulated=False),
    _unary("sinh", math.sinh, np.sinh),
    _unary("cosh", math.cosh, np.cosh),
    _unary("tanh", math.tanh, np.tanh, c_semantics=math.tanh),
    _unary("exp", math.exp, np.exp),
    _unary("log", math.log, np.log, c_semantics=_c_log),
    # SymPy writes sqrt(x) as x**(1/2): fixed point tabulates it as a power
    _unary("sqrt", math.sqrt, np.sqrt),
    # abs, min and max are exact in integers: node kinds of their own in fixed point
    Function(name="abs", min_args=1, max_args=1, strict=math.fabs, c_semantics=math.fabs, vector=np.abs,
             sympy="Abs", tabulated=False),
    Function(name="min", min_args=2, max_args=None, strict=min, c_semantics=_c_fmin,
             vector=lambda *v: np.fmin.reduce(np.broadcast_arrays(*v)), sympy="Min", tabulated=False),
    Function(name="max", min_args=2, max_args=None, strict=max, c_semantics=_c_fmax,
             vector=lambda *v: np.fmax.reduce(np.broadcast_arrays(*v)), sympy="Max", tabulated=False),
    # sign (Coulomb friction): -1, 0 or 1, exact in integers: a node kind of its own in fixed point
    Function(name="sign", min_args=1, max_args=1, strict=_sign, c_semantics=_sign, vector=np.sign,
             sympy="sign", tabulated=False),
)

#: Every function by the name a model file writes.
FUNCTIONS: dict[str, Function] = {function.name: function for function in _REGISTRY}

#: name -> (minimum, maximum) number of arguments; None means unbounded.
FUNCTION_ARITY: dict[str, tuple[int, int | None]] = {f.name: (f.min_args, f.max_args) for f in _REGISTRY}

#: The functions as Python's math module computes them (errors raise).
STRICT_FUNCTIONS: dict[str, Callable[..., float]] = {f.name: f.strict for f in _REGISTRY}

#: The one-argument functions the fixed-point build tabulates, by SymPy class name.
TABULATED_FUNCTIONS: dict[str, Callable[[float], float]] = {f.sympy: f.strict for f in _REGISTRY if f.tabulated}

#: SymPy class names of every registered function (what a C printer may meet).
SYMPY_NAMES: frozenset[str] = frozenset(f.sympy for f in _REGISTRY)

#: Binary operators in strict double arithmetic (constant folding).
STRICT_BINARY: dict[str, Callable[[float, float], float]] = {
    "+": lambda a, b: a + b, "-": lambda a, b: a - b, "*": lambda a, b: a * b,
    "/": lambda a, b: a / b, "**": math.pow,
}
