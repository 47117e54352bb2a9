"""The design stage: nonlinear pole assignment, solved algebraically.

For the SDP model of :mod:`sdpgen.design.symbolic` and design poles p_1..p_N
(N = n + tau), the pole assignment Sigma_k v_k = beta_k of the paper is solved
by the recursion of ``general-pole-assignment.md`` (never by inverting
Sigma_k, never expanded into one formula):

1. gbar_i = beta_i - sum_{j<i} alpha_{i-j}(tau-j) gbar_j,  i = 1 .. tau-1
2. b(tau) k_I = D(1)
3. fbar_{n-1} = sum_j alpha_{N-j}(tau-j) gbar_j - beta_N,
   fbar_{m-1} = fbar_m - (beta_{tau+m} - sum_j alpha_{tau+m-j}(tau-j) gbar_j)
4. b(tau) g_i = b(tau-i) gbar_i

Here a_m(s) is a_m{chi_{k+s}}, alpha_m = a_m - a_{m-1} (a_0 = 1) and
beta_i = d_i - alpha_i(tau). The result is an ordered list of assignments
with intermediate symbols, followed by the incremental control law (the
general eq. 18) multiplied through by b(tau).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Callable, Sequence

import sympy as sp

from ..errors import DesignError
from .symbolic import Sdp, SymbolicModel, non_finite_number, shift, signal_of, signal_symbol

__all__ = [
    "Assignment",
    "Solution",
    "StoredSdp",
    "Design",
    "characteristic_polynomial",
    "pole_assignment",
    "sigma_system",
    "design_controller",
    "R_SYMBOL",
    "DIVISOR",
]

R_SYMBOL = sp.Symbol("r[k]", real=True)
DIVISOR = sp.Symbol("divisor", real=True)  # b(tau)_k as applied this sample (the previous one while gains are held)


@dataclass(frozen=True)
class Assignment:
    """``target = value``, one line of the per-sample computation."""

    target: sp.Symbol
    value: sp.Expr


@dataclass(frozen=True)
class Solution:
    """The algebraic solution of Sigma_k v_k = beta_k as ordered assignments."""

    assignments: tuple[Assignment, ...]  # gbar_1.., then fbar_{n-1}..fbar_0, then bg_1..
    gbar: tuple[sp.Symbol, ...]  # gbar_1 .. gbar_{tau-1}
    fbar: tuple[sp.Symbol, ...]  # fbar_0 .. fbar_{n-1}, fbar_i = b(tau) f_i
    bg: tuple[sp.Symbol, ...]  # b(tau-i) gbar_i = b(tau) g_i, i = 1 .. tau-1
    divisor: sp.Expr  # b(tau): the one division of the control law
    dc_gain: sp.Expr  # D(1) = b(tau) k_I, a constant


def characteristic_polynomial(poles: Sequence[complex]) -> tuple[float, ...]:
    """Coefficients d_1 .. d_N of D(z^-1) = prod (1 - p_i z^-1).

    Complex poles must come in conjugate pairs; each pair is multiplied in as
    the real quadratic 1 - 2 Re(p) z^-1 + |p|^2 z^-2, so the result is real.
    The product is exact, in rational arithmetic on the poles as written (the
    shortest decimal of each double, ``repr``), and each coefficient is
    rounded to a double once: the poles 0.2, 0.2, 0.5±0.4j, 0.7, 0.7 give
    d_6 = 0.008036, not the 0.008036000000000001 of a double recurrence,
    the same on every machine.
    """
    coefficients, denominator = [1], 1  # integers over one common denominator: exact and fast

    def multiply(factor: list[Fraction]) -> None:
        nonlocal denominator
        scale = math.lcm(*(f.denominator for f in factor))
        integers = [int(f * scale) for f in factor]
        product = [0] * (len(coefficients) + len(integers) - 1)
        for i, c in enumerate(coefficients):
            for j, f in enumerate(integers):
                product[i + j] += c * f
        coefficients[:] = product
        denominator *= scale

    for pole in poles:
        real, imag = Fraction(repr(pole.real)), Fraction(repr(pole.imag))
        if pole.imag == 0.0:
            multiply([Fraction(1), -real])
        elif pole.imag > 0.0:
            multiply([Fraction(1), -2 * real, real * real + imag * imag])
    return tuple(_to_double(c, denominator) for c in coefficients[1:])


def _to_double(numerator: int, denominator: int) -> float:
    """numerator / denominator correctly rounded; beyond the doubles a signed infinity (refused later)."""
    try:
        return numerator / denominator  # int / int is correctly rounded
    except OverflowError:
        return math.inf if numerator > 0 else -math.inf


def pole_assignment(
    n: int,
    delay: int,
    a_of: Callable[[int, int], sp.Expr],
    b_of: Callable[[int], sp.Expr],
    d: Sequence[sp.Expr],
    prefix: str = "",
) -> Solution:
    """Solve the nonlinear pole assignment by the general recursion.

    Parameters
    ----------
    n, delay : int
        Model order and time delay tau (both >= 1).
    a_of : callable
        ``a_of(m, s)`` is a_m{chi_{k+s}} for m = 1 .. n, s = 1 .. tau
        (symbols, numbers or expressions).
    b_of : callable
        ``b_of(s)`` is b_tau{chi_{k+s}} for s = 1 .. tau.
    d : sequence
        d_1 .. d_N of the design polynomial (numbers or symbols).
    prefix : str
        Prefix of the intermediate symbols' names.

    Returns
    -------
    Solution
        Ordered assignments computing gbar, fbar and b*gbar; nothing is divided.
    """
    tau = delay
    total = n + tau
    if len(d) != total:
        raise ValueError(f"expected {total} design coefficients, got {len(d)}")
    alpha = _alpha(n, a_of)

    def beta(i: int) -> sp.Expr:
        return d[i - 1] - alpha(i, tau)

    gbar = tuple(sp.Symbol(f"{prefix}gbar{i}", real=True) for i in range(1, tau))
    fbar = tuple(sp.Symbol(f"{prefix}fbar{i}", real=True) for i in range(n))
    bg = tuple(sp.Symbol(f"{prefix}bg{i}", real=True) for i in range(1, tau))

    def g_terms(row: int, below: int) -> sp.Expr:
        """sum over j = 1 .. below of alpha_{row-j}(tau-j) gbar_j (only the non-zero alphas)."""
        low = max(1, row - (n + 1))
        return sp.Add(*(alpha(row - j, tau - j) * gbar[j - 1] for j in range(low, below + 1)))

    assignments: list[Assignment] = []
    for i in range(1, tau):
        assignments.append(Assignment(gbar[i - 1], beta(i) - g_terms(i, i - 1)))
    assignments.append(Assignment(fbar[n - 1], g_terms(total, tau - 1) - beta(total)))
    for m in range(n - 1, 0, -1):
        row = tau + m
        assignments.append(Assignment(fbar[m - 1], fbar[m] - (beta(row) - g_terms(row, tau - 1))))
    for i in range(1, tau):
        assignments.append(Assignment(bg[i - 1], b_of(tau - i) * gbar[i - 1]))
    dc_gain = 1 + sp.Add(*d)
    return Solution(tuple(assignments), gbar, fbar, bg, b_of(tau), dc_gain)


def _alpha(n: int, a_of: Callable[[int, int], Any]) -> Callable[[int, int], Any]:
    """alpha_m(s) = a_m(s) - a_{m-1}(s), with a_0 = 1 and a_m = 0 outside 0 .. n."""

    def a(m: int, s: int) -> Any:
        if m == 0:
            return 1
        if m < 0 or m > n:
            return 0
        return a_of(m, s)

    return lambda m, s: a(m, s) - a(m - 1, s)


def sigma_system(
    n: int,
    delay: int,
    a_of: Callable[[int, int], Any],
    b_of: Callable[[int], Any],
    d: Sequence[Any],
    zeros: Callable[[int, int], Any] = sp.zeros,
) -> tuple[Any, Any]:
    """Sigma_k and beta_k of the general note, for unknowns [f_0..f_{n-1}, gbar_1..gbar_{tau-1}, +k_I].

    Row i = 1 .. N reads
    sum_j alpha_{i-j}(tau-j) gbar_j + b(tau) (f_{i-tau} - f_{i-tau-1}) + [i = tau] b(tau) k_I = beta_i.
    ``zeros(rows, columns)`` makes the matrices: SymPy's by default, or e.g.
    ``lambda r, c: numpy.zeros((r, c))`` with numeric ``a_of``/``b_of`` for an
    online numeric solve. The generated controller never builds it.
    """
    tau = delay
    total = n + tau
    alpha = _alpha(n, a_of)
    sigma = zeros(total, total)
    beta = zeros(total, 1)
    for i in range(1, total + 1):
        for m in range(n):
            coefficient = (1 if i - tau == m else 0) - (1 if i - tau - 1 == m else 0)
            sigma[i - 1, m] = b_of(tau) * coefficient
        for j in range(1, tau):
            sigma[i - 1, n + j - 1] = alpha(i - j, tau - j)
        sigma[i - 1, total - 1] = b_of(tau) if i == tau else 0
        beta[i - 1] = d[i - 1] - alpha(i, tau)
    return sigma, beta


@dataclass(frozen=True)
class StoredSdp:
    """A non-constant SDP: evaluated once per sample from measurements, older shifts stored.

    ``shift`` is the highest shift whose value uses only measured signals
    (tau, or less when the SDP needs predicted outputs); shifts above it are
    recomputed from predictions every sample (``predicted``).
    """

    sdp: Sdp
    shift: int  # f = min(tau, smallest y lag): the shift evaluated from measurements
    fresh: sp.Symbol  # its value at chi_{k+f}, computed this sample
    fresh_value: sp.Expr  # the SDP forward-shifted by f (only measured signals)
    history: tuple[sp.Symbol, ...]  # values at shifts f-1, ..., 1, 0: one sample older each
    predicted: tuple[tuple[sp.Symbol, sp.Expr], ...]  # shifts f+1 .. tau from predicted outputs, recomputed each sample


@dataclass(frozen=True)
class Design:
    """Everything the controller computes each sample, as SymPy assignments."""

    model: SymbolicModel
    d: tuple[float, ...]  # d_1 .. d_N
    solution: Solution  # gains in terms of SDP value symbols, as solved
    assignments: tuple[Assignment, ...]  # the solution's assignments after constant folding
    sdps: tuple[StoredSdp, ...]  # non-constant SDPs, in model order (a1 .. an, b)
    numerator: sp.Expr  # b(tau) u_k by the incremental law, expanded as the paper writes it (the fixed-point build: exact at rest in integers)
    increment: sp.Expr  # b(tau)_k (u_k - u_{k-1}): u_k = u_{k-1} + increment / DIVISOR, exact at steady state
    previous: tuple[tuple[sp.Symbol, sp.Expr], ...]  # (stored previous value, this sample's value)
    prediction: sp.Expr  # the model's one-step prediction of y_k from the stored history
    future: tuple[Assignment, ...]  # ordered: predicted SDP values and outputs yhat_j (y lags < tau)
    design_filter: sp.Expr | None  # "design" mode: y_d[k+tau-1] from the stored y_d and r_{k-1}
    y_history: int  # how many past outputs y_{k-1} .. are stored
    u_history: int  # how many past inputs u_{k-1} .. are stored
    signal_history: tuple[tuple[str, int], ...]  # (signal, how many past values) per declared signal

    @property
    def total_order(self) -> int:
        """N = n + tau."""
        return self.model.n + self.model.delay


def _sdp_value_symbol(sdp: Sdp, s: int) -> sp.Symbol:
    return sp.Symbol(f"{sdp.label}_k{s}", real=True)


def predicted_output(j: int) -> sp.Symbol:
    """The symbol of the predicted output yhat_{k+j}."""
    return sp.Symbol(f"yhat{j}", real=True)


def design_history(i: int) -> sp.Symbol:
    """The stored design response y_d[k+tau-2-i] ("design" mode)."""
    return sp.Symbol(f"yd_prev{i}", real=True)


DESIGN_NEW = sp.Symbol("yd_new", real=True)  # y_d[k+tau-1], computed this sample
R_LAST = sp.Symbol("r_last", real=True)  # the last valid command r_{k-1}


def _lags(expression: sp.Expr, name: str) -> list[int]:
    return [signal[1] for symbol in expression.free_symbols if (signal := signal_of(symbol)) and signal[0] == name]


def design_controller(model: SymbolicModel, poles: Sequence[complex]) -> Design:
    """Design the SDP/PIP controller of ``model`` for the given poles.

    Parameters
    ----------
    model : SymbolicModel
        The SDP model (validated: causal, assignable at start).
    poles : sequence of complex
        The n + tau closed-loop poles.

    Returns
    -------
    Design
    """
    n, tau = model.n, model.delay
    d = characteristic_polynomial(poles)
    _check_polynomial(model, d)
    solution = pole_assignment(
        n,
        tau,
        lambda m, s: _sdp_value(model.a[m - 1], s),
        lambda s: _sdp_value(model.b, s),
        [sp.Float(c) for c in d],
    )
    sdps = _stored_sdps(model)
    future, design_filter = _future_outputs(model, sdps, d)
    assignments, constants = _fold_constant_gains(solution)
    numerator, increment, previous = _incremental_law(model, solution, constants)
    y = [signal_symbol("y", lag) for lag in range(n + 1)]
    prediction = -sp.Add(*(_sdp_value(model.a[m - 1], 0) * y[m] for m in range(1, n + 1)))
    prediction += _sdp_value(model.b, 0) * signal_symbol("u", tau)

    def history_needed(name: str, floor: int) -> int:
        needed = [max(_lags(stored.fresh_value, name) + [0]) for stored in sdps]
        needed += [max(_lags(expression, name) + [0]) for stored in sdps for _, expression in stored.predicted]
        return max([floor] + needed)

    _check_constants(model, solution.dc_gain, numerator, prediction, design_filter or 0,
                     *(a.value for a in assignments), *(value for _, value in previous), *(a.value for a in future))
    return Design(
        model=model,
        d=d,
        solution=solution,
        assignments=assignments,
        sdps=sdps,
        numerator=numerator,
        increment=increment,
        previous=previous,
        prediction=prediction,
        future=tuple(future),
        design_filter=design_filter,
        # The law needs y_{k-n} and u_{k-tau}; the SDPs need what their shifted terms read.
        y_history=history_needed("y", n),
        u_history=history_needed("u", tau),
        # a signal keeps at least its last valid value (for a non-finite one)
        signal_history=tuple((name, history_needed(name, 1)) for name in model.signals),
    )


def _check_polynomial(model: SymbolicModel, d: tuple[float, ...]) -> None:
    """The design polynomial D and D(1) must be finite doubles (n + tau poles near 1 overflow them)."""
    for index, coefficient in enumerate(d, start=1):
        if not math.isfinite(coefficient):
            raise DesignError(
                f"{model.source}: design.poles: the design polynomial's coefficient d_{index} is not a finite double "
                f"(expected |d_i| < 1.8e308: fewer poles or poles nearer 0, got {coefficient})"
            )
    if not math.isfinite(1.0 + sum(d)):
        raise DesignError(f"{model.source}: design.poles: D(1) = 1 + sum d_i is not a finite double (expected < 1.8e308, got {1.0 + sum(d)})")


def _check_constants(model: SymbolicModel, *expressions: sp.Expr) -> None:
    """Every number the C will print (gains folded with the SDPs and D) must be a finite double."""
    bad_number = non_finite_number(*expressions)
    if bad_number is not None:
        raise DesignError(
            f"{model.source}: design.poles: a constant of the pole assignment is not a finite double for these "
            f"poles and SDPs (expected magnitudes from 4.9e-324 to 1.8e308, got {bad_number})"
        )


def _sdp_value(sdp: Sdp, s: int) -> sp.Expr:
    """The SDP at chi[k+s]: its expression when constant, else the symbol of its stored or fresh value."""
    return sdp.expression if sdp.constant else _sdp_value_symbol(sdp, s)


def _incremental_law(model: SymbolicModel, solution: Solution, constants: dict[sp.Symbol, sp.Expr]) -> tuple[sp.Expr, sp.Expr, tuple]:
    """The incremental law (general eq. 18) times b(tau), in two arithmetic forms.

    For floating point the increment: each pair c_k x_j - c_{k-1} x_{j+1} of
    the law is written c_k (x_j - x_{j+1}) + (c_k - c_{k-1}) x_{j+1} (sign folded
    in), so every term is a difference that is exactly zero when the loop is
    at rest, at any operating point, and u_k = u_{k-1} + increment / b(tau)_k;
    the expanded law would cancel large equal products in rounded arithmetic.
    For fixed point the numerator b(tau)_k u_k as the paper writes it: integer
    products of equal operands cancel exactly at rest, and the expanded form
    needs fewer operations. Unevaluated sums and products keep SymPy from
    expanding the increment. Also returns the previous-sample values both read.
    """
    n, tau = model.n, model.delay
    previous_f = tuple(sp.Symbol(f"{f.name}_prev", real=True) for f in solution.fbar)
    previous_bg = tuple(sp.Symbol(f"{g.name}_prev", real=True) for g in solution.bg)
    previous_divisor = sp.Symbol("divisor_prev", real=True)
    y = [signal_symbol("y", lag) for lag in range(n + 1)]
    u = [signal_symbol("u", lag) for lag in range(tau + 1)]

    def minus_pair(current: sp.Symbol, previous: sp.Symbol, new: sp.Expr, old: sp.Expr) -> sp.Expr:
        """-(current new - previous old) = current (old - new) + (previous - current) old."""
        current = constants.get(current, current)
        return sp.Add(
            sp.Mul(current, sp.Add(old, -new), evaluate=False),
            sp.Mul(sp.Add(previous, -current), old, evaluate=False),
            evaluate=False,
        )

    terms = [minus_pair(solution.fbar[i], previous_f[i], y[i], y[i + 1]) for i in range(n)]
    terms += [minus_pair(solution.bg[i - 1], previous_bg[i - 1], u[i], u[i + 1]) for i in range(1, tau)]
    terms.append(sp.Mul(solution.dc_gain, sp.Add(R_SYMBOL, -y[0]), evaluate=False))
    numerator = (
        previous_divisor * u[1]
        - sp.Add(*(solution.fbar[i] * y[i] - previous_f[i] * y[i + 1] for i in range(n)))
        - sp.Add(*(solution.bg[i - 1] * u[i] - previous_bg[i - 1] * u[i + 1] for i in range(1, tau)))
        + solution.dc_gain * (R_SYMBOL - y[0])
    ).xreplace(constants)
    increment = sp.Add(sp.Mul(sp.Add(previous_divisor, -DIVISOR), u[1], evaluate=False), *terms, evaluate=False)
    previous = tuple(zip(previous_f, (f.xreplace(constants) for f in solution.fbar)))
    previous += tuple(zip(previous_bg, (g.xreplace(constants) for g in solution.bg)))
    previous += ((previous_divisor, solution.divisor),)
    return numerator, increment, previous


def _fold_constant_gains(solution: Solution) -> tuple[tuple[Assignment, ...], dict[sp.Symbol, sp.Expr]]:
    """Gains that depend on no signal (e.g. a linear model) become constants in the code
    instead of run-time arithmetic: the assignments kept, and the folded values."""
    constants: dict[sp.Symbol, sp.Expr] = {}
    kept: list[Assignment] = []
    for assignment in solution.assignments:
        folded = assignment.value.xreplace(constants)
        if folded.free_symbols:
            kept.append(Assignment(assignment.target, folded))
        else:
            constants[assignment.target] = folded
    return tuple(kept), constants


def _fresh_shift(model: SymbolicModel, sdp: Sdp) -> int:
    """Where a non-constant SDP is evaluated from measurements once per sample:
    shift f = min(tau, smallest y lag). Its values at shifts f-1 .. 0 are those of
    earlier samples (shift 0 serves the one-step prediction of y_k when a
    measurement is missing); shifts f+1 .. tau need predicted outputs and are
    recomputed every sample."""
    return min([model.delay] + _lags(sdp.expression, "y"))


def _with_predictions(expression: sp.Expr) -> sp.Expr:
    replacements = {}
    for symbol in expression.free_symbols:
        signal = signal_of(symbol)
        if signal and signal[0] == "y" and signal[1] < 0:
            replacements[symbol] = predicted_output(-signal[1])
    return expression.xreplace(replacements)


def _stored_sdps(model: SymbolicModel) -> tuple[StoredSdp, ...]:
    tau = model.delay
    stored = []
    for sdp in model.parameters:
        if sdp.constant:
            continue
        f = _fresh_shift(model, sdp)
        stored.append(StoredSdp(
            sdp=sdp,
            shift=f,
            fresh=_sdp_value_symbol(sdp, f),
            fresh_value=shift(sdp.expression, f),
            history=tuple(_sdp_value_symbol(sdp, s) for s in range(f - 1, -1, -1)),
            predicted=tuple((_sdp_value_symbol(sdp, s), _with_predictions(shift(sdp.expression, s))) for s in range(f + 1, tau + 1)),
        ))
    return tuple(stored)


def _future_outputs(model: SymbolicModel, sdps: tuple[StoredSdp, ...], d: tuple[float, ...]) -> tuple[list[Assignment], sp.Expr | None]:
    """Outputs before they are measured (section 3.3), and the SDP values that use them;
    with ``future_outputs = "design"`` also the design response filter."""
    n, tau = model.n, model.delay
    horizon = max([tau - stored.shift for stored in sdps] + [0])
    future: list[Assignment] = []
    design_filter = None
    if not horizon:
        return future, design_filter
    mode = model.future_outputs
    if mode == "design":
        # y_d[k+tau-1] = -sum d_i y_d[k+tau-1-i] + D(1) r_{k-1}; y_d[k+j] = stored or new
        design_filter = -sp.Add(*(sp.Float(c) * design_history(i) for i, c in enumerate(d))) + sp.Float(1.0 + sum(d)) * R_LAST
        for j in range(1, horizon + 1):
            future.append(Assignment(predicted_output(j), DESIGN_NEW if j == tau - 1 else design_history(tau - 2 - j)))
    for s_ in range(1, tau + 1):
        future += [Assignment(symbol, expression) for stored in sdps for symbol, expression in stored.predicted if symbol == _sdp_value_symbol(stored.sdp, s_)]
        if mode == "model" and s_ <= horizon:
            past = lambda i: signal_symbol("y", -i) if i <= 0 else predicted_output(i)  # noqa: E731
            estimate = -sp.Add(*(_sdp_value(model.a[m - 1], s_) * past(s_ - m) for m in range(1, n + 1)))
            estimate += _sdp_value(model.b, s_) * signal_symbol("u", tau - s_)
            future.append(Assignment(predicted_output(s_), estimate))
    return future, design_filter
