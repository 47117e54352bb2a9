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

from ..errors import SpecError, located
from .data import Log
from .fit import Estimator, FitOptions, Report, silent
from .structure import NO_OUTPUT_LIMITS, OutputLimits, Structure, Var, regression
from .tables import TableSdp, choose_knots, free_run

__all__ = [
    "Candidate", "Fitting", "candidates", "screen", "search", "bic", "split_point", "simulation_error", "ranges", "common_start",
    "check_length", "delays_text", "N_RANGE", "DELAY_RANGE",
]

N_RANGE = (1, 2, 3, 4)
DELAY_RANGE = (1, 2, 3, 4, 5, 6)
TIE = 2.0
FIT_FRACTION = 2.0 / 3.0


@dataclass(frozen=True)
class Fitting:
    """How every structure is fitted and judged: the estimator, and the output limits of every free run."""

    estimator: Estimator  # the SDPs of a structure from a log (:mod:`.estimators`)
    limits: OutputLimits = NO_OUTPUT_LIMITS  # (y_min, y_max): every free run is clamped to them
    report: Report = silent  # progress: report(stage, done, total)


@dataclass
class Candidate:
    """One structure tried, with its figures."""

    structure: Structure
    criterion: float  # what ranks: the held-out simulation RMSE (the one-step BIC in the delay screen)
    prediction_rmse: float  # the one-step RMSE of the estimate
    edf: float  # the estimate's effective number of parameters
    simulation_rmse: float  # the free run's RMSE that the criterion is computed from
    parameters: int  # the table values and constants written


def bic(residual: np.ndarray, edf: float) -> float:
    N = len(residual)
    return float(N * np.log(max(float(np.mean(residual ** 2)), 1e-300)) + edf * np.log(N))


def simulation_error(log: Log, structure: Structure, sdps: list[TableSdp], start: int,
                     limits: OutputLimits = NO_OUTPUT_LIMITS) -> np.ndarray:
    """Free run from the first ``start`` measured samples (clamped to ``limits``); the error over samples start..N-1."""
    simulated = free_run(structure, sdps, [t.v[None, :] for t in sdps], log, segments=(1, len(log.y)), start=start, limits=limits)
    return simulated[0, 0, start:] - log.y[start:]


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


def _common_start(ns: tuple[int, ...], delays: tuple[int, ...]) -> int:
    return max(max(ns), max(delays) + 2, max(delays) + 1)


def ranges(n: int | None, delay: int | None) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The orders and delays the search tries: the given one, or N_RANGE and DELAY_RANGE."""
    return ((n,) if n else N_RANGE), ((delay,) if delay else DELAY_RANGE)


def common_start(ns: tuple[int, ...], delays: tuple[int, ...], fixed: dict[str, Var | None] | None = None) -> int:
    """L0: the first sample every structure of the search is fitted and simulated from (the largest lag any may use)."""
    lags = [state[1] for state in (fixed or {}).values() if state is not None]
    return max([_common_start(ns, delays)] + lags)


def delays_text(delays: tuple[int, ...]) -> str:
    """``delay 200`` or ``delays 1..6``: the delays of a search, as messages name them."""
    return f"delay {delays[0]}" if len(delays) == 1 else f"delays {min(delays)}..{max(delays)}"


def check_length(log: Log, ns: tuple[int, ...], delays: tuple[int, ...], fixed: dict[str, Var | None] | None = None) -> int:
    """L0, after checking that the record is long enough for the search's lags (module docstring); else a SpecError.

    The whole record must hold L0 and 4 (n + 2) samples more, and its first part (FIT_FRACTION, on which
    every structure is fitted) L0 and n + 2 more, so that the largest ARX has more samples than coefficients.
    """
    L0 = common_start(ns, delays, fixed)
    samples = log.samples
    n = max(ns)
    needed = L0 + 4 * (n + 2)
    while split_point(needed) - L0 < n + 2:
        needed += 1
    if samples < needed:
        raise SpecError(located(log.source, "samples", (
            f"too few samples for the structure search with {delays_text(delays)} and n up to {n} (expected at least {needed}: "
            f"the first L0 = {L0} samples start every fit (the largest lag), and the first {100 * FIT_FRACTION:.0f} % "
            f"of the record, where the structures are fitted, must hold {n + 2} more; got {samples})"
        )))
    return L0


def screen(log: Log, ns: tuple[int, ...] = N_RANGE, delays: tuple[int, ...] = DELAY_RANGE, start: int | None = None,
           limits: OutputLimits = NO_OUTPUT_LIMITS, report: Report = silent) -> list[Candidate]:
    """Linear ARX (constant SDPs) by least squares for every (n, delay), by BIC."""
    L0 = _common_start(ns, delays) if start is None else start
    found = []
    for n in ns:
        for delay in delays:
            report("screening the delay (linear models)", len(found), len(ns) * len(delays))
            structure = Structure(n, delay, (None,) * (n + 1))
            layout = regression(log, structure, L0)
            theta, *_ = np.linalg.lstsq(layout.phi, layout.z, rcond=None)
            residual = layout.z - layout.phi @ theta
            sdps = [TableSdp(name, None, None, np.array([value])) for name, value in zip(structure.names, theta)]
            error = simulation_error(log, structure, sdps, L0, limits)
            found.append(Candidate(structure, bic(residual, n + 1), _rms(residual), n + 1, _rms(error), n + 1))
    return sorted(found, key=lambda c: c.criterion)


def _keep(screened: list[Candidate]) -> list[Candidate]:
    """The smallest delay within TIE of the best one-step BIC at the largest n, for every n."""
    top = max(c.structure.n for c in screened)
    group = [c for c in screened if c.structure.n == top]
    best = min(c.criterion for c in group)
    delay = min(c.structure.delay for c in group if c.criterion <= best + TIE)
    return sorted((c for c in screened if c.structure.delay == delay), key=lambda c: c.structure.n)


def _evaluate(log: Log, structure: Structure, L0: int, fitting: Fitting, cache: dict[Structure, Candidate]) -> Candidate:
    """The held-out simulation RMSE of ``structure`` fitted on the first part (screening), tables not refined."""
    if structure in cache:
        return cache[structure]
    cut = split_point(len(log.y))
    try:
        fit = fitting.estimator(log.head(cut), structure, FitOptions(start=L0, screening=True))
    except SpecError:  # a structure the record cannot fit (the guarded estimator's failure) ranks last
        cache[structure] = Candidate(structure, np.inf, np.inf, np.nan, np.inf, 0)
        return cache[structure]
    sdps = [choose_knots(curve) for curve in fit.curves]
    error = simulation_error(log, structure, sdps, L0, fitting.limits)[cut - L0:]
    parameters = sum(len(t.v) for t in sdps)
    candidate = Candidate(structure, _rms(error), fit.prediction_rmse, fit.edf, _rms(error), parameters)
    cache[structure] = candidate
    return candidate


def search(log: Log, fitting: Fitting, *, n: int | None = None, delay: int | None = None,
           fixed: dict[str, Var | None] | None = None) -> list[Candidate]:
    """Every structure tried, best first (see the module docstring); every free run clamped to ``fitting.limits``."""
    fixed = fixed or {}
    ns, delays = ranges(n, delay)
    L0 = check_length(log, ns, delays, fixed)
    kept = _keep(screen(log, ns, delays, L0, fitting.limits, fitting.report))
    cache: dict[Structure, Candidate] = {}
    names_all = tuple(log.signals)
    offered = len(candidates(1, names_all))
    total = sum(1 + offered * sum(name not in fixed for name in c.structure.names) for c in kept)
    tried = 0
    for screened in kept:
        order, lag = screened.structure.n, screened.structure.delay
        names = screened.structure.names
        states: list[Var | None] = [fixed.get(name) for name in names]
        fitting.report("structure search (scheduling variables)", tried, total)
        best = _evaluate(log, Structure(order, lag, tuple(states)), L0, fitting, cache)
        tried += 1
        for i, name in enumerate(names):
            if name in fixed:
                continue
            for option in candidates(lag, names_all):
                fitting.report("structure search (scheduling variables)", tried, total)
                trial = list(states)
                trial[i] = option
                result = _evaluate(log, Structure(order, lag, tuple(trial)), L0, fitting, cache)
                tried += 1
                if result.criterion < best.criterion:
                    best, states = result, trial
    fitting.report("structure search (scheduling variables)", total, total)
    return sorted(cache.values(), key=lambda c: c.criterion)
