"""Stage (b): each SDP as a table() with few breakpoints, refined by the simulation error.

Breakpoints: for each varying SDP of the estimate (stage (a), :mod:`.fit`), the fewest equally spaced knots
K = 1, 2, ..., MAX_KNOTS over its visited range whose piecewise-linear least-
squares fit to the smoothed curve (weights 1/se^2) stays inside the +-2 sigma
band on at least COVERAGE of the sorted samples (K = 1 is a constant). Then
all table values and constants together minimise the free-run simulation error
(scipy.optimize.least_squares, forward-difference Jacobian computed in one
batched simulation). The simulation starts from the first L measured samples
and then uses only the model's own outputs, as ``sdpgen validate`` does;
records longer than LONG samples are refined on free runs of SEGMENT-sample
segments, each started from its measured samples, simulated side by side.
The values of b are bounded to keep the sign of their median and at least
B_FLOOR = 10 % of it. A diverging trial is kept finite by clipping the simulated y to the measured
range widened by its span on each side. ``limits`` (y_min, y_max; either None) are the model's
output saturation (:func:`output_limits`): the free run is clamped to them, as the model file's
``y_min``/``y_max`` clamp the model wherever it is simulated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .data import Log
from .fit import Report, SdpCurve, SdpEstimate, silent
from .structure import NO_OUTPUT_LIMITS, OutputLimits, Structure, Var

__all__ = ["TableSdp", "RefinedTables", "choose_knots", "hat_basis", "flat_range", "free_run", "refine", "MAX_KNOTS", "COVERAGE"]

MAX_KNOTS = 5
COVERAGE = 0.98
LONG = 4096
SEGMENT = 2048
B_FLOOR = 0.1


@dataclass
class TableSdp:
    """One SDP: constant (x is None, v has one value) or table(state, x, v) with uniform x."""

    name: str  # a1 .. an or b
    state: Var | None  # the table's scheduling variable, None for a constant
    x: np.ndarray | None  # the breakpoints, equally spaced (None for a constant)
    v: np.ndarray  # the value at each breakpoint (one value for a constant)


@dataclass
class RefinedTables:
    """The tables of one structure after the refinement by the simulation error."""

    structure: Structure
    sdps: list[TableSdp]  # one per SDP, a1 .. an then b
    simulation_rmse: float  # the free run's RMSE over samples L .. N-1 with the refined tables
    initial_rmse: float  # the same with the tables reduced from the estimate, before the refinement
    evaluations: int  # simulations run (parameter sets, the Jacobian's included)


def _hat(x: np.ndarray, knots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index j and fraction f of uniform-knot interpolation, clamped at the ends."""
    K = len(knots)
    step = (knots[-1] - knots[0]) / (K - 1)
    t = (x - knots[0]) / step
    # np.minimum/np.maximum in place, not np.clip: this runs once per sample of every free run
    np.minimum(np.maximum(t, 0.0, out=t), float(K - 1), out=t)
    j = t.astype(np.intp)
    np.minimum(j, K - 2, out=j)
    f = t - j
    return j, f


def hat_basis(x: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """(len(x), K): the weight of each of the K equally spaced knots in table()'s interpolation at each x."""
    j, f = _hat(x, knots)
    basis = np.zeros((len(x), len(knots)))
    rows = np.arange(len(x))
    basis[rows, j] = 1.0 - f
    basis[rows, j + 1] += f
    return basis


def flat_range(lo: float, hi: float) -> bool:
    """Whether a state visits no range to put breakpoints on (its SDP is then a constant)."""
    return hi - lo <= 1e-12 * max(1.0, abs(lo))


def choose_knots(curve: SdpCurve, max_knots: int = MAX_KNOTS, coverage: float = COVERAGE, knots: int | None = None) -> TableSdp:
    """The fewest equally spaced knots whose fit stays inside the curve's +-2 sigma band
    (``knots``: exactly that many for a varying SDP instead)."""
    if knots is not None and curve.state is not None:
        coverage, max_knots = 2.0, knots
    x, value = curve.x, curve.value
    se = np.maximum(curve.se, 1e-12 * (np.max(np.abs(value)) + 1e-300))
    with np.errstate(over="ignore"):
        weight = 1.0 / se
        if not np.isfinite(np.sum(weight ** 2)):  # an SDP of exactly zero with no residual (a noise-free y = u[k-d])
            weight = np.min(se) / se  # the same fit, with weights whose squares stay finite
    lo, hi = float(x[0]), float(x[-1])
    best = None
    for K in range(1 if knots is None or curve.state is None else knots, max_knots + 1):
        if K == 1 or flat_range(lo, hi):
            level = float(np.sum(value * weight ** 2) / np.sum(weight ** 2))
            table = TableSdp(curve.name, None, None, np.array([level]))
            fitted = np.full(len(x), level)
            if flat_range(lo, hi):
                return table
        else:
            knots = np.linspace(lo, hi, K)
            basis = hat_basis(x, knots)
            v, *_ = np.linalg.lstsq(basis * weight[:, None], value * weight, rcond=None)
            fitted = basis @ v
            table = TableSdp(curve.name, curve.state, knots, v)
        best = table
        if np.mean(np.abs(fitted - value) <= 2.0 * se) >= coverage:
            return table
    return best


def _segments(N: int, start: int) -> tuple[int, int]:
    """(count, length) of the free-run segments."""
    if N <= LONG:
        return 1, N
    count = N // SEGMENT
    return count, SEGMENT


def _lookup(V: np.ndarray, j: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Batched table values: V (B, K), j and f of any shape S -> (B, *S)."""
    return V[:, j] * (1.0 - f) + V[:, j + 1] * f


def free_run(structure: Structure, sdps: list[TableSdp], values: list[np.ndarray], log: Log, *,
             segments: tuple[int, int] | None = None, clip: bool = True, start: int | None = None,
             limits: OutputLimits = NO_OUTPUT_LIMITS) -> np.ndarray:
    """Free-run simulation for a batch of parameter sets.

    values[i] is (B, K_i): the table values (or the constant) of SDP i for each
    of B parameter sets. Returns (B, C, M): C segments of M samples, the first
    L of each measured (``start`` may raise L above the structure's own).
    Every simulated y is clamped to ``limits`` (the model's y_min, y_max),
    and with ``clip`` to the measured range widened by its span.
    """
    L = max(structure.start, start or 0)
    n = structure.n
    y, u = log.y, log.u
    C, M = segments or _segments(len(y), L)
    B = values[0].shape[0]
    ym = y[:C * M].reshape(C, M)
    um = u[:C * M].reshape(C, M)
    span = float(np.max(y) - np.min(y)) or 1.0
    low, high = (float(np.min(y)) - span, float(np.max(y)) + span) if clip else (-np.inf, np.inf)
    if limits[0] is not None:
        low = max(low, limits[0]) if clip else limits[0]
    if limits[1] is not None:
        high = min(high, limits[1]) if clip else limits[1]
    bounded = clip or limits != NO_OUTPUT_LIMITS
    Y = np.empty((B, C, M))
    Y[:, :, :L] = ym[None, :, :L]
    fixed: dict[int, np.ndarray] = {}
    dynamic: dict[int, tuple[int, np.ndarray, np.ndarray]] = {}
    for i, sdp in enumerate(sdps):
        if sdp.x is None:
            fixed[i] = np.broadcast_to(values[i][:, :1, None], (B, C, M))
        elif sdp.state[0] == "y":
            dynamic[i] = (sdp.state[1], sdp.x, values[i])
        else:
            series = log.series(sdp.state[0])[:C * M].reshape(C, M)
            shifted = np.zeros((C, M))
            lag = sdp.state[1]
            shifted[:, lag:] = series[:, :M - lag]
            j, f = _hat(shifted, sdp.x)
            fixed[i] = _lookup(values[i], j, f)
    if B == 1 and C == 1:  # one parameter set, one segment: the search's and the figures' free runs
        Y[0, 0] = _single_run(structure, ym[0], um[0], L, _Terms(fixed, dynamic), (low, high, bounded))
        return Y
    # SDPs on the same lagged output with the same breakpoints share one index/fraction per sample;
    # each batch row's table is laid end to end (ndarray.take on flat indices is cheaper than 2-D indexing)
    grids: list[tuple[int, np.ndarray]] = []
    order = []
    for i in range(n + 1):
        if i in fixed:
            order.append((fixed[i], -1, None, None))
            continue
        lag, knots, V = dynamic[i]
        grid = next((g for g, (l, x) in enumerate(grids) if l == lag and np.array_equal(x, knots)), None)
        if grid is None:
            grid = len(grids)
            grids.append((lag, knots))
        order.append((None, grid, np.ascontiguousarray(V).ravel(), np.arange(B)[:, None] * V.shape[1]))
    for k in range(L, M):
        hats = [_hat(Y[:, :, k - lag], knots) for lag, knots in grids]
        a = []
        for constant, grid, table, base in order:
            if constant is not None:
                a.append(constant[:, :, k])
            else:
                j, f = hats[grid]
                at = j + base
                a.append(table.take(at) * (1.0 - f) + table.take(at + 1) * f)
        acc = a[n] * um[None, :, k - structure.delay]
        for m in range(n):
            acc = acc - a[m] * Y[:, :, k - m - 1]
        Y[:, :, k] = np.minimum(np.maximum(acc, low), high) if bounded else acc
    return Y


@dataclass(frozen=True)
class _Terms:
    """The SDPs of a free run: those known before it (constants, tables of inputs and signals), by column,
    and the tables of the simulated output (lag, breakpoints, values)."""

    fixed: dict[int, np.ndarray]  # column -> (B, C, M) values
    dynamic: dict[int, tuple[int, np.ndarray, np.ndarray]]  # column -> (lag of y, breakpoints, (B, K) values)


def _single_run(structure: Structure, y: np.ndarray, u: np.ndarray, L: int, terms: _Terms,
                bounds: tuple[float, float, bool]) -> np.ndarray:
    """One free run of one parameter set on Python floats: the batched loop's arithmetic, operation for
    operation (the same doubles), without numpy's per-call overhead on arrays of one element."""
    n, delay = structure.n, structure.delay
    low, high, bounded = bounds
    Y = y.tolist()
    us = u.tolist()
    known: list[list[float] | None] = []
    tables: list[tuple[int, float, float, float, int, list[float]] | None] = []
    for i in range(n + 1):
        if i in terms.fixed:
            known.append(terms.fixed[i][0, 0].tolist())
            tables.append(None)
        else:
            lag, knots, V = terms.dynamic[i]
            K = len(knots)
            step = float((knots[-1] - knots[0]) / (K - 1))
            known.append(None)
            tables.append((lag, float(knots[0]), step, float(K - 1), K - 2, V[0].tolist()))
    a = [0.0] * (n + 1)
    for k in range(L, len(Y)):
        for i in range(n + 1):
            series = known[i]
            if series is not None:
                a[i] = series[k]
                continue
            lag, first, step, top, last, table = tables[i]
            t = (Y[k - lag] - first) / step
            if t < 0.0:
                t = 0.0
            if t > top:
                t = top
            j = int(t)
            if j > last:
                j = last
            f = t - j
            a[i] = table[j] * (1.0 - f) + table[j + 1] * f
        acc = a[n] * us[k - delay]
        for m in range(n):
            acc = acc - a[m] * Y[k - m - 1]
        if bounded:
            if acc < low:
                acc = low
            if acc > high:
                acc = high
        Y[k] = acc
    return np.array(Y)


def _split(theta: np.ndarray, sizes: list[int], batch: np.ndarray | None = None) -> list[np.ndarray]:
    """Parameter vector(s) -> per-SDP (B, K_i) arrays."""
    rows = theta[None, :] if batch is None else batch
    out, at = [], 0
    for size in sizes:
        out.append(rows[:, at:at + size])
        at += size
    return out


def _b_bounds(sdps: list[TableSdp], sizes: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """b keeps the sign of its median and at least B_FLOOR of it: a b table that crosses zero
    would make the pole assignment hold its gains (b_min) in the middle of the range."""
    lower = np.full(sum(sizes), -np.inf)
    upper = np.full(sum(sizes), np.inf)
    b = sdps[-1].v
    level = float(np.median(b))
    at = sum(sizes[:-1])
    if level > 0:
        lower[at:] = B_FLOOR * level
    elif level < 0:
        upper[at:] = B_FLOOR * level
    return lower, upper


def refine(estimate: SdpEstimate, log: Log, *, limits: OutputLimits = NO_OUTPUT_LIMITS, max_nfev: int = 40,
           max_knots: int = MAX_KNOTS, knots: int | None = None, report: Report = silent) -> RefinedTables:
    """Tables from the estimate's curves, then least-squares on the simulation error (free runs clamped to ``limits``);
    ``report(stage, done, total)`` counts the optimiser's evaluations."""
    from scipy.optimize import least_squares  # scipy loads when identifying, not with sdpgen
    y = log.y
    structure = estimate.structure
    L = structure.start
    sdps = [choose_knots(curve, max_knots, knots=knots) for curve in estimate.curves]
    sizes = [len(sdp.v) for sdp in sdps]
    theta0 = np.concatenate([sdp.v for sdp in sdps])
    segments = _segments(len(y), L)
    C, M = segments
    target = y[:C * M].reshape(C, M)[:, L:]
    count = [0]

    def residuals_batch(batch: np.ndarray) -> np.ndarray:
        count[0] += batch.shape[0]
        Y = free_run(structure, sdps, _split(theta0, sizes, batch), log, segments=segments, limits=limits)
        return (Y[:, :, L:] - target[None]).reshape(batch.shape[0], -1)

    evaluations = [0]

    def fun(theta: np.ndarray) -> np.ndarray:
        report("refining the tables by the simulation error", evaluations[0], max_nfev)
        evaluations[0] += 1
        return residuals_batch(theta[None, :])[0]

    def jac(theta: np.ndarray) -> np.ndarray:
        step = 1e-6 * np.maximum(1.0, np.abs(theta))
        batch = np.vstack([theta[None, :], theta[None, :] + np.diag(step)])
        r = residuals_batch(batch)
        return ((r[1:] - r[0]) / step[:, None]).T

    lower, upper = _b_bounds(sdps, sizes)
    theta0 = np.clip(theta0, lower, upper)
    initial = float(np.sqrt(np.mean(fun(theta0) ** 2)))
    result = least_squares(fun, theta0, jac=jac, bounds=(lower, upper), method="trf", x_scale="jac", max_nfev=max_nfev)
    theta = result.x if np.all(np.isfinite(result.x)) else theta0
    for sdp, part in zip(sdps, _split(theta, sizes)):
        sdp.v = part[0].copy()
    full = free_run(structure, sdps, [sdp.v[None, :] for sdp in sdps], log, segments=(1, len(y)), limits=limits)
    rmse = float(np.sqrt(np.mean((full[0, 0, L:] - y[L:]) ** 2)))
    return RefinedTables(structure, sdps, rmse, initial, count[0])
