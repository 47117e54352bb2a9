"""The firmware contract: what one controller step does, in which order, and what it reports.

Every implementation of a controller reads this module: the generated C
(floating point and fixed point), the bit-exact fixed-point twin, the scaling
run, the verification's tolerances, and :class:`ControllerBase`, the Python
face of the same contract that every controller offers (the compiled C, the
reference controller, the twin). The reference controller stays independent
code (it is the check) but takes its flag values from here. The verification's
tolerances and its one divergence rule (:func:`divergence`, judged relative to
the run) are here too, so that verify, Monte Carlo and the tests judge alike.

One step (``NAME_step``), in order:

1. **condition** — a non-finite y becomes the model's one-step prediction
   (the last y if that is not finite either), a non-finite r the last valid
   r, a non-finite measured signal its last valid value (INPUT_FAULT);
2. **gains** — the SDPs at chi[k+tau] and the algebraic pole assignment;
3. **hold** — where |b_tau| < b_min the previous sample's gains are applied
   instead (GAINS_HELD, section 3.1 of the paper);
4. **law** — the incremental control law (general eq. 18), one division by
   b_tau; a non-finite u returns the last applied u (NUMERIC_FAULT);
5. **limits** — the rate limit from the last applied u, then the magnitude
   limit, which wins (RATE_LIMIT, U_LIMIT);
6. **commit** — histories shift, this sample's gains become the previous
   ones; a non-finite value never enters the state (NUMERIC_FAULT).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Sequence

import math

import numpy as np

__all__ = [
    "STEP_ORDER", "StatusFlag", "ControllerBase", "STATUS_FLAGS", "FIXED_STATUS_FLAGS", "FLAG_VALUES",
    "U_LIMIT", "RATE_LIMIT", "GAINS_HELD", "INPUT_FAULT", "NUMERIC_FAULT", "SATURATED",
    "DOUBLE_TOLERANCE", "FLOAT_TOLERANCE", "FIXED_TOLERANCE", "SETTLING_FRACTION", "tolerance",
    "DIVERGENCE_FACTOR", "DIVERGENCE_GROWTH", "DIVERGENCE_WINDOWS", "DIVERGENCE_MIN_WINDOW", "RESOLUTION_ULPS",
    "Divergence", "divergence", "run_scale", "numeric_resolution",
]

#: The stages of one step, in the order every implementation runs them.
STEP_ORDER = ("condition", "gains", "hold", "law", "limits", "commit")


@dataclass(frozen=True)
class StatusFlag:
    """One bit of ``NAME_status()``."""

    name: str  # the macro's suffix: NAME_STATUS_<name>
    value: int  # its bit
    meaning: str  # what the last step did when it is set (the header's comment)


#: Status bits of every build, in the order of the contract (not sticky: each step sets them anew).
STATUS_FLAGS: tuple[StatusFlag, ...] = (
    StatusFlag("U_LIMIT", 1, "u was clamped to [u_min, u_max]"),
    StatusFlag("RATE_LIMIT", 2, "the change of u was limited to du_max"),
    StatusFlag("GAINS_HELD", 4, "|b_tau| < b_min: the previous sample's gains were applied"),
    StatusFlag("INPUT_FAULT", 8, "a non-finite y, r (or applied u) was replaced"),
    StatusFlag("NUMERIC_FAULT", 16, "a non-finite intermediate: the last u was returned or a value kept"),
)

#: The fixed-point build's flags: every build's, and SATURATED.
FIXED_STATUS_FLAGS: tuple[StatusFlag, ...] = STATUS_FLAGS + (
    StatusFlag("SATURATED", 32, "a value reached the limit of its Q format (or a table's range) and was saturated"),
)

#: Every flag's value by name.
FLAG_VALUES: dict[str, int] = {flag.name: flag.value for flag in FIXED_STATUS_FLAGS}

U_LIMIT = FLAG_VALUES["U_LIMIT"]
RATE_LIMIT = FLAG_VALUES["RATE_LIMIT"]
GAINS_HELD = FLAG_VALUES["GAINS_HELD"]
INPUT_FAULT = FLAG_VALUES["INPUT_FAULT"]
NUMERIC_FAULT = FLAG_VALUES["NUMERIC_FAULT"]
SATURATED = FLAG_VALUES["SATURATED"]

#: Relative bound of verification for a double build: max |y - y_d| <= bound * max(1, max|r|).
DOUBLE_TOLERANCE = 1e-9
#: The same for a float build.
FLOAT_TOLERANCE = 1e-4
#: The default of ``[codegen.fixed] tolerance`` for the fixed-point build.
FIXED_TOLERANCE = 1e-3
#: verify warns when the run ends before the design response to the last reference step
#: stays within this fraction of the step (2 %).
SETTLING_FRACTION = 0.02


def tolerance(real: str) -> float:
    """Relative bound of verification: 1e-9 for double, 1e-4 for float (fixed point: ``[codegen.fixed] tolerance``)."""
    return DOUBLE_TOLERANCE if real == "double" else FLOAT_TOLERANCE


# ---------------------------------------------------------------- divergence: one rule, judged relative to the run

#: The absolute test: |y - y_d| > DIVERGENCE_FACTOR * max(1, max|r|) is divergence. The relative test
#: uses the same factor on the run's own scale S (:func:`run_scale`).
DIVERGENCE_FACTOR = 10.0
#: The relative test's growth per window: the largest |y - y_d| of each window of the run's last half
#: is more than this many times the previous window's (so more than 1.5^3 = 3.4 times over the last half).
#: A stable loop's error, settling or stationary (round-off, quantisation, noise, a limit cycle), never
#: grows so in three windows running; an unstable mode does once its growth per N/8 samples exceeds it
#: (a pole of modulus 1.017 over 200 samples).
DIVERGENCE_GROWTH = 1.5
#: The number of windows the run's last half is split into for the growth test.
DIVERGENCE_WINDOWS = 4
#: The shortest window, in samples: a run shorter than 2 * DIVERGENCE_WINDOWS times this
#: (32 samples) is judged by the absolute test alone.
DIVERGENCE_MIN_WINDOW = 4
#: A reference whose excursion is within this many units in the last place of the run's magnitude
#: (or below the smallest normal number of the real type) gives the loop no usable excitation.
RESOLUTION_ULPS = 8


@dataclass(frozen=True)
class Divergence:
    """Where a run, or each run of a batch, diverged by :func:`divergence`, and why."""

    samples: np.ndarray  # bool, the shape of y: the samples counted as diverged
    measure: np.ndarray  # |y - y_d| per sample, +inf where y or u is not finite
    absolute_limit: float  # DIVERGENCE_FACTOR * max(1, max|r|)
    relative_limit: float  # DIVERGENCE_FACTOR * S, with S the run's scale (run_scale)
    growing: np.ndarray  # bool per run (the shape of y without its last axis): the growth test held

    @property
    def diverged(self) -> np.ndarray:
        """Per run (a numpy bool for a single run): whether any sample diverged."""
        return np.any(self.samples, axis=-1)

    def first(self) -> int | None:
        """A single run's first diverged sample; None when it did not diverge."""
        hits = np.flatnonzero(self.samples)
        return int(hits[0]) if len(hits) else None

    def by_growth(self) -> bool:
        """A single diverged run: whether the relative test caught it first (its first sample is not
        one of the absolute test's: non-finite, or beyond ``absolute_limit``)."""
        first = self.first()
        return first is not None and not self.measure[first] > self.absolute_limit

    def limit(self) -> float:
        """A single diverged run: the limit its first diverged sample crossed."""
        return self.relative_limit if self.by_growth() else self.absolute_limit


def _largest(values: np.ndarray) -> float:
    """max |values| over the finite ones (0 for none)."""
    finite = np.abs(values[np.isfinite(values)])
    return float(np.max(finite)) if finite.size else 0.0


def run_scale(r: np.ndarray, y_design: np.ndarray, start: float = 0.0, relative_tolerance: float = DOUBLE_TOLERANCE) -> float:
    """S, what the relative divergence test measures |y - y_d| against::

        S = max(X, relative_tolerance * M)
        X = max_k max(|r_k - y0|, |y_d,k - y0|)      (the run's commanded excursion)
        M = max(|y0|, max_k |r_k|, max_k |y_d,k|)    (its magnitude)

    with y0 the operating point's y (0 without one). X is how far the run asks y to move, the design
    response's overshoot included; the floor is the error the verification accepts as following the
    design at this magnitude (its relative tolerance), so round-off about a large y0 never counts."""
    r = np.asarray(r, dtype=float)
    y_design = np.asarray(y_design, dtype=float)
    with np.errstate(all="ignore"):
        excursion = max(_largest(r - start), _largest(y_design - start))
    magnitude = max(abs(start) if math.isfinite(start) else 0.0, _largest(r), _largest(y_design))
    return max(excursion, relative_tolerance * magnitude)


def numeric_resolution(real: str, magnitude: float) -> float:
    """The smallest change of y a run of this magnitude resolves: RESOLUTION_ULPS units in the last
    place of ``magnitude`` in the real type (double for fixed point: its plant is double), and at
    least the type's smallest normal number."""
    info = np.finfo(np.float32 if real == "float" else np.float64)
    return max(RESOLUTION_ULPS * float(info.eps) * abs(magnitude), float(info.tiny))


def _growing(measure: np.ndarray, relative_limit: float) -> np.ndarray:
    """The growth test of :func:`divergence` per run (the last axis is the samples)."""
    steps = measure.shape[-1]
    window = steps // (2 * DIVERGENCE_WINDOWS)
    if window < DIVERGENCE_MIN_WINDOW:
        return np.zeros(measure.shape[:-1], dtype=bool)
    last_half = steps - DIVERGENCE_WINDOWS * window
    peaks = [np.max(measure[..., last_half + j * window: last_half + (j + 1) * window], axis=-1) for j in range(DIVERGENCE_WINDOWS)]
    growing = (peaks[-1] > relative_limit) & (peaks[-1] > DIVERGENCE_GROWTH * np.max(measure[..., :last_half], axis=-1))
    for before, after in zip(peaks, peaks[1:]):
        growing &= after > DIVERGENCE_GROWTH * before
    return growing


def divergence(y: np.ndarray, u: np.ndarray | None, y_design: np.ndarray, r: np.ndarray, start: float = 0.0,
               relative_tolerance: float = DOUBLE_TOLERANCE) -> Divergence:
    """The one divergence rule: verify, ``verify --target``, Monte Carlo and :mod:`sdpgen.testing` apply it.

    With e_k = |y_k - y_d,k| (+inf where y_k or u_k is not finite) over a run of N samples, sample k
    counts as diverged when

    1. y_k or u_k is not finite; or
    2. e_k > DIVERGENCE_FACTOR * max(1, max|r|) (the absolute test: far gone at the reference's scale); or
    3. e_k > DIVERGENCE_FACTOR * S and the run's error grows geometrically to its end (the relative
       test, whatever the reference's size; S is :func:`run_scale`). The last half of the run is
       split into DIVERGENCE_WINDOWS windows of w = floor(N / (2 DIVERGENCE_WINDOWS)) samples (the test
       is off when w < DIVERGENCE_MIN_WINDOW); with m_1 .. m_4 the largest e_k of each and m_0 the
       largest before them, the error grows when m_{j+1} > DIVERGENCE_GROWTH * m_j (j = 1, 2, 3),
       m_4 > DIVERGENCE_GROWTH * m_0 and m_4 > DIVERGENCE_FACTOR * S.

    Scaling r, y0 and y by any c leaves the relative test's verdict unchanged: a loop whose
    |y - y_d| grows without bound fails with a reference of 1e-300 as with one of 1. Only an error
    that is both large against what the run commands and still growing by more than 3.4 over the last
    half, past everything before it, counts: a large transient that settles (a mismatched plant's,
    a perturbed plant that does not start at rest at the operating point, a clamped input or output,
    held gains, quantisation, a slow design) does not.

    Parameters
    ----------
    y, u : numpy.ndarray
        One run (steps,) or a batch (runs, steps); ``u`` may be None (then only y is tested finite).
    y_design, r : numpy.ndarray
        The design response and the reference, (steps,), shared by every run of a batch.
    start : float
        The operating point's y0 (0 without one).
    relative_tolerance : float
        The real type's relative verification tolerance (:func:`tolerance`, or ``[codegen.fixed]
        tolerance``): the floor of S.

    Returns
    -------
    Divergence
    """
    y = np.asarray(y, dtype=float)
    with np.errstate(all="ignore"):
        measure = np.abs(y - np.asarray(y_design, dtype=float))
        bad = ~np.isfinite(y) if u is None else ~(np.isfinite(y) & np.isfinite(np.asarray(u, dtype=float)))
    measure = np.where(bad | np.isnan(measure), math.inf, measure)
    absolute = DIVERGENCE_FACTOR * max(1.0, _largest(np.asarray(r, dtype=float)))
    relative = DIVERGENCE_FACTOR * run_scale(r, y_design, start, relative_tolerance)
    growing = _growing(measure, relative)
    samples = (measure > absolute) | (growing[..., None] & (measure > relative))
    return Divergence(samples, measure, absolute, relative, growing)


class ControllerBase(ABC):
    """Common interface of :class:`sdpgen.Controller` and the reference controller.

    Subclasses implement :meth:`reset`, :meth:`_step` (compute u_k and record
    it as applied) and :meth:`_overwrite_input` (replace the newest recorded
    input by the one actually applied).
    """

    #: The validated model file (the spec) the controller was designed from.
    spec: Any  # an sdpgen.Model (Spec); typed loosely: the contract sits below the spec in the layers

    @property
    def model(self) -> Any:
        """The spec under its public name (``sdpgen.Model``); the same object as :attr:`spec`."""
        return self.spec

    @model.setter
    def model(self, spec: Any) -> None:
        self.spec = spec

    @property
    def signals(self) -> tuple[str, ...]:
        """Names of the measured signals ``step`` takes after r, in order."""
        return self.spec.model.signals

    @abstractmethod
    def reset(self) -> None:
        """``NAME_init``: zero history (the state after an infinite run at y = u = r = 0), or with an
        ``[operating_point]`` the state after an infinite run at rest there (r = y0)."""

    @abstractmethod
    def init_at(self, y0: float, u0: float, *signals: float) -> None:
        """Bumpless start: the state after an infinite run at y = y0, u = u0, r = y0
        (and the measured signals held at ``signals``)."""

    @abstractmethod
    def track(self, y: float, r: float, u_applied: float, *signals: float) -> None:
        """One sample in manual mode: record ``u_applied``, the input actually applied
        (the C function takes the signals before ``u_applied``)."""

    @property
    @abstractmethod
    def status(self) -> int:
        """``NAME_STATUS_*`` flags of the last step (U_LIMIT 1, RATE_LIMIT 2, GAINS_HELD 4,
        INPUT_FAULT 8, NUMERIC_FAULT 16; SATURATED 32 in fixed point); not sticky."""

    @property
    def status_names(self) -> tuple[str, ...]:
        """The flags of :attr:`status` by name (``"U_LIMIT"`` ...), in the contract's order
        (:data:`sdpgen.contract.FIXED_STATUS_FLAGS`)."""
        status = self.status
        return tuple(flag.name for flag in FIXED_STATUS_FLAGS if status & flag.value)

    @abstractmethod
    def _step(self, y: float, r: float, signals: tuple[float, ...]) -> float:
        """Compute u_k and record it as the applied input."""

    @abstractmethod
    def _overwrite_input(self, u_applied: float) -> None:
        """Record ``u_applied`` instead of the u_k the last step computed."""

    def _check_signals(self, signals: Sequence[float]) -> None:
        if len(signals) != len(self.signals):
            expected = ", ".join(("y", "r") + self.signals)
            declared = f"signals {', '.join(self.signals)}" if self.signals else "no measured signals declared"
            raise TypeError(
                f"{self.spec.name}.step() takes {expected} ({declared}), got {2 + len(signals)} values"
            )

    def step(self, y: float, r: float, *signals: float) -> float:
        """One sample: ``y`` is y_k just measured, ``r`` is r_k; returns u_k.

        Parameters
        ----------
        y, r : float
            The measured output and the command at sample k.
        *signals : float
            Values of the model's declared measured signals, in order.

        Returns
        -------
        float
            u_k, to be applied before y_{k+1} is measured.

        Raises
        ------
        TypeError
            If the number of signals does not match the model.
        """
        self._check_signals(signals)
        return self._step(float(y), float(r), tuple(float(value) for value in signals))

    def replay(
        self,
        y_seq: Sequence[float],
        r_seq: Sequence[float],
        u_applied_seq: Sequence[float],
        *,
        signals: dict[str, Sequence[float]] | None = None,
        with_status: bool = False,
    ) -> Any:
        """Controller outputs on recorded data, from ``NAME_init``'s state (:meth:`reset`).

        Each u_k is computed from the recorded history (y_0..y_k, r_k and the
        applied u_0..u_{k-1}), never from the controller's own earlier outputs:
        the incremental law is not stable on its own, so this is the way to
        compare a controller with a recorded run step by step.

        Parameters
        ----------
        y_seq, r_seq, u_applied_seq : sequence of float
            Recorded outputs, commands and applied inputs, all the same length.

        signals : dict, optional
            Recorded values of each declared measured signal, by name.
        with_status : bool
            Also return the status flags of every sample.

        Returns
        -------
        numpy.ndarray, or (numpy.ndarray, numpy.ndarray) with ``with_status``
            u_k as the controller computes it at each sample (and its flags).
        """
        y = np.asarray(y_seq, dtype=float)
        r = np.asarray(r_seq, dtype=float)
        u_applied = np.asarray(u_applied_seq, dtype=float)
        if not (y.shape == r.shape == u_applied.shape and y.ndim == 1):
            raise ValueError(f"replay: y, r and u must be 1-D and of one length, got shapes {y.shape}, {r.shape}, {u_applied.shape}")
        given = signals or {}
        missing = [name for name in self.signals if name not in given]
        if missing or set(given) - set(self.signals):
            raise ValueError(f"replay: signals must be exactly {', '.join(self.signals) or 'none'}, got {', '.join(given) or 'none'}")
        recorded = [np.asarray(given[name], dtype=float) for name in self.signals]
        if any(values.shape != y.shape for values in recorded):
            raise ValueError("replay: every signal must have one value per sample")
        self.reset()
        computed = np.empty(len(y))
        flags = np.zeros(len(y), dtype=np.int64)
        for k in range(len(y)):
            computed[k] = self._step(float(y[k]), float(r[k]), tuple(float(values[k]) for values in recorded))
            flags[k] = self.status
            self._overwrite_input(float(u_applied[k]))
        return (computed, flags) if with_status else computed
