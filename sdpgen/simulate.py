"""The simulate stage: plants, the reference controller, closed loops, verification.

Nothing here uses the generated C's SymPy path: the model plant and the
reference controller evaluate the model file's expression trees directly
(:func:`sdpgen.expr.compile_numeric`), and the reference controller solves
Sigma_k v_k = beta_k numerically at every sample (the paper's "online" way),
then applies the same incremental law. A closed loop through the C is
therefore checked against independent code, and against Theorem 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Protocol, Sequence, TextIO

import numpy as np

from .codegen import STATUS_FLAGS
from .controller import ControllerBase
from .design import characteristic_polynomial, sigma_system
from . import expr as ex
from .expr import compile_numeric, signals_in
from .spec import Spec
from .writer import write_csv

__all__ = [
    "reference_signal",
    "profile_value",
    "design_response",
    "PlantProtocol",
    "Plant",
    "PastValues",
    "ReferenceController",
    "reference_controller",
    "Trace",
    "closed_loop",
    "sdp_series",
    "Verification",
    "tolerance",
    "verify_trace",
    "perturbed_closed_loops",
    "diverged_runs",
]


def reference_signal(pairs: Sequence[tuple[int, float]], steps: int) -> np.ndarray:
    """Piecewise-constant r_0 .. r_{steps-1} from (sample, value) pairs starting at sample 0."""
    return np.array([profile_value(pairs, k) for k in range(steps)])


def _as_reference(reference: Any, steps: int | None, default_steps: int) -> np.ndarray:
    """A model file's [sample, value] pairs, or an array of r_k, as an array of ``steps`` values."""
    values = np.asarray(reference, dtype=float)
    if values.ndim == 2 and values.shape[1] == 2:
        samples = values[:, 0]
        if samples[0] != 0 or np.any(np.diff(samples) <= 0) or np.any(samples != np.round(samples)):
            raise ValueError("reference pairs: samples must be integers, start at 0 and strictly increase")
        pairs = [(int(sample), float(value)) for sample, value in values]
        return reference_signal(pairs, default_steps if steps is None else steps)
    if values.ndim == 1:
        count = len(values) if steps is None else steps
        if len(values) < count:
            raise ValueError(f"reference array has {len(values)} values, fewer than steps = {count}")
        return values[:count].copy()
    raise ValueError(f"reference must be [sample, value] pairs or a 1-D array, got shape {values.shape}")


def profile_value(profile: Any, k: int) -> float:
    """Value at sample k of [sample, value] pairs (piecewise constant) or of an array (last value held)."""
    values = np.asarray(profile, dtype=float)
    if values.ndim == 2:
        current = 0.0
        for sample, value in values:
            if sample <= k:
                current = float(value)
        return current
    return float(values[min(k, len(values) - 1)])


def _signal_profiles(model: Spec, signals: dict[str, Any] | None) -> dict[str, Any]:
    profiles = dict(model.simulation.signals) if signals is None else dict(signals)
    if set(profiles) != set(model.model.signals):
        raise ValueError(f"signals must be exactly {', '.join(model.model.signals) or 'none'}, got {', '.join(profiles) or 'none'}")
    return profiles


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
        if index < 0:
            return 0.0
        return self.values[name][index]


def sdp_series(
    model: Spec, y: Sequence[float], u: Sequence[float], shift: int = 0, signals: dict[str, Sequence[float]] | None = None
) -> np.ndarray:
    """Every SDP of ``model`` along a recorded run, evaluated at chi_{k+shift}.

    Returns an array of shape (len(y), n + 1): a_1 .. a_n, then b. Signals
    before sample 0 are zero; a value that would need a signal after the
    record is NaN.
    """
    functions = [compile_numeric(tree) for tree in model.model.a + (model.model.b,)]
    y_values, u_values = list(map(float, y)), list(map(float, u))
    series = {"y": y_values, "u": u_values}
    for name, values in (signals or {}).items():
        series[name] = list(map(float, values))
    result = np.empty((len(y_values), len(functions)))
    for k in range(len(y_values)):

        def lookup(name: str, lag: int) -> float:
            index = k + shift - lag
            if index < 0:
                return 0.0
            return series[name][index] if index < len(series[name]) else math.nan

        result[k] = [f(lookup) for f in functions]
    return result


# ---------------------------------------------------------------- plants


class PlantProtocol(Protocol):
    """What :func:`closed_loop` needs of a plant; called reset, then measure/apply each sample."""

    def reset(self) -> None: ...

    def measure(self, k: int) -> float: ...

    def apply(self, k: int, u: float) -> None: ...


class PastValues:
    """Past samples of one signal, most recent first: ``past[j]`` is x_{k-1-j}.

    Indexing before the start of the run gives 0.0 (zero history). ``len``
    is the number of samples recorded so far. Slices give numpy arrays.
    """

    def __init__(self, values: list[float]):
        self._values = values

    def __len__(self) -> int:
        return len(self._values)

    def __getitem__(self, index: int | slice) -> Any:
        if isinstance(index, slice):
            stop = len(self._values) if index.stop is None else index.stop
            return np.array([self[j] for j in range(index.start or 0, stop, index.step or 1)])
        if index < 0:
            raise IndexError(f"past values are indexed 0 (most recent) upwards, got {index}")
        position = len(self._values) - 1 - index
        return self._values[position] if position >= 0 else 0.0

    def __repr__(self) -> str:
        return f"PastValues({list(reversed(self._values))!r})"


class Plant:
    """Ready-made plants for :func:`closed_loop`.

    Any object with ``reset()``, ``measure(k) -> y_k`` and ``apply(k, u_k)``
    is a plant; these are two common ones.
    """

    def reset(self) -> None:
        """Zero history."""
        raise NotImplementedError

    def measure(self, k: int) -> float:
        """y_k (called once per sample, before :meth:`apply`)."""
        raise NotImplementedError

    def apply(self, k: int, u: float) -> None:
        """Record u_k as applied."""
        raise NotImplementedError

    @staticmethod
    def from_model(model: Spec, signals: dict[str, Any] | None = None) -> "ModelPlant":
        """The model file's plant: its ``[plant]`` section if it has one, else its SDP model
        (zero mismatch). Measured signals follow ``signals`` (name -> [sample, value]
        pairs or array), by default the file's ``[simulation] signals``."""
        return ModelPlant(model, signals)

    @staticmethod
    def from_function(function: Callable[[int, PastValues, PastValues], float]) -> "FunctionPlant":
        """A plant from ``f(k, y_past, u_past) -> y_k``.

        ``y_past[j]`` is y_{k-1-j} and ``u_past[j]`` is u_{k-1-j} (most recent
        first, 0.0 before the start); see :class:`PastValues`.
        """
        return FunctionPlant(function)


class ModelPlant(Plant):
    """An SDP model as a plant: y_k = -sum a_m{chi_k} y_{k-m} + b{chi_k} u_{k-tau}."""

    def __init__(self, model: Spec, signals: dict[str, Any] | None = None):
        self.model = model
        self.section = model.plant or model.model
        self._a = [compile_numeric(tree) for tree in self.section.a]
        self._b = compile_numeric(self.section.b)
        self._profiles = _signal_profiles(model, signals)
        self.reset()

    def reset(self) -> None:
        self._history = _History()

    def measure(self, k: int) -> float:
        history = self._history
        if k != len(history.values["y"]):
            raise ValueError(f"measure({k}) out of order: expected sample {len(history.values['y'])}")

        def lookup(name: str, lag: int) -> float:
            if name in ("y", "u"):
                return history.at(name, k - lag)
            return profile_value(self._profiles[name], k - lag) if k - lag >= 0 else 0.0

        y = -sum(f(lookup) * history.at("y", k - m) for m, f in enumerate(self._a, start=1))
        y += self._b(lookup) * history.at("u", k - self.section.delay)
        history.values["y"].append(y)
        return y

    def apply(self, k: int, u: float) -> None:
        self._history.values["u"].append(float(u))


class FunctionPlant(Plant):
    """A plant given by ``f(k, y_past, u_past) -> y_k``."""

    def __init__(self, function: Callable[[int, PastValues, PastValues], float]):
        self.function = function
        self.reset()

    def reset(self) -> None:
        self._y: list[float] = []
        self._u: list[float] = []

    def measure(self, k: int) -> float:
        y = float(self.function(k, PastValues(self._y), PastValues(self._u)))
        self._y.append(y)
        return y

    def apply(self, k: int, u: float) -> None:
        self._u.append(float(u))


# ---------------------------------------------------------------- the reference controller


# Status bits, the same as the generated C's NAME_STATUS_* (one definition, in codegen).
_FLAGS = {name: value for name, value, _ in STATUS_FLAGS}
STATUS_U_LIMIT = _FLAGS["U_LIMIT"]
STATUS_RATE_LIMIT = _FLAGS["RATE_LIMIT"]
STATUS_GAINS_HELD = _FLAGS["GAINS_HELD"]
STATUS_INPUT_FAULT = _FLAGS["INPUT_FAULT"]
STATUS_NUMERIC_FAULT = _FLAGS["NUMERIC_FAULT"]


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

    def __init__(self, model: Spec):
        self.model = model
        self.n = model.model.n
        self.delay = model.model.delay
        self.options = model.codegen
        self.mode = model.design.future_outputs
        self.d = characteristic_polynomial(model.design.poles)
        trees = model.model.a + (model.model.b,)
        self._sdps = [compile_numeric(tree) for tree in trees]
        # highest shift each SDP can be evaluated at from measurements alone
        self._shift = [min([self.delay] + [sig.lag for sig in signals_in(tree) if sig.name == "y"]) for tree in trees]
        self._horizon = max([self.delay - f for f in self._shift] + [0])
        self.reset()

    # ---- state

    def reset(self) -> None:
        self._settle(0.0, 0.0, tuple(0.0 for _ in self.signals))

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
        return f"<sdpgen reference controller {self.model.name} from {self.model.source}>"


def reference_controller(model: Spec) -> ReferenceController:
    """The pure-Python twin of ``sdpgen.build(model)``, with the same interface."""
    return ReferenceController(model)


# ---------------------------------------------------------------- closed loops


@dataclass(frozen=True)
class Trace:
    """A closed-loop run; arrays indexed by sample k."""

    model: Spec  # the controller's model file
    k: np.ndarray  # 0 .. steps-1
    r: np.ndarray  # command r_k
    y: np.ndarray  # measured output y_k
    u: np.ndarray  # applied input u_k
    y_design: np.ndarray  # D(1)/D(z^-1) r_{k-tau}: what Theorem 2 says y should be
    sdp_names: tuple[str, ...]  # "a1" .. "an", "b"
    sdp_values: np.ndarray  # (steps, n + 1): each SDP at chi_k, from the controller's model
    signals: dict[str, np.ndarray] = field(default_factory=dict)  # measured signals by name

    def sdp(self, name: str) -> np.ndarray:
        """The values of one SDP (``"a1"`` .. ``"b"``) over the run."""
        return self.sdp_values[:, self.sdp_names.index(name)]

    def columns(self) -> tuple[list[str], np.ndarray]:
        """Column names and a (steps, columns) array: k, r, y, y_design, u and every SDP."""
        names = ["k", "r", "y", "y_design", "u", *self.signals, *self.sdp_names]
        data = np.column_stack([self.k, self.r, self.y, self.y_design, self.u, *self.signals.values(), self.sdp_values])
        return names, data

    def to_csv(self, path: str | Path) -> Path:
        """Write the trace as CSV: a header row, then one row per sample."""
        names, data = self.columns()
        return write_csv(path, names, data)


def closed_loop(
    controller: ControllerBase,
    plant: PlantProtocol,
    reference: Any = None,
    steps: int | None = None,
    signals: dict[str, Any] | None = None,
) -> Trace:
    """Run ``controller`` against ``plant`` in closed loop.

    Each sample k: ``y = plant.measure(k)``, ``u = controller.step(y, r_k)``,
    ``plant.apply(k, u)``. Both are reset first.

    Parameters
    ----------
    controller : Controller or ReferenceController
        Anything with ``step``, ``reset`` and ``model``.
    plant : object
        Anything with ``reset()``, ``measure(k)`` and ``apply(k, u)``; see :class:`Plant`.
    reference : sequence, optional
        The model file's [sample, value] pairs, or an array of r_k. Default:
        the model file's ``[simulation] reference``.
    steps : int, optional
        Number of samples. Default: the model file's ``[simulation] steps``
        (or the length of a reference array).
    signals : dict, optional
        The declared measured signals, name -> [sample, value] pairs or array,
        passed to the controller each sample. Default: the model file's
        ``[simulation] signals``. (A plant made by :meth:`Plant.from_model`
        follows its own profiles, the same by default.)

    Returns
    -------
    Trace
    """
    model = controller.model
    if reference is None:
        reference = model.simulation.reference
    r = _as_reference(reference, steps, model.simulation.steps)
    count = len(r)
    profiles = _signal_profiles(model, signals)
    measured = {name: np.array([profile_value(profiles[name], k) for k in range(count)]) for name in model.model.signals}
    columns = [measured[name] for name in model.model.signals]
    controller.reset()
    plant.reset()
    y = np.zeros(count)
    u = np.zeros(count)
    for k in range(count):
        y[k] = plant.measure(k)
        u[k] = controller.step(y[k], r[k], *(column[k] for column in columns))
        plant.apply(k, u[k])
    d = characteristic_polynomial(model.design.poles)
    return Trace(
        model=model,
        k=np.arange(count),
        r=r,
        y=y,
        u=u,
        y_design=design_response(d, model.model.delay, r),
        sdp_names=tuple(f"a{m}" for m in range(1, model.model.n + 1)) + ("b",),
        sdp_values=sdp_series(model, y, u, signals=measured),
        signals=measured,
    )


# ---------------------------------------------------------------- perturbed plants, batched

_VECTOR_FUNCTIONS: dict[str, Callable[..., Any]] = {
    "sin": np.sin, "cos": np.cos, "tan": np.tan, "asin": np.arcsin, "acos": np.arccos, "atan": np.arctan,
    "atan2": np.arctan2, "sinh": np.sinh, "cosh": np.cosh, "tanh": np.tanh, "exp": np.exp, "log": np.log,
    "sqrt": np.sqrt, "abs": np.abs, "min": lambda *v: np.fmin.reduce(np.broadcast_arrays(*v)),
    "max": lambda *v: np.fmax.reduce(np.broadcast_arrays(*v)),
}


def _vector_numeric(tree: ex.Expr, factor: Callable[[], np.ndarray]) -> Callable[[Callable[[str, int], np.ndarray]], np.ndarray]:
    """Compile ``tree`` to a function over arrays of runs, each coefficient scaled by ``factor()``.

    ``factor`` is called once per perturbable coefficient (and table value),
    in traversal order, and returns that coefficient's per-run factor.
    """

    def build(node: ex.Expr, exponent: bool = False):
        if isinstance(node, ex.Number):
            value = node.value * (factor() if not node.integer and not exponent else 1.0)
            return lambda lookup: value
        if isinstance(node, ex.NamedConstant):
            return lambda lookup: math.pi
        if isinstance(node, ex.Signal):
            name, lag = node.name, node.lag
            return lambda lookup: lookup(name, lag)
        if isinstance(node, ex.Unary):
            operand = build(node.operand, exponent)
            return (lambda lookup: -operand(lookup)) if node.op == "-" else operand
        if isinstance(node, ex.Binary):
            left = build(node.left, exponent)
            right = build(node.right, exponent or node.op == "**")
            operation = {"+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide, "**": np.power}[node.op]
            return lambda lookup: operation(left(lookup), right(lookup))
        if isinstance(node, ex.Call):
            function = _VECTOR_FUNCTIONS[node.func]
            args = [build(arg, exponent) for arg in node.args]
            return lambda lookup: function(*(arg(lookup) for arg in args))
        if isinstance(node, ex.Table):
            arg = build(node.arg, exponent)
            x = np.asarray(node.x)
            values = np.stack([value * factor() for value in node.v], axis=-1)  # (runs, points)

            def lookup_table(lookup):
                a = np.asarray(arg(lookup), dtype=float)
                clipped = np.clip(a, x[0], x[-1])
                index = np.clip(np.searchsorted(x, clipped, side="right") - 1, 0, len(x) - 2)
                fraction = (clipped - x[index]) / (x[index + 1] - x[index])
                rows = np.arange(values.shape[0])
                result = values[rows, index] + fraction * (values[rows, index + 1] - values[rows, index])
                return np.where(np.isnan(a), np.nan, result)

            return lookup_table
        raise TypeError(f"not an expression node: {node!r}")

    return build(tree)


def perturbed_closed_loops(
    model: Spec,
    controllers: Sequence[ControllerBase],
    spread: float,
    noise: float = 0.0,
    seed: int = 0,
    progress: TextIO | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """One closed loop per controller, each against its own perturbed plant, batched.

    Each run scales every floating-point coefficient of the plant's a and b
    (and every table value) by an independent factor uniform in
    [1 - spread, 1 + spread], and adds Gaussian measurement noise of standard
    deviation ``noise``; the model file's run is followed. The plant is
    simulated for all runs at once (numpy). The same seed gives the same
    result. Returns y and u, each of shape (runs, steps).
    """
    runs = len(controllers)
    rng = np.random.default_rng(seed)
    section = model.plant or model.model
    steps = model.simulation.steps
    r = reference_signal(model.simulation.reference, steps)
    signals = {name: reference_signal(profile, steps) for name, profile in model.simulation.signals}

    def factor() -> np.ndarray:
        return 1.0 + spread * rng.uniform(-1.0, 1.0, runs)

    a_functions = [_vector_numeric(tree, factor) for tree in section.a]
    b_function = _vector_numeric(section.b, factor)
    noise_samples = rng.normal(0.0, noise, (runs, steps)) if noise > 0 else np.zeros((runs, steps))
    for controller in controllers:
        controller.reset()
    y = np.zeros((runs, steps))
    u = np.zeros((runs, steps))
    ticks = max(1, steps // 20)
    for k in range(steps):

        def lookup(name: str, lag: int, k: int = k) -> np.ndarray:
            index = k - lag
            if index < 0:
                return np.zeros(runs)
            if name == "y":
                return y[:, index]
            if name == "u":
                return u[:, index]
            return np.full(runs, signals[name][index])

        with np.errstate(all="ignore"):
            y_k = -sum(f(lookup) * lookup("y", m) for m, f in enumerate(a_functions, start=1))
            y_k = y_k + b_function(lookup) * lookup("u", section.delay)
        y[:, k] = y_k
        measured = y_k + noise_samples[:, k]
        extra = [signals[name][k] for name in model.model.signals]
        for run, controller in enumerate(controllers):
            u[run, k] = controller.step(measured[run], r[k], *extra)
        if progress is not None and (k % ticks == 0 or k == steps - 1):
            done = (k + 1) / steps
            progress.write(f"\rmontecarlo {runs} runs [{'#' * int(30 * done):<30}] {100 * done:5.1f}%")
            progress.flush()
    if progress is not None:
        progress.write("\n")
    return y, u


def diverged_runs(model: Spec, y: np.ndarray) -> np.ndarray:
    """Which runs (rows of ``y``) diverged: not finite, or more than 10 max(1, max|r|) from the design response."""
    steps = y.shape[1]
    r = reference_signal(model.simulation.reference, steps)
    y_design = design_response(characteristic_polynomial(model.design.poles), model.model.delay, r)
    scale = max(1.0, float(np.max(np.abs(r))))
    with np.errstate(all="ignore"):
        return ~np.all(np.isfinite(y), axis=1) | (np.nanmax(np.abs(y - y_design[None, :]), axis=1) > 10.0 * scale)


# ---------------------------------------------------------------- verification


def tolerance(real: str) -> float:
    """Relative bound of verification: 1e-9 for double, 1e-4 for float (fixed point: ``[codegen.fixed] tolerance``)."""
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
    min_abs_b: float  # min |b_tau{chi_{k+tau}}| the controller divided by
    max_abs_u: float
    theorem2: bool = True  # False when a [plant] differs from the model: y_d is then only a reference
    min_headroom_bits: float | None = None  # fixed point: smallest log2(format limit / largest |value|) over the run
    tightest: str = ""  # fixed point: the variable with that headroom
    saturated: bool = False  # fixed point: some value saturated in the run (the run then fails)
    r_scale: float = 1.0  # max(1, max|r|), the scale of the y bound

    @property
    def relative_y_error(self) -> float:
        """max |y - y_d| / max(1, max|r|)."""
        return self.max_y_error / self.r_scale

    @property
    def passed(self) -> bool:
        """The errors finite and within their bounds (a non-finite run never passes).

        With a mismatched ``[plant]`` Theorem 2 does not apply: only the C
        against the reference controller is judged, the deviation from the
        design is reported."""
        figures = (self.max_y_error, self.max_u_error, self.u_bound)
        if not all(math.isfinite(value) for value in figures):
            return False
        if self.max_u_error > self.u_bound or self.saturated:
            return False
        return not self.theorem2 or self.max_y_error <= self.y_bound

    def as_dict(self) -> dict[str, object]:
        """The figures as plain data; non-finite numbers become None (JSON null)."""

        def plain(value: float) -> float | None:
            return value if math.isfinite(value) else None

        return {
            "name": self.name,
            "real": self.real,
            "steps": self.steps,
            "max_abs_y_error": plain(self.max_y_error),
            "relative_y_error": plain(self.relative_y_error),
            "y_bound": plain(self.y_bound),
            "max_abs_u_error": plain(self.max_u_error),
            "u_bound": plain(self.u_bound),
            "min_abs_b_tau": plain(self.min_abs_b),
            "max_abs_u": plain(self.max_abs_u),
            "theorem2": self.theorem2,
            "min_headroom_bits": None if self.min_headroom_bits is None else plain(self.min_headroom_bits),
            "saturated": self.saturated,
            "passed": self.passed,
        }


def verify_trace(trace: Trace, u_reference: np.ndarray) -> Verification:
    """Judge a closed-loop run by Theorem 2 and by the reference controller's u on the same history."""
    model = trace.model
    bound = model.codegen.fixed.tolerance if model.codegen.real == "fixed" else tolerance(model.codegen.real)
    max_u = _max_abs(trace.u)
    b_tau = sdp_series(model, trace.y, trace.u, shift=model.model.delay, signals=trace.signals)[:, -1]
    return Verification(
        name=model.name,
        real=model.codegen.real,
        steps=len(trace.y),
        max_y_error=_max_abs(trace.y - trace.y_design),
        y_bound=bound * max(1.0, _max_abs(trace.r)),
        r_scale=max(1.0, _max_abs(trace.r)),
        max_u_error=_max_abs(trace.u - u_reference),
        u_bound=bound * max(1.0, max_u),
        min_abs_b=_min_abs_finite(b_tau),
        max_abs_u=max_u,
        theorem2=model.plant is None,
    )
