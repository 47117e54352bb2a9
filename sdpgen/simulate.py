"""The simulate stage: plant, design response, reference controller, verification.

Nothing here uses the generated C's SymPy path: the plant and the reference
controller evaluate the model file's expression trees directly
(:func:`sdpgen.expr.compile_numeric`), and the reference controller solves
Sigma_k v_k = beta_k numerically at every sample (the paper's "online" way),
then applies the same incremental law. The closed loop through the C is
therefore checked against independent code, and against Theorem 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from .design import characteristic_polynomial, sigma_system
from .expr import compile_numeric
from .spec import Spec

__all__ = [
    "reference_signal",
    "design_response",
    "SdpPlant",
    "ReferenceController",
    "LoopResult",
    "run_closed_loop",
    "Verification",
    "tolerance",
    "verify_run",
]


def reference_signal(pairs: Sequence[tuple[int, float]], steps: int) -> np.ndarray:
    """Piecewise-constant r_0 .. r_{steps-1} from (sample, value) pairs starting at sample 0."""
    r = np.zeros(steps)
    for index, (sample, value) in enumerate(pairs):
        end = pairs[index + 1][0] if index + 1 < len(pairs) else steps
        r[min(sample, steps) : min(end, steps)] = value
    return r


def design_response(d: Sequence[float], delay: int, r: np.ndarray) -> np.ndarray:
    """y_d = D(1)/D(z^-1) r_{k-delay}, from zero initial conditions (eq. 13)."""
    gain = 1.0 + sum(d)
    y = np.zeros(len(r))
    for k in range(len(r)):
        acc = gain * r[k - delay] if k >= delay else 0.0
        for i, coefficient in enumerate(d, start=1):
            if k - i >= 0:
                acc -= coefficient * y[k - i]
        y[k] = acc
    return y


class _History:
    """Signal values by absolute sample index; zero before the start."""

    def __init__(self) -> None:
        self.values: dict[str, list[float]] = {"y": [], "u": []}

    def at(self, name: str, index: int) -> float:
        series = self.values[name]
        if index < 0:
            return 0.0
        return series[index]


class SdpPlant:
    """The SDP model of the spec as a plant: y_k = -sum a_m{chi_k} y_{k-m} + b{chi_k} u_{k-tau}."""

    def __init__(self, spec: Spec):
        self.n = spec.model.n
        self.delay = spec.model.delay
        self._a = [compile_numeric(tree) for tree in spec.model.a]
        self._b = compile_numeric(spec.model.b)
        self.reset()

    def reset(self) -> None:
        """Zero history."""
        self._history = _History()
        self.sdp_values: list[tuple[float, ...]] = []

    def measure(self, k: int) -> float:
        """y_k from the stored history (call once per sample, before :meth:`apply`)."""
        history = self._history

        def lookup(name: str, lag: int) -> float:
            return history.at(name, k - lag)

        a = [f(lookup) for f in self._a]
        b = self._b(lookup)
        y = -sum(a_m * history.at("y", k - m) for m, a_m in enumerate(a, start=1)) + b * history.at("u", k - self.delay)
        self.sdp_values.append(tuple(a) + (b,))
        history.values["y"].append(y)
        return y

    def apply(self, k: int, u: float) -> None:
        """Record u_k as applied."""
        self._history.values["u"].append(float(u))


class ReferenceController:
    """Pure-Python twin of the generated controller, from independent code.

    Each sample it evaluates the SDPs at shifts 1 .. tau from the history,
    solves Sigma_k v_k = beta_k with :func:`numpy.linalg.solve`, and applies
    the incremental law with the previous sample's fbar, b*gbar and divisor.
    """

    def __init__(self, spec: Spec):
        self.n = spec.model.n
        self.delay = spec.model.delay
        self.d = characteristic_polynomial(spec.design.poles)
        self._a = [compile_numeric(tree) for tree in spec.model.a]
        self._b = compile_numeric(spec.model.b)
        self.reset()

    def reset(self) -> None:
        """Zero history: previous gains are those computed with every signal zero."""
        self._history = _History()
        self._k = 0
        self._previous = self._gains(-1)
        self.last_divisor = math.nan

    def _gains(self, k: int) -> tuple[np.ndarray, np.ndarray, float]:
        """fbar_0..fbar_{n-1}, b(tau-i) gbar_i for i = 1..tau-1, and b(tau), at sample k."""
        n, tau, history = self.n, self.delay, self._history

        def at_shift(s: int) -> Callable[[str, int], float]:
            return lambda name, lag: history.at(name, k + s - lag)

        a = {(m, s): f(at_shift(s)) for s in range(1, tau + 1) for m, f in enumerate(self._a, start=1)}
        b = {s: self._b(at_shift(s)) for s in range(1, tau + 1)}
        sigma, beta = sigma_system(n, tau, lambda m, s: a[(m, s)], lambda s: b[s], self.d, zeros=lambda r, c: np.zeros((r, c)))
        # A diverged run gives NaN, as the C does; it must not warn or raise.
        with np.errstate(all="ignore"):
            try:
                v = np.linalg.solve(sigma, beta[:, 0])
            except np.linalg.LinAlgError:
                v = np.full(n + tau, np.nan)
            f = v[:n]
            gbar = v[n : n + tau - 1]
            fbar = b[tau] * f
            bg = np.array([b[tau - i] * gbar[i - 1] for i in range(1, tau)])
        return fbar, bg, b[tau]

    def compute(self, y: float, r: float) -> float:
        """u_k for the measured y_k and command r_k, from the stored history."""
        n, tau, history, k = self.n, self.delay, self._history, self._k
        y = float(y)
        history.values["y"].append(y)
        try:
            fbar, bg, divisor = self._gains(k)
        finally:
            history.values["y"].pop()
        previous_fbar, previous_bg, previous_divisor = self._previous

        def y_at(lag: int) -> float:
            return y if lag == 0 else history.at("y", k - lag)

        def u_at(lag: int) -> float:
            return history.at("u", k - lag)

        numerator = previous_divisor * u_at(1)
        numerator -= sum(fbar[i] * y_at(i) - previous_fbar[i] * y_at(i + 1) for i in range(n))
        numerator -= sum(bg[i - 1] * u_at(i) - previous_bg[i - 1] * u_at(i + 1) for i in range(1, tau))
        numerator += (1.0 + sum(self.d)) * (r - y)
        self._pending = (y, (fbar, bg, divisor))
        self.last_divisor = divisor
        with np.errstate(all="ignore"):
            return float(np.float64(numerator) / np.float64(divisor))

    def advance(self, u_applied: float) -> None:
        """Record the u_k actually applied and move to the next sample."""
        y, gains = self._pending
        self._history.values["y"].append(y)
        self._history.values["u"].append(float(u_applied))
        self._previous = gains
        self._k += 1

    def step(self, y: float, r: float) -> float:
        """:meth:`compute` then :meth:`advance` with the computed u_k."""
        u = self.compute(y, r)
        self.advance(u)
        return u


@dataclass(frozen=True)
class LoopResult:
    """One closed-loop run: arrays indexed by sample k."""

    r: np.ndarray
    y: np.ndarray
    u: np.ndarray  # applied u_k (from the controller under test)
    y_design: np.ndarray  # D(1)/D r_{k-tau}
    u_reference: np.ndarray  # the reference controller's u_k from the same history
    b_tau: np.ndarray  # b_tau{chi_{k+tau}}, the divisor used at sample k
    sdp_values: np.ndarray  # plant SDPs a_1{chi_k} .. a_n{chi_k}, b{chi_k} per sample


def run_closed_loop(spec: Spec, step: Callable[[float, float], float], steps: int | None = None) -> LoopResult:
    """Run the controller ``step(y, r) -> u`` against the spec's plant.

    The reference controller is replayed on the same history (the same y_k
    and the same applied u), never on its own outputs.
    """
    steps = spec.simulation.steps if steps is None else steps
    r = reference_signal(spec.simulation.reference, steps)
    plant = SdpPlant(spec)
    twin = ReferenceController(spec)
    y = np.zeros(steps)
    u = np.zeros(steps)
    u_reference = np.zeros(steps)
    b_tau = np.zeros(steps)
    for k in range(steps):
        y[k] = plant.measure(k)
        u[k] = step(y[k], r[k])
        u_reference[k] = twin.compute(y[k], r[k])
        b_tau[k] = twin.last_divisor
        twin.advance(u[k])
        plant.apply(k, u[k])
    d = characteristic_polynomial(spec.design.poles)
    return LoopResult(
        r=r,
        y=y,
        u=u,
        y_design=design_response(d, spec.model.delay, r),
        u_reference=u_reference,
        b_tau=b_tau,
        sdp_values=np.array(plant.sdp_values),
    )


def tolerance(real: str) -> float:
    """Relative bound of verification: 1e-9 for double, 1e-4 for float."""
    return 1e-9 if real == "double" else 1e-4


def _max_abs(values: np.ndarray) -> float:
    if not np.all(np.isfinite(values)):
        return math.inf
    return float(np.max(np.abs(values))) if len(values) else 0.0


def _min_abs_finite(values: np.ndarray) -> float:
    finite = np.abs(values[np.isfinite(values)])
    return float(np.min(finite)) if len(finite) else math.nan


@dataclass(frozen=True)
class Verification:
    """The figures ``sdpgen verify`` reports."""

    name: str
    real: str
    steps: int
    max_y_error: float  # max |y - y_d|
    y_bound: float  # tolerance * max(1, max|r|)
    max_u_error: float  # max |u_C - u_Py|
    u_bound: float  # tolerance * max(1, max|u|)
    min_abs_b: float  # min |b_tau| seen by the controller
    max_abs_u: float

    @property
    def passed(self) -> bool:
        """Both errors finite and within their bounds (a non-finite run never passes)."""
        figures = (self.max_y_error, self.y_bound, self.max_u_error, self.u_bound)
        if not all(math.isfinite(value) for value in figures):
            return False
        return self.max_y_error <= self.y_bound and self.max_u_error <= self.u_bound

    def as_dict(self) -> dict[str, object]:
        """The figures as plain data; non-finite numbers become None (JSON null)."""

        def plain(value: float) -> float | None:
            return value if math.isfinite(value) else None

        return {
            "name": self.name,
            "real": self.real,
            "steps": self.steps,
            "max_abs_y_error": plain(self.max_y_error),
            "y_bound": plain(self.y_bound),
            "max_abs_u_error": plain(self.max_u_error),
            "u_bound": plain(self.u_bound),
            "min_abs_b_tau": plain(self.min_abs_b),
            "max_abs_u": plain(self.max_abs_u),
            "passed": self.passed,
        }


def verify_run(spec: Spec, result: LoopResult) -> Verification:
    """Judge a closed-loop run by Theorem 2 and by the reference controller."""
    bound = tolerance(spec.codegen.real)
    max_u = _max_abs(result.u)
    return Verification(
        name=spec.name,
        real=spec.codegen.real,
        steps=len(result.y),
        max_y_error=_max_abs(result.y - result.y_design),
        y_bound=bound * max(1.0, _max_abs(result.r)),
        max_u_error=_max_abs(result.u - result.u_reference),
        u_bound=bound * max(1.0, max_u),
        min_abs_b=_min_abs_finite(result.b_tau),
        max_abs_u=max_u,
    )
