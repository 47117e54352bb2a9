"""The C printer: one SymPy expression to C99 text.

Round-trip literals (17 significant digits, ``f`` suffix and ``sinf``-style
functions for float), an explicit symbol-to-C mapping, and only the
functions of the registry (:mod:`sdpgen.expr.functions`) or the model's
lookup tables: anything else is an error, never a comment.
"""

from __future__ import annotations

import sympy as sp
from sympy.codegen.ast import float32, float64, real
from sympy.printing.c import C99CodePrinter
from sympy.printing.codeprinter import PrintMethodNotImplementedError

from ..expr.functions import SYMPY_NAMES


__all__ = ["CPrinter"]

# Integer constants up to this magnitude print as integers; larger ones as reals
# (a C integer literal could overflow, and a float cannot hold them exactly).
_MAX_INTEGER_LITERAL = 2**24
# Integer powers up to this exponent print as repeated multiplication.
_MAX_UNROLLED_POWER = 4


class CPrinter(C99CodePrinter):
    """C99 printer with round-trip literals and an explicit symbol-to-C mapping.

    Parameters
    ----------
    real_type : {"double", "float"}
        The C floating type; "float" prints ``f``-suffixed literals and
        ``sinf``-style functions.
    names : dict
        C text for every SymPy symbol that may appear. An unmapped symbol or an
        unknown function is an error, never a comment.
    """

    def __init__(self, real_type: str, names: dict[sp.Symbol, str], functions: dict[str, str] | None = None):
        settings = {
            "strict": True,
            "math_macros": {},
            "type_aliases": {real: float32 if real_type == "float" else float64},
            "user_functions": dict(functions or {}),
        }
        super().__init__(settings)
        self._user_functions = frozenset(settings["user_functions"])
        self.real_type = real_type
        self.names = names

    def doprint(self, expr, assign_to=None):  # noqa: D102 - SymPy's entry point, checked first
        # Only the registry's functions (sdpgen.expr.functions) and the model's tables
        # reach C: anything else SymPy produced is refused, never printed.
        if isinstance(expr, sp.Basic):
            for call in expr.atoms(sp.Function):
                name = type(call).__name__
                if name not in SYMPY_NAMES and name not in self._user_functions:
                    raise PrintMethodNotImplementedError(f"function {name} is not in the function registry")
        return super().doprint(expr, assign_to)

    def literal(self, value: float) -> str:
        """A real literal that round-trips: 17 significant digits (plus ``f`` for float)."""
        if value != value or value in (float("inf"), float("-inf")):
            raise ValueError(f"cannot print a non-finite constant {value!r}")
        text = f"{value:.17g}"
        if "e" not in text and "." not in text:
            text += ".0"
        return text + ("f" if self.real_type == "float" else "")

    def _print_Float(self, expr: sp.Float) -> str:
        return self.literal(float(expr))

    def _print_Integer(self, expr: sp.Integer) -> str:
        value = int(expr)
        if abs(value) <= _MAX_INTEGER_LITERAL:
            return str(value)
        return self.literal(float(value))

    def _print_Rational(self, expr: sp.Rational) -> str:
        return self.literal(float(expr))

    def _print_NumberSymbol(self, expr: sp.Expr) -> str:
        return self.literal(float(expr))

    _print_Pi = _print_NumberSymbol
    _print_Exp1 = _print_NumberSymbol
    _print_EulerGamma = _print_NumberSymbol
    _print_GoldenRatio = _print_NumberSymbol
    _print_Catalan = _print_NumberSymbol

    def _print_Symbol(self, expr: sp.Symbol) -> str:
        try:
            return self.names[expr]
        except KeyError:
            raise KeyError(f"no C name for symbol {expr.name!r}") from None

    def _print_sign(self, expr: sp.Expr) -> str:
        # sign(0) = 0 and NaN in, NaN out: the argument itself is the result
        # when it is neither > 0 nor < 0 (+-0 or NaN). Two comparisons, no call.
        x = f"({self._print(expr.args[0])})"
        zero, one = self.literal(0.0), self.literal(1.0)
        return f"(({x} > {zero}) ? {one} : (({x} < {zero}) ? -{one} : {x}))"

    def _print_Pow(self, expr: sp.Pow) -> str:
        exponent = expr.exp
        if exponent.is_Integer and 1 <= abs(int(exponent)) <= _MAX_UNROLLED_POWER:
            base = self.parenthesize(expr.base, 100)  # always parenthesise a compound base
            product = "*".join([base] * abs(int(exponent)))
            if int(exponent) > 0:
                return product if int(exponent) == 1 else f"({product})"
            return f"({self.literal(1.0)}/({product}))"
        if exponent.is_Integer and int(exponent) == 0:
            return self.literal(1.0)
        return super()._print_Pow(expr)
