"""``identify``: from logged u, y (and measured signals) to a complete SDP model file.

Stage (a), the estimator named by ``kind`` (:mod:`.estimators`, the default
backfitting of :mod:`.backfitting`), on the structures of the search (:mod:`.search`);
stage (b) (:mod:`.tables`) on the best-ranked structure of each n (up to
FINAL_CANDIDATES = 4), fitted on the first 2/3 of the record; the one written
simulates the held-out last third best, with parsimony: the smallest n within
10 % of the best held-out simulation RMSE (or within 1 % of std(y)), refitted
on the whole record (control design needs a model that simulates well, and
stage (a) ranks with unrefined tables). Nothing the user wrote is evaluated as code:
``--sdp`` values go through the model file's expression parser. The options are
one frozen dataclass (:class:`~.options.IdentifyOptions`); the file is written by
the model file's one writer (:mod:`.model_file`). Before any of it the record is
checked (:mod:`.record`: magnitudes, resolution, excitation; the search's length
rule; :mod:`.information`: y carries information about u) and scaled by powers of
two into a moderate range (:class:`~.record.Scaling`); the estimator runs behind
the seam's guard (:class:`~.fit.Guarded`).

Output saturation (:func:`output_limits`): when the record's largest (smallest)
y recurs exactly on at least SATURATION_FRACTION = 1 % of the samples and at
least SATURATION_SAMPLES = 3, and at least SATURATION_RATIO = 3 times as often
as any value of y between the two extremes, the sensor or the process saturated there: it is
written as ``y_max`` (``y_min``) into ``[model]`` and every free run of the
search, the refinement and the figures is clamped to it. A noisy signal that
is not clipped never repeats its extreme exactly; the ratio keeps a coarsely
quantised one, whose every level recurs, from counting.
"""

from __future__ import annotations

import time
import tomllib
from dataclasses import dataclass, field, replace
from typing import Any, Mapping, Sequence, Unpack

import numpy as np
from numpy.typing import ArrayLike

from ..errors import UsageError
from ..expr import Signal, parse_expression
from ..spec import spec_from_mapping
from .data import Log
from .estimators import estimator
from .fit import FitOptions, Report, SdpCurve, SdpEstimate, guarded, silent
from .model_file import default_poles, model_file
from .options import IdentifyKeywords, IdentifyOptions, SdpChoice
from .information import require_information
from .record import MIN_IDENTIFICATION_SAMPLES, checked_record, scaling
from .search import N_RANGE, Candidate, Fitting, check_length, ranges, search, simulation_error, split_point
from .structure import NO_OUTPUT_LIMITS, OutputLimits, Structure, Var
from .tables import RefinedTables, TableSdp, free_run, refine

__all__ = [
    "Identification", "IdentifyOptions", "identify", "identify_log", "parse_sdp", "parse_poles", "fixed_states", "output_limits",
    "FINAL_CANDIDATES", "MIN_IDENTIFICATION_SAMPLES",
]

FINAL_CANDIDATES = 4
_RMSES = ("heldout_rmse_stage_a", "heldout_rmse", "prediction_rmse", "simulation_rmse", "simulation_rmse_stage_a")  # in y's units
PARSIMONY = 0.1
NOISE_FLOOR = 0.01
SATURATION_FRACTION = 0.01
SATURATION_SAMPLES = 3
SATURATION_RATIO = 3.0


@dataclass
class Identification:
    """The written model file's text, and how it was found."""

    text: str
    structure: Structure
    ranking: list[Candidate]
    curves: list[SdpCurve]
    sdps: list[TableSdp]
    poles: list[complex]
    figures: dict[str, Any] = field(default_factory=dict)
    limits: OutputLimits = NO_OUTPUT_LIMITS  # (y_min, y_max) written into [model]: the output saturation, None where there is none

    def ranking_text(self, limit: int = 10) -> str:
        lines = ["rank  held-out sim. RMSE  pred. RMSE    P   edf  structure (stage (a) on the first 2/3, tables not refined)"]
        for rank, c in enumerate(self.ranking[:limit], 1):
            lines.append(f"{rank:4d}  {c.criterion:18.4g}  {c.prediction_rmse:10.4g}  "
                         f"{c.parameters:3d}  {c.edf:4.1f}  {c.structure.label()}")
        return "\n".join(lines) + "\n"

    def as_dict(self) -> dict[str, Any]:
        return {
            **self.figures,
            "structure": self.structure.label(),
            "poles": [str(p.real) if p.imag == 0 else f"{p.real}{p.imag:+}j" for p in self.poles],
            "ranking": [{"structure": c.structure.label(), "heldout_simulation_rmse": _finite(c.criterion),
                         "prediction_rmse": _finite(c.prediction_rmse), "parameters": c.parameters, "edf": _finite(c.edf)}
                        for c in self.ranking],
            "sdps": [{"name": c.name, "state": None if c.state is None else f"{c.state[0]}[k-{c.state[1]}]",
                      "nvr": c.nvr, "edf": c.edf} for c in self.curves],
        }


def _finite(value: float) -> float | None:
    """A figure for JSON: None where it is not finite (a structure the record could not fit ranks last)."""
    return float(value) if np.isfinite(value) else None


def parse_sdp(text: str, signal_names: Sequence[str] = (), source: str = "--sdp") -> tuple[str, Var]:
    """``a1=y[k-1]`` -> ("a1", ("y", 1)), through the expression parser (one lagged signal only)."""
    name, sep, value = text.partition("=")
    name = name.strip()
    if not sep or not (name == "b" or (name.startswith("a") and name[1:].isdigit() and int(name[1:]) >= 1)):
        raise UsageError(f"{source}: expected NAME=SIGNAL[k-L] with NAME a1..an or b, got {text[:40]!r}")
    tree = parse_expression(value, source, name, signals=("y", "u", *signal_names))
    if not isinstance(tree, Signal) or tree.lag < 1:
        raise UsageError(f"{source}: {name}: expected one lagged signal such as y[k-1], got {value.strip()[:40]!r}")
    return name, (tree.name, tree.lag)


def parse_poles(text: str) -> list[complex]:
    """``0.5+0.4j,0.5-0.4j,0.7`` -> poles (Python complex literals only, never eval)."""
    poles = []
    for item in text.split(","):
        try:
            poles.append(complex(item.replace(" ", "")))
        except ValueError:
            raise UsageError(f"--poles: expected numbers or complex literals like 0.5+0.4j, got {item.strip()[:20]!r}") from None
    return poles


def output_limits(y: ArrayLike) -> OutputLimits:
    """(y_min, y_max): the output saturation the record shows (module docstring), None on a side without one."""
    y = np.asarray(y, dtype=float).ravel()
    values, counts = np.unique(y, return_counts=True)
    needed = max(SATURATION_SAMPLES, SATURATION_FRACTION * len(y))

    if len(values) < 2:
        return NO_OUTPUT_LIMITS
    most = float(np.max(counts[1:-1])) if len(values) > 2 else 0.0  # the most frequent value between the extremes

    def saturated(index: int) -> float | None:
        return float(values[index]) if counts[index] >= needed and counts[index] >= SATURATION_RATIO * most else None

    return saturated(0), saturated(len(values) - 1)


def _limits(y: np.ndarray, options: IdentifyOptions) -> tuple[OutputLimits, OutputLimits]:
    """(the limits used, the detected ones): forced values win over detected ones, each side on its own."""
    y_min, y_max = options.y_min, options.y_max
    for label, value, ok in (("--y-min", y_min, lambda v: v <= float(np.min(y))), ("--y-max", y_max, lambda v: v >= float(np.max(y)))):
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) or not np.isfinite(value):
            raise UsageError(f"{label}: expected a finite number, got {value!r:.20}")
        if not ok(float(value)):
            extreme = "min(y)" if label == "--y-min" else "max(y)"
            relation = "<=" if label == "--y-min" else ">="
            value_at = float(np.min(y)) if label == "--y-min" else float(np.max(y))
            raise UsageError(f"{label}: the record passes it (expected {relation} {extreme} = {value_at!r}, got {float(value)!r})")
    detected = output_limits(y) if options.detect_limits else NO_OUTPUT_LIMITS
    low = float(y_min) if y_min is not None else detected[0]
    high = float(y_max) if y_max is not None else detected[1]
    if low is not None and high is not None and not low < high:
        raise UsageError(f"--y-max: output limits out of order (expected y_max > y_min = {low!r}, got {high!r})")
    return (low, high), detected


@dataclass(frozen=True)
class _StructureChoice:
    """What the search may try: the given n and delay, the scheduling variables fixed by ``sdp``."""

    n: int | None  # None: searched
    delay: int | None  # None: searched
    fixed: dict[str, Var | None]  # SDP name -> its scheduling variable (None: constant), as given
    at_least: int | None  # without n: the largest a-parameter named in ``sdp`` (the search starts there)


def _structure_choice(options: IdentifyOptions, signal_names: tuple[str, ...]) -> _StructureChoice:
    """The structure options checked: n and delay integers >= 1, the fixed states known and causal."""
    n, delay = options.n, options.delay
    for label, value in (("n", n), ("delay", delay)):
        if value is not None and (not isinstance(value, (int, np.integer)) or value < 1):
            raise UsageError(f"--{label}: expected an integer >= 1, got {value!r:.20}")
    fixed = fixed_states(options.sdp, signal_names)
    orders = _allowed(fixed, n, delay)
    return _StructureChoice(n, delay, fixed, None if n is not None or not orders else max(orders))


def fixed_states(sdp: SdpChoice | None, signal_names: Sequence[str] = ()) -> dict[str, Var | None]:
    """The scheduling variables ``sdp`` fixes, by SDP name; a ``UsageError`` for a bad or a repeated one."""
    signal_names = tuple(signal_names)
    fixed: dict[str, Var | None] = {}
    items = sdp.items() if isinstance(sdp, Mapping) else (parse_sdp(t, signal_names) for t in (sdp or ()))
    for name, state in items:
        if isinstance(state, str):
            name, state = parse_sdp(f"{name}={state}", signal_names)
        if state is not None and state[0] not in ("y", "u", *signal_names):
            raise UsageError(f"--sdp: {name}: unknown signal {state[0][:20]!r} (expected y, u or a declared signal)")
        if name in fixed:
            raise UsageError(f"--sdp: {name} given twice (expected each SDP at most once, got {_state_text(fixed[name])} "
                             f"and {_state_text(state)})")
        fixed[name] = state
    return fixed


def _state_text(state: Var | None) -> str:
    return "a constant" if state is None else f"{state[0]}[k-{state[1]}]"


def _allowed(fixed: dict[str, Var | None], n: int | None, delay: int | None) -> list[int]:
    """Check the fixed states' causality for a given delay; the orders m of the a_m named."""
    if delay is not None:
        for name, state in fixed.items():
            if state is None:
                continue
            if state[0] == "u" and state[1] < delay + 1:
                raise UsageError(f"--sdp: {name}: u[k-{state[1]}] is not causal for delay {delay} (expected u lag >= {delay + 1})")
            if state[0] not in ("y", "u") and state[1] < delay:
                raise UsageError(f"--sdp: {name}: {state[0]}[k-{state[1]}] is not causal (expected lag >= delay = {delay})")
    orders = [int(name[1:]) for name in fixed if name != "b"]
    if n is not None and orders and max(orders) > n:
        raise UsageError(f"--sdp: a{max(orders)} names more a-parameters than n (expected a1..a{n})")
    return orders


def identify(u: ArrayLike, y: ArrayLike, *, signals: Mapping[str, ArrayLike] | None = None, source: str = "<memory>",
             options: IdentifyOptions | None = None, progress: Report = silent,
             **keywords: Unpack[IdentifyKeywords]) -> Identification:
    """Identify an SDP model from u, y (and measured signals) and write its model file text.

    The options are :class:`~sdpgen.identification.options.IdentifyOptions`,
    given as ``options`` or as keywords of the same names (keywords win):
    ``n``, ``delay``, ``sdp``, ``name``, ``poles``, ``kind`` (the estimator,
    a name in :data:`~sdpgen.identification.estimators.ESTIMATORS`),
    ``detect_limits`` (look for an output saturation in y, :func:`output_limits`),
    ``y_min``/``y_max`` (force a limit on that side; they must not cut the record),
    ``sample_time`` and ``units`` (written into the file). The limits found
    or given are written into ``[model]`` and clamp every free run.
    ``progress(stage, done, total)`` is called as the work goes on (the command
    line shows it on a terminal); the default reports nothing.

    Raises
    ------
    SpecError
        Bad data (lengths, too few samples, non-finite values, a constant input),
        or a model that breaks a model file's rule.
    UsageError
        Bad options.
    """
    started = time.perf_counter()
    chosen = replace(options or IdentifyOptions(), **keywords)
    return _identify(checked_record(u, y, signals, source), chosen, started, progress)


def identify_log(log: Log, options: IdentifyOptions | None = None, progress: Report = silent,
                 **keywords: Unpack[IdentifyKeywords]) -> Identification:
    """:func:`identify` on a :class:`~sdpgen.identification.data.Log` (fields source, u, y, signals)."""
    return identify(log.u, log.y, signals=log.signals, source=log.source, options=options, progress=progress, **keywords)


def _identify(record: Log, options: IdentifyOptions, started: float, progress: Report) -> Identification:
    """The identification of the module docstring, on a checked record: fitted on it scaled (:mod:`.record`),
    written in its own units."""
    limits, detected = _limits(record.y, options)
    choice = _structure_choice(options, tuple(record.signals))
    scale = scaling(record)
    log = scale.record(record)
    ns, delays = ranges(choice.n, choice.delay)
    progress("checking the record's information about u", 0, 0)
    require_information(log, max(ns), delays, check_length(log, ns, delays, choice.fixed))
    fitting = Fitting(guarded(estimator(options.kind)), scale.limits(limits), progress)
    ranking = _ranking(log, choice, fitting)
    searched = time.perf_counter()
    chosen, score, finals = _final_choice(log, ranking, fitting)
    structure = chosen.structure
    progress("fitting the chosen structure on the whole record", 0, 0)
    estimate = fitting.estimator(log, structure, FitOptions())
    fitted = refine(estimate, log, limits=fitting.limits, report=progress)
    tables = replace(fitted, sdps=scale.tables(fitted.sdps))
    medians = {name: float(np.median(record.series(name))) for name in ("y", "u", *record.signals)}
    poles = parse_poles(options.poles) if isinstance(options.poles, str) else options.poles
    chosen_poles = [complex(p) for p in poles] if poles is not None else default_poles(structure, tables.sdps, medians)
    figures = _figures(log, estimate, fitted, chosen, score, fitting.limits)
    figures.update({key: figures[key] * scale.y for key in _RMSES})
    figures.update(seconds_search=searched - started, seconds=time.perf_counter() - started,
                   final_heldout=[{"structure": c.structure.label(), "heldout_rmse": value * scale.y} for value, c in finals],
                   y_min=limits[0], y_max=limits[1], y_min_detected=detected[0], y_max_detected=detected[1],
                   samples_at_y_min=_at(record.y, limits[0]), samples_at_y_max=_at(record.y, limits[1]))
    header = _header(record, structure, figures, poles is None, chosen_poles)
    text = model_file(record, tables, chosen_poles, limits, options, header)
    spec_from_mapping(tomllib.loads(text), source=f"model identified from {record.source}")  # it must read back
    ranking = [replace(c, criterion=c.criterion * scale.y, prediction_rmse=c.prediction_rmse * scale.y,
                       simulation_rmse=c.simulation_rmse * scale.y) for c in ranking]
    return Identification(text, structure, ranking, scale.curves(estimate.curves), tables.sdps, chosen_poles, figures, limits)


def _at(y: np.ndarray, limit: float | None) -> int:
    """How many samples of y sit exactly at ``limit`` (0 without one)."""
    return 0 if limit is None else int(np.count_nonzero(y == limit))


def _final_choice(log: Log, ranking: list[Candidate], fitting: Fitting) -> tuple[Candidate, float, list[tuple[float, Candidate]]]:
    """Of the best structure of each n, the one whose refined tables (fitted on the first part)
    simulate the held-out part best, with parsimony (module docstring)."""
    if len(ranking) == 1:
        return ranking[0], ranking[0].criterion, []
    y = log.y
    cut = split_point(len(y))
    head = log.head(cut)
    finals: list[Candidate] = []
    for candidate in ranking:  # the best of each n, so that parsimony has a choice
        if np.isfinite(candidate.criterion) and all(c.structure.n != candidate.structure.n for c in finals):
            finals.append(candidate)
    finals = finals[:FINAL_CANDIDATES] or ranking[:1]  # none finite: the refit says why (the guarded estimator)
    start = max(c.structure.start for c in finals)
    scores = []
    for candidate in finals:
        fitting.report("comparing the best structure of each n on held-out data", len(scores), len(finals))
        tables = refine(fitting.estimator(head, candidate.structure, FitOptions()), head, limits=fitting.limits)
        error = simulation_error(log, candidate.structure, tables.sdps, start, fitting.limits)[cut - start:]
        scores.append((float(np.sqrt(np.mean(error ** 2))), candidate))
    best = min(score for score, _ in scores)
    # parsimony for control: the smallest n (then the fewest parameters) within PARSIMONY of the best
    # or within NOISE_FLOOR * std(y) of it (differences a 40 dB measurement cannot tell apart)
    tolerance = max(PARSIMONY * best, NOISE_FLOOR * float(np.std(y[cut:])))
    near = [(score, c) for score, c in scores if score <= best + tolerance]
    score, chosen = min(near, key=lambda item: (item[1].structure.n, item[1].parameters, item[0]))
    return chosen, score, scores


def _ranking(log: Log, choice: _StructureChoice, fitting: Fitting) -> list[Candidate]:
    at_least = choice.at_least
    if at_least is not None and at_least > max(N_RANGE):
        raise UsageError(f"--sdp: a{at_least} needs --n (the search covers n = 1..{max(N_RANGE)})")
    ranking = search(log, fitting, n=choice.n, delay=choice.delay, fixed=choice.fixed)
    if at_least is not None:
        ranking = [c for c in ranking if c.structure.n >= at_least]
    ranking = [c for c in ranking if _causal(c.structure)]
    if not ranking:
        raise UsageError("--sdp: no structure of the search keeps the controller causal with these scheduling variables")
    return ranking


def _causal(structure: Structure) -> bool:
    for state in structure.states:
        if state is None:
            continue
        if state[0] == "u" and state[1] < structure.delay + 1:
            return False
        if state[0] not in ("y", "u") and state[1] < structure.delay:
            return False
    return True


def _figures(log: Log, estimate: SdpEstimate, tables: RefinedTables, chosen: Candidate, score: float,
             limits: OutputLimits) -> dict[str, Any]:
    y = log.y
    structure = estimate.structure
    L = structure.start
    simulated = free_run(structure, tables.sdps, [t.v[None, :] for t in tables.sdps], log, segments=(1, len(y)), limits=limits)[0, 0]
    error = simulated[L:] - y[L:]
    rt2 = 1.0 - float(np.var(error)) / max(float(np.var(y[L:])), 1e-300)
    return {
        "samples": int(len(y)), "heldout_rmse_stage_a": float(chosen.criterion), "heldout_rmse": float(score),
        "prediction_rmse": estimate.prediction_rmse, "simulation_rmse": tables.simulation_rmse,
        "simulation_rmse_stage_a": tables.initial_rmse, "rt2": rt2, "backfitting_iterations": estimate.iterations,
        "simulations": tables.evaluations, "table_values": int(sum(len(t.v) for t in tables.sdps)),
    }


def _header(log: Log, structure: Structure, figures: dict[str, Any], default: bool, poles: list[complex]) -> list[str]:
    rule = ("default design: all poles at the one real pole settling twice as fast as the model's dominant mode "
            "at its median operating point") if default else "poles given"
    limits = [f"{key} = {figures[key]!r} ({figures[f'samples_at_{key}']} samples at it)"
              for key in ("y_min", "y_max") if figures[key] is not None]
    return [
        f"identified by sdpgen identify from {log.source}: {log.samples} samples",
        *([f"output saturation: {', '.join(limits)}; the model's free run is clamped there"] if limits else []),
        f"structure: {structure.label()} (held-out simulation RMSE {figures['heldout_rmse']:.4g}; one-step RMSE {figures['prediction_rmse']:.4g})",
        f"free-run simulation RMSE {figures['simulation_rmse']:.4g} (stage (a) tables {figures['simulation_rmse_stage_a']:.4g}), "
        f"R_T^2 {figures['rt2']:.4f}",
        f"{rule}: {_default_pole_text(poles)}" if default else rule,
    ]


def _default_pole_text(poles: list[complex]) -> str:
    """``0.8463``, or ``0.5021 (3 poles; the other 149 at the origin, for conditioning)``."""
    at_origin = sum(1 for p in poles if p == 0)
    if not at_origin:
        return f"{poles[0].real:g}"
    return f"{poles[0].real:g} ({len(poles) - at_origin} poles; the other {at_origin} at the origin, for the conditioning of the design polynomial)"
