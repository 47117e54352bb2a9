"""Readable equations of the algebraic solution (``sdpgen show``), like eqs. (16)-(19)."""

from __future__ import annotations

import sympy as sp
from sympy.printing.str import StrPrinter

from .assignment import characteristic_polynomial, pole_assignment
from .symbolic import SymbolicModel, shift

__all__ = ["explain"]


class _ShortestPrinter(StrPrinter):
    """SymPy's text with every Float as the shortest text of its double (``repr``): -0.95, not -0.950000000000000."""

    def _print_Float(self, expr: sp.Float) -> str:
        return repr(float(expr))


def shortest_text(value: sp.Expr) -> str:
    """``value`` as ``sympy.sstr`` writes it, but with floats in their shortest round-trip form."""
    return _ShortestPrinter({"order": None}).doprint(value)


def _line(target: str, value: sp.Expr) -> str:
    return f"  {target} = {shortest_text(value)}"


def explain(model: SymbolicModel, poles: tuple[complex, ...]) -> str:
    """The solution of the pole assignment as text: symbolic, then with the model's SDPs."""
    n, tau = model.n, model.delay
    total = n + tau
    d_symbols = [sp.Symbol(f"d_{i}") for i in range(1, total + 1)]
    lines = [
        f"{model.name}: n = {n}, delay = {tau}, N = n + delay = {total}",
        *_timing_lines(model),
        "",
        "Model:",
        "  y[k] = " + " ".join(f"- a_{m}{{chi_k}}*y[k-{m}]" for m in range(1, n + 1)) + f" + b{{chi_k}}*u[k-{tau}]",
    ]
    for sdp in model.parameters:
        symbol = f"a_{sdp.label[1:]}" if sdp.label.startswith("a") else "b"
        lines.append(f"  {symbol}{{chi_k}} = {shortest_text(sdp.expression)}")

    lines += ["", "Algebraic solution (a_m(s) = a_m{chi_{k+s}}, b(s) = b{chi_{k+s}}; like eq. 16):"]
    symbolic = pole_assignment(
        n, tau, lambda m, s: sp.Symbol(f"a_{m}({s})"), lambda s: sp.Symbol(f"b({s})"), d_symbols
    )
    lines += [_line(a.target.name, a.value) for a in symbolic.assignments]
    lines += _gains_from_bar(n, tau, "b({s})")

    lines += ["", "With this model's SDPs (signals as at sample k; like eq. 19):"]
    substituted = pole_assignment(
        n,
        tau,
        lambda m, s: shift(model.a[m - 1].expression, s),
        lambda s: shift(model.b.expression, s),
        d_symbols,
    )
    lines += [_line(a.target.name, a.value) for a in substituted.assignments]
    lines.append(f"  b(tau) = b{{chi_(k+{tau})}} = {shortest_text(substituted.divisor)}")
    if model.future_outputs != "error":
        source = "the design response y_d" if model.future_outputs == "design" else "the SDP model's prediction"
        lines.append(f"  (y[k+j], j >= 1, are not measured yet: future_outputs = {model.future_outputs!r} uses {source})")
    for index, table in enumerate(model.tables):
        lines.append(f"  table{index}: piecewise linear on {len(table.x)} breakpoints [{table.x[0]!r} .. {table.x[-1]!r}], clamped outside")

    d = characteristic_polynomial(poles)
    lines += ["", "Design polynomial D(z^-1) = 1 + d_1 z^-1 + ... from the poles " + ", ".join(_pole_text(p) for p in poles) + ":"]
    lines += [f"  d_{i} = {value!r}" for i, value in enumerate(d, start=1)]
    lines.append(f"  D(1) = {1.0 + sum(d)!r}")

    lines += [
        "",
        "Incremental control law (general eq. 18), one division per sample:",
        "  b(tau)_k u[k] = b(tau)_(k-1) u[k-1]",
        f"      - sum_i (fbar_i,k y[k-i] - fbar_i,k-1 y[k-1-i])          i = 0 .. {n - 1}",
    ]
    if tau > 1:
        lines.append(f"      - sum_i (bg_i,k u[k-i] - bg_i,k-1 u[k-1-i])              i = 1 .. {tau - 1}")
    lines.append("      + D(1) (r[k] - y[k])")
    return "\n".join(lines) + "\n"


def _timing_lines(model: SymbolicModel) -> list[str]:
    """The sample time and the units, when the model file gives them."""
    lines = [] if model.sample_time is None else [f"sample time = {model.sample_time!r} s"]
    if model.units:
        lines.append("units: " + ", ".join(f"{name} in {unit}" for name, unit in model.units))
    return lines


def _gains_from_bar(n: int, tau: int, b_name: str) -> list[str]:
    b_tau = b_name.format(s=tau)
    lines = [f"  f_{i} = fbar{i} / {b_tau}" for i in range(n)]
    lines += [f"  g_{i} = {b_name.format(s=tau - i)} / {b_tau} * gbar{i}   (eq. 12)" for i in range(1, tau)]
    lines.append(f"  k_I = D(1) / {b_tau}")
    return lines


def _pole_text(pole: complex) -> str:
    return f"{pole.real}" if pole.imag == 0 else f"{pole.real}{pole.imag:+}j"
