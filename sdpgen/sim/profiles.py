"""Signal profiles and the design response: what a run is driven by and judged against."""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from ..contract import DOUBLE_TOLERANCE, Divergence, divergence, tolerance
from ..expr import compile_numeric
from ..spec import Spec

__all__ = [
    "reference_signal", "as_reference", "profile_value", "signal_profiles", "design_response", "sdp_series",
    "spec_tolerance", "run_divergence", "diverged_samples", "settling_samples",
]


def reference_signal(pairs: Sequence[tuple[int, float]], steps: int) -> np.ndarray:
    """Piecewise-constant r_0 .. r_{steps-1} from (sample, value) pairs starting at sample 0."""
    return np.array([profile_value(pairs, k) for k in range(steps)])


def as_reference(reference: Any, steps: int | None, default_steps: int) -> np.ndarray:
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


def signal_profiles(spec: Spec, signals: dict[str, Any] | None) -> dict[str, Any]:
    profiles = dict(spec.simulation.signals) if signals is None else dict(signals)
    if set(profiles) != set(spec.model.signals):
        raise ValueError(f"signals must be exactly {', '.join(spec.model.signals) or 'none'}, got {', '.join(profiles) or 'none'}")
    return profiles


def design_response(d: Sequence[float], delay: int, r: np.ndarray, start: float = 0.0) -> np.ndarray:
    """y_d = D(1)/D(z^-1) r_{k-delay}, from zero initial conditions (eq. 13); about an operating
    point y0 = ``start`` (at rest there before sample 0): y0 + D(1)/D(z^-1) (r - y0)_{k-delay}."""
    gain = 1.0 + sum(d)
    r = np.asarray(r, dtype=float) - start if start != 0.0 else r
    y = np.zeros(len(r))
    for k in range(len(r)):
        acc = gain * r[k - delay] if k >= delay else 0.0
        for i, coefficient in enumerate(d, start=1):
            if k - i >= 0:
                acc -= coefficient * y[k - i]
        y[k] = acc
    return y + start if start != 0.0 else y


def spec_tolerance(spec: Spec) -> float:
    """The verification's relative tolerance for the spec's real type: ``[codegen.fixed] tolerance`` in
    fixed point, else :func:`sdpgen.contract.tolerance` (1e-9 double, 1e-4 float)."""
    return spec.codegen.fixed.tolerance if spec.codegen.real == "fixed" else tolerance(spec.codegen.real)


def run_divergence(spec: Spec, y: np.ndarray, u: np.ndarray | None, y_design: np.ndarray, r: np.ndarray) -> Divergence:
    """:func:`sdpgen.contract.divergence` of a run (or a batch of runs) of ``spec``'s controller: about
    its operating point's y0, with its real type's tolerance."""
    return divergence(y, u, y_design, r, spec.start[0], spec_tolerance(spec))


def diverged_samples(y: np.ndarray, u: np.ndarray | None, y_design: np.ndarray, r: np.ndarray, start: float = 0.0,
                     relative_tolerance: float = DOUBLE_TOLERANCE) -> np.ndarray:
    """Where the one divergence rule (:func:`sdpgen.contract.divergence`) counts a run as diverged:
    a boolean array of the shape of ``y`` (one run, or (runs, steps) with ``y_design`` and ``r`` shared)."""
    return divergence(y, u, y_design, r, start, relative_tolerance).samples


def settling_samples(d: Sequence[float], delay: int, fraction: float, horizon: int) -> int | None:
    """Samples from a reference step until the design response stays within ``fraction`` of it.

    The unit-step response of D(1)/D(z^-1) z^-delay is followed for
    ``horizon`` samples; None when it has not settled by then."""
    response = design_response(d, delay, np.ones(horizon))
    outside = np.flatnonzero(~(np.abs(response - 1.0) <= fraction))
    if len(outside) == 0:
        return 0
    last = int(outside[-1])
    return last + 1 if last + 1 < horizon else None


def sdp_series(
    spec: Spec, y: Sequence[float], u: Sequence[float], shift: int = 0, signals: dict[str, Sequence[float]] | None = None
) -> np.ndarray:
    """Every SDP of ``model`` along a recorded run, evaluated at chi_{k+shift}.

    Returns an array of shape (len(y), n + 1): a_1 .. a_n, then b. Signals
    before sample 0 hold their values at the operating point (zero without
    one); a value that would need a signal after the record is NaN.
    """
    functions = [compile_numeric(tree) for tree in spec.model.a + (spec.model.b,)]
    y_values, u_values = list(map(float, y)), list(map(float, u))
    series = {"y": y_values, "u": u_values}
    before = spec.start_values
    for name, values in (signals or {}).items():
        series[name] = list(map(float, values))
    result = np.empty((len(y_values), len(functions)))
    for k in range(len(y_values)):

        def lookup(name: str, lag: int) -> float:
            index = k + shift - lag
            if index < 0:
                return before[name]
            return series[name][index] if index < len(series[name]) else math.nan

        result[k] = [f(lookup) for f in functions]
    return result
