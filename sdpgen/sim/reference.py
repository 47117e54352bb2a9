"""The reference controller: the generated controller's pure-Python twin, from independent code.

It does not use the generated C's SymPy path: it evaluates the model file's
expression trees directly (:func:`sdpgen.expr.compile_numeric`) and solves
Sigma_k v_k = beta_k numerically at every sample (the paper's "online" way),
then applies the same incremental law. A closed loop through the C is
therefore checked against independent code. Only the status flag values come
from :mod:`sdpgen.contract`.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from ..contract import GAINS_HELD as STATUS_GAINS_HELD
from ..contract import INPUT_FAULT as STATUS_INPUT_FAULT
from ..contract import NUMERIC_FAULT as STATUS_NUMERIC_FAULT
from ..contract import RATE_LIMIT as STATUS_RATE_LIMIT
from ..contract import U_LIMIT as STATUS_U_LIMIT
from ..design.assignment import characteristic_polynomial, sigma_system
from ..expr import compile_numeric, signals_in
from ..spec import Spec
from ..contract import ControllerBase

__all__ = ["ReferenceController", "reference_controller"]


def _finite(*values: float) -> bool:
    return all(math.isfinite(value) for value in values)


class ReferenceController(ControllerBase):
    """Pure-Python twin of the generated controller, from independent code.

    Each sample it evaluates the SDPs from the model file's expression trees
    (each at its highest measured shift; older shifts are the values of
    earlier samples, as in the C; shifts that need outputs not measured yet
    from its own predictions), solves Sigma_k v_k = beta_k with
    :func:`numpy.linalg.solve`, and applies the incremental law with the
    previous sample's fbar, b*gbar and divisor. Input limits, held gains,
    fault handling and status flags follow the generated C. Same interface as
    :class:`sdpgen.Controller`.
    """

    def __init__(self, spec: Spec):
        self.spec = spec
        self.n = spec.model.n
        self.delay = spec.model.delay
        self.options = spec.codegen
        self.mode = spec.design.future_outputs
        self.d = characteristic_polynomial(spec.design.poles)
        trees = spec.model.a + (spec.model.b,)
        self._sdps = [compile_numeric(tree) for tree in trees]
        # highest shift each SDP can be evaluated at from measurements alone
        self._shift = [min([self.delay] + [sig.lag for sig in signals_in(tree) if sig.name == "y"]) for tree in trees]
        self._horizon = max([self.delay - f for f in self._shift] + [0])
        self.reset()

    # ---- state

    def reset(self) -> None:
        """``NAME_init``: the state after an infinite run at the model file's operating point (else zero history)."""
        y0, u0, signals = self.spec.start
        self._settle(y0, u0, signals)

    def init_at(self, y0: float, u0: float, *signals: float) -> None:
        """The state after an infinite run at y = y0, u = u0, r = y0 (bumpless start)."""
        self._check_signals(signals)
        values = (float(y0), float(u0)) + tuple(map(float, signals))
        if not _finite(*values):
            self.reset()
            self._status = STATUS_INPUT_FAULT
        elif not self._settle(values[0], values[1], values[2:]):
            self.reset()
            self._status = STATUS_NUMERIC_FAULT

    @property
    def status(self) -> int:
        """Status flags of the last step, as ``NAME_status`` returns them."""
        return self._status

    def _settle(self, y0: float, u0: float, signals: tuple[float, ...]) -> bool:
        self._series: dict[str, list[float]] = {name: [] for name in ("y", "u") + self.signals}
        self._before = {"y": y0, "u": u0, **dict(zip(self.signals, signals))}
        self._sdp_history: list[list[float]] = [[] for _ in self._sdps]
        self._sdp_before = [0.0 for _ in self._sdps]
        self._design: list[float] = []  # y_d[t] for t = tau-1, tau, ... ("design" mode)
        self._design_before = y0
        self._r = y0
        fresh, _ = self._sample(y0, signals)  # first pass: the SDPs at the constant state
        self._sdp_before = fresh
        _, gains = self._sample(y0, signals)  # second pass: the gains there
        self._previous = gains
        self._status = 0
        return _finite(*fresh, *gains[0], *gains[1], gains[2])

    def _past(self, name: str, lag: int) -> float:
        """x[k-lag] before sample k is recorded."""
        series = self._series[name]
        index = len(series) - lag
        return series[index] if index >= 0 else self._before[name]

    def _stored_sdp(self, index: int, samples_ago: int) -> float:
        history = self._sdp_history[index]
        return history[-samples_ago] if samples_ago <= len(history) else self._sdp_before[index]

    def _design_value(self, t: int) -> float:
        offset = t - (self.delay - 1)
        return self._design[offset] if 0 <= offset < len(self._design) else self._design_before

    # ---- one sample

    def _solve(self, sdp_at: Callable[[int, int], float]) -> tuple[np.ndarray, np.ndarray, float]:
        """fbar, b(tau-i) gbar_i and b(tau) from SDP values ``sdp_at(index, shift)``."""
        n, tau = self.n, self.delay
        sigma, beta = sigma_system(
            n, tau, lambda m, s: sdp_at(m - 1, s), lambda s: sdp_at(n, s), self.d, zeros=lambda r, c: np.zeros((r, c))
        )
        # A diverged run gives NaN, as the C does; it must not warn or raise.
        with np.errstate(all="ignore"):
            try:
                v = np.linalg.solve(sigma, beta[:, 0])
            except (np.linalg.LinAlgError, ValueError):
                v = np.full(n + tau, np.nan)
            b_tau = sdp_at(n, tau)
            fbar = b_tau * v[:n]
            bg = np.array([sdp_at(n, tau - i) * v[n + i - 1] for i in range(1, tau)])
        return fbar, bg, b_tau

    def _condition(self, y: float, r: float, signals: tuple[float, ...]) -> tuple[float, float, tuple[float, ...], int]:
        status = 0
        conditioned = []
        for name, value in zip(self.signals, signals):
            if not math.isfinite(value):
                value = self._past(name, 1)
                status |= STATUS_INPUT_FAULT
            conditioned.append(value)
        if not math.isfinite(y):
            # one-step prediction from the stored history: the SDPs at shift 0
            with np.errstate(all="ignore"):
                predicted = -sum(self._stored_sdp(m - 1, self._shift[m - 1]) * self._past("y", m) for m in range(1, self.n + 1))
                predicted += self._stored_sdp(self.n, self._shift[self.n]) * self._past("u", self.delay)
            y = predicted if math.isfinite(predicted) else self._past("y", 1)
            status |= STATUS_INPUT_FAULT
        if not math.isfinite(r):
            r = self._r
            status |= STATUS_INPUT_FAULT
        return y, r, tuple(conditioned), status

    def _sample(self, y: float, signals: tuple[float, ...]):
        """Fresh SDPs (at their measured shift), predictions, and this sample's gains."""
        tau, n = self.delay, self.n
        predicted: dict[int, float] = {}  # yhat_{k+j}

        def value_of(name: str, lag: int) -> float:
            # x[k-lag] for the sample being computed; y ahead of k comes from predictions
            if lag <= 0:
                if name == "y":
                    return y if lag == 0 else predicted[-lag]
                return dict(zip(self.signals, signals))[name]
            return self._past(name, lag)

        fresh = [f(lambda name, lag, s=shift_: value_of(name, lag - s)) for f, shift_ in zip(self._sdps, self._shift)]
        computed: dict[tuple[int, int], float] = {}

        def sdp_at(index: int, s: int) -> float:
            shift_ = self._shift[index]
            if s == shift_:
                return fresh[index]
            if s < shift_:
                return self._stored_sdp(index, shift_ - s)
            return computed[(index, s)]

        design_new = math.nan
        with np.errstate(all="ignore"):
            if self._horizon and self.mode == "design":
                k_plus = len(self._series["y"]) + tau - 1  # the time of the new design value
                design_new = -sum(c * self._design_value(k_plus - i) for i, c in enumerate(self.d, start=1))
                design_new += (1.0 + sum(self.d)) * self._r
                for j in range(1, self._horizon + 1):
                    predicted[j] = design_new if j == tau - 1 else self._design_value(len(self._series["y"]) + j)
            for s in range(1, tau + 1):
                for index, f in enumerate(self._sdps):
                    if self._shift[index] < s:
                        computed[(index, s)] = f(lambda name, lag, s=s: value_of(name, lag - s))
                if self.mode == "model" and s <= self._horizon:
                    past = lambda i: y if i == 0 else (predicted[i] if i > 0 else self._past("y", -i))  # noqa: E731
                    estimate = -sum(sdp_at(m - 1, s) * past(s - m) for m in range(1, n + 1))
                    predicted[s] = estimate + sdp_at(n, s) * self._past("u", tau - s)
        self._design_new = design_new
        return fresh, self._solve(sdp_at)

    def _hold(self, gains: tuple[np.ndarray, np.ndarray, float]) -> tuple[tuple[np.ndarray, np.ndarray, float], int]:
        if abs(gains[2]) >= self.options.b_min:
            return gains, 0
        return self._previous, STATUS_GAINS_HELD

    def _commit(self, fresh, gains, y: float, r: float, u: float, signals: tuple[float, ...]) -> int:
        status = 0
        for index, value in enumerate(fresh):
            if math.isfinite(value):
                self._sdp_history[index].append(value)
            else:
                self._sdp_history[index].append(self._stored_sdp(index, 1))
                status |= STATUS_NUMERIC_FAULT
        if _finite(*gains[0], *gains[1], gains[2]):
            self._previous = gains
        else:
            status |= STATUS_NUMERIC_FAULT
        if self._horizon and self.mode == "design":
            self._design.append(self._design_new)
        for name, value in zip(self.signals, signals):
            self._series[name].append(value)
        self._series["y"].append(y)
        self._series["u"].append(u)
        self._r = r
        return status

    def _step(self, y: float, r: float, signals: tuple[float, ...]) -> float:
        n, tau = self.n, self.delay
        y, r, signals, status = self._condition(y, r, signals)
        fresh, gains = self._sample(y, signals)
        gains, held = self._hold(gains)
        status |= held
        fbar, bg, divisor = gains
        previous_fbar, previous_bg, previous_divisor = self._previous

        def y_at(lag: int) -> float:
            return y if lag == 0 else self._past("y", lag)

        u_at = lambda lag: self._past("u", lag)  # noqa: E731
        with np.errstate(all="ignore"):
            numerator = previous_divisor * u_at(1)
            numerator -= sum(fbar[i] * y_at(i) - previous_fbar[i] * y_at(i + 1) for i in range(n))
            numerator -= sum(bg[i - 1] * u_at(i) - previous_bg[i - 1] * u_at(i + 1) for i in range(1, tau))
            numerator += (1.0 + sum(self.d)) * (r - y)
            u = float(np.float64(numerator) / np.float64(divisor))
        if not math.isfinite(u):
            u = u_at(1)
            status |= STATUS_NUMERIC_FAULT
        options = self.options
        if options.du_max is not None:
            if u > u_at(1) + options.du_max:
                u, status = u_at(1) + options.du_max, status | STATUS_RATE_LIMIT
            if u < u_at(1) - options.du_max:
                u, status = u_at(1) - options.du_max, status | STATUS_RATE_LIMIT
        if options.u_max is not None and u > options.u_max:
            u, status = options.u_max, status | STATUS_U_LIMIT
        if options.u_min is not None and u < options.u_min:
            u, status = options.u_min, status | STATUS_U_LIMIT
        status |= self._commit(fresh, gains, y, r, u, signals)
        self._status = status
        return u

    def track(self, y: float, r: float, u_applied: float, *signals: float) -> None:
        """One sample in manual mode: record ``u_applied`` instead of computing an input."""
        self._check_signals(signals)
        y, r, conditioned, status = self._condition(float(y), float(r), tuple(map(float, signals)))
        fresh, gains = self._sample(y, conditioned)
        gains, held = self._hold(gains)
        status |= held
        u_applied = float(u_applied)
        if not math.isfinite(u_applied):
            u_applied = self._past("u", 1)
            status |= STATUS_INPUT_FAULT
        status |= self._commit(fresh, gains, y, r, u_applied, conditioned)
        self._status = status

    def _overwrite_input(self, u_applied: float) -> None:
        self._series["u"][-1] = u_applied

    def __repr__(self) -> str:
        return f"<sdpgen reference controller {self.spec.name} from {self.spec.source}>"


def reference_controller(model: Spec) -> ReferenceController:
    """The pure-Python twin of ``sdpgen.build(model)``, with the same interface."""
    return ReferenceController(model)
