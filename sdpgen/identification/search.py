"""The structure search: n, the delay and each SDP's scheduling variable.

The criterion is the free-run SIMULATION error on held-out data: the record
is split at FIT_FRACTION = 2/3, stage (a) is fitted on the first part, its
curves are reduced to tables by :func:`~.tables.choose_knots` (not refined),
and the model is simulated over the whole record from the first L0 measured
samples (L0 common to every structure, so all are judged on the same samples);
the criterion is the RMSE of that simulation over the held-out last third.
Control design needs a model that simulates well: on slow, finely sampled
data such as the cascaded tanks the one-step error hardly tells structures
apart, and an in-sample simulation criterion (a simulation-error BIC) was
tried first and preferred many-knot tables that did not generalise. The
stage (a) one-step RMSE, the number of table values P and the effective
number of parameters (the sum of the smoothers' traces trace(H A^-1 H')) are
reported beside it.

1. Screen: every n = 1..4, delay = 1..6 (or the given ones) with constant
   parameters by least squares (linear ARX), judged by the one-step BIC
   N_e ln(sigma^2) + (n + 1) ln(N_e) (a linear ARX simulates too poorly to
   rank delays). The delay is a property of the plant, not of the model
   order, and the highest order estimates it best (a low order borrows delay
   to mimic the lag it lacks): the delay kept is the smallest one whose BIC
   at the largest n is within TIE = 2 of the best there (a longer delay that
   the data cannot tell apart only slows the controller down), and every n
   is taken on with that delay.
2. Scheduling variables, for each kept (n, delay) where ``--sdp`` did not fix
   them: one greedy sweep a1, ..., an, b; each SDP tries constant and every
   causal candidate (y[k-L] for L = delay, delay + 1; u[k-L] for L = delay + 1,
   delay + 2; each declared signal w[k-L] for L = delay, delay + 1) with the
   others at their current choice, and keeps the smallest held-out simulation RMSE. y lags shorter
   than the delay (predicted outputs) are not offered; ``--sdp`` may name them.
3. The ranking lists every structure tried, by that criterion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .estimate import Structure, backfit, regression
from .tables import NO_LIMITS, Limits, TableSdp, choose_knots, free_run

__all__ = ["Candidate", "candidates", "screen", "search", "bic", "split_point", "simulation_error"]

N_RANGE = (1, 2, 3, 4)
DELAY_RANGE = (1, 2, 3, 4, 5, 6)
TIE = 2.0
FIT_FRACTION = 2.0 / 3.0

Var = tuple[str, int]


@dataclass
class Candidate:
    structure: Structure
    criterion: float
    prediction_rmse: float
    edf: float
    simulation_rmse: float
    parameters: int


def bic(residual: np.ndarray, edf: float) -> float:
    N = len(residual)
    return float(N * np.log(max(float(np.mean(residual ** 2)), 1e-300)) + edf * np.log(N))


def simulation_error(structure: Structure, sdps: list[TableSdp], y, u, signals, start: int,
                     limits: Limits = NO_LIMITS) -> np.ndarray:
    """Free run from the first ``start`` measured samples (clamped to ``limits``); the error over samples start..N-1."""
    simulated = free_run(structure, sdps, [t.v[None, :] for t in sdps], y, u, signals, (1, len(y)), start=start, limits=limits)
    return simulated[0, 0, start:] - y[start:]


def split_point(N: int) -> int:
    """The first held-out sample."""
    return int(round(FIT_FRACTION * N))


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values ** 2)))


def candidates(delay: int, signal_names: tuple[str, ...]) -> list[Var | None]:
    """The causal scheduling variables offered to each SDP (None: constant)."""
    found: list[Var | None] = [None, ("y", delay), ("y", delay + 1), ("u", delay + 1), ("u", delay + 2)]
    for name in signal_names:
        found += [(name, delay), (name, delay + 1)]
    return found


def _common_start(ns, delays) -> int:
    return max(max(ns), max(delays) + 2, max(delays) + 1)


def screen(y, u, ns=N_RANGE, delays=DELAY_RANGE, start: int | None = None, limits: Limits = NO_LIMITS) -> list[Candidate]:
    """Linear ARX (constant SDPs) by least squares for every (n, delay), by BIC."""
    L0 = _common_start(ns, delays) if start is None else start
    found = []
    for n in ns:
        for delay in delays:
            structure = Structure(n, delay, (None,) * (n + 1))
            z, Phi, _ = regression(y, u, {}, structure, L0)
            theta, *_ = np.linalg.lstsq(Phi, z, rcond=None)
            residual = z - Phi @ theta
            sdps = [TableSdp(name, None, None, np.array([value])) for name, value in zip(structure.names, theta)]
            error = simulation_error(structure, sdps, y, u, {}, L0, limits)
            found.append(Candidate(structure, bic(residual, n + 1), _rms(residual), n + 1, _rms(error), n + 1))
    return sorted(found, key=lambda c: c.criterion)


def _keep(screened: list[Candidate]) -> list[Candidate]:
    """The smallest delay within TIE of the best one-step BIC at the largest n, for every n."""
    top = max(c.structure.n for c in screened)
    group = [c for c in screened if c.structure.n == top]
    best = min(c.criterion for c in group)
    delay = min(c.structure.delay for c in group if c.criterion <= best + TIE)
    return sorted((c for c in screened if c.structure.delay == delay), key=lambda c: c.structure.n)


def _evaluate(y, u, signals, structure, L0, kind, cache, limits=NO_LIMITS):
    if structure in cache:
        return cache[structure]
    cut = split_point(len(y))
    fit = backfit(y[:cut], u[:cut], {k: v[:cut] for k, v in signals.items()}, structure, kind=kind, start=L0, max_iter=8)
    sdps = [choose_knots(curve) for curve in fit.curves]
    error = simulation_error(structure, sdps, y, u, signals, L0, limits)[cut - L0:]
    parameters = sum(len(t.v) for t in sdps)
    candidate = Candidate(structure, _rms(error), fit.prediction_rmse, fit.edf, _rms(error), parameters)
    cache[structure] = candidate
    return candidate


def search(y, u, signals=None, *, n: int | None = None, delay: int | None = None,
           fixed: dict[str, Var | None] | None = None, kind: str = "RW", limits: Limits = NO_LIMITS) -> list[Candidate]:
    """Every structure tried, best first (see the module docstring); every free run clamped to ``limits``."""
    signals = signals or {}
    fixed = fixed or {}
    ns = (n,) if n else N_RANGE
    delays = (delay,) if delay else DELAY_RANGE
    lags = [state[1] for state in fixed.values() if state is not None]
    L0 = max([_common_start(ns, delays)] + lags)
    if len(y) - L0 < 4 * (max(ns) + 2):
        from ..errors import SpecError
        raise SpecError(f"too few samples for the structure search (expected at least {L0 + 4 * (max(ns) + 2)}, got {len(y)})")
    kept = _keep(screen(y, u, ns, delays, L0, limits))
    cache: dict[Structure, Candidate] = {}
    names_all = tuple(signals)
    for screened in kept:
        order, lag = screened.structure.n, screened.structure.delay
        names = tuple(f"a{m + 1}" for m in range(order)) + ("b",)
        states: list[Var | None] = [fixed.get(name) for name in names]
        best = _evaluate(y, u, signals, Structure(order, lag, tuple(states)), L0, kind, cache, limits)
        for i, name in enumerate(names):
            if name in fixed:
                continue
            for option in candidates(lag, names_all):
                trial = list(states)
                trial[i] = option
                result = _evaluate(y, u, signals, Structure(order, lag, tuple(trial)), L0, kind, cache, limits)
                if result.criterion < best.criterion:
                    best, states = result, trial
    return sorted(cache.values(), key=lambda c: c.criterion)
