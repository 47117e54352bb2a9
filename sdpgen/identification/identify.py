"""``identify``: from logged u, y (and measured signals) to a complete SDP model file.

Stage (a) (:mod:`.estimate`) on the structures of the search (:mod:`.search`);
stage (b) (:mod:`.tables`) on the best-ranked structure of each n (up to
FINAL_CANDIDATES = 4), fitted on the first 2/3 of the record; the one written
simulates the held-out last third best, with parsimony: the smallest n within
10 % of the best held-out simulation RMSE (or within 1 % of std(y)), refitted
on the whole record (control design needs a model that simulates well, and
stage (a) ranks with unrefined tables). Nothing the user wrote is evaluated as code:
``--sdp`` values go through the model file's expression parser.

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
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from ..errors import SpecError, UsageError
from ..expr import Signal, parse_expression
from ..spec import spec_from_mapping
from .estimate import KINDS, SdpCurve, Structure, backfit
from .model_text import default_poles, model_text
from .search import Candidate, search, simulation_error, split_point
from .tables import NO_LIMITS, Limits, TableSdp, free_run, refine

__all__ = ["Identification", "identify", "identify_log", "parse_sdp", "parse_poles", "output_limits", "FINAL_CANDIDATES"]

FINAL_CANDIDATES = 4
PARSIMONY = 0.1
NOISE_FLOOR = 0.01
MIN_SAMPLES = 30
SATURATION_FRACTION = 0.01
SATURATION_SAMPLES = 3
SATURATION_RATIO = 3.0

Var = tuple[str, int]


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
    limits: Limits = NO_LIMITS  # (y_min, y_max) written into [model]: the output saturation, None where there is none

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
            "ranking": [{"structure": c.structure.label(), "heldout_simulation_rmse": c.criterion,
                         "prediction_rmse": c.prediction_rmse, "parameters": c.parameters, "edf": c.edf}
                        for c in self.ranking],
            "sdps": [{"name": c.name, "state": None if c.state is None else f"{c.state[0]}[k-{c.state[1]}]",
                      "nvr": c.nvr, "edf": c.edf} for c in self.curves],
        }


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


def output_limits(y) -> Limits:
    """(y_min, y_max): the output saturation the record shows (module docstring), None on a side without one."""
    y = np.asarray(y, dtype=float).ravel()
    values, counts = np.unique(y, return_counts=True)
    needed = max(SATURATION_SAMPLES, SATURATION_FRACTION * len(y))

    if len(values) < 2:
        return NO_LIMITS
    most = float(np.max(counts[1:-1])) if len(values) > 2 else 0.0  # the most frequent value between the extremes

    def saturated(index: int) -> float | None:
        return float(values[index]) if counts[index] >= needed and counts[index] >= SATURATION_RATIO * most else None

    return saturated(0), saturated(len(values) - 1)


def _limits(y, detect: bool, y_min: float | None, y_max: float | None) -> tuple[Limits, Limits]:
    """(the limits used, the detected ones): forced values win over detected ones, each side on its own."""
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
    detected = output_limits(y) if detect else NO_LIMITS
    low = float(y_min) if y_min is not None else detected[0]
    high = float(y_max) if y_max is not None else detected[1]
    if low is not None and high is not None and not low < high:
        raise UsageError(f"--y-max: output limits out of order (expected y_max > y_min = {low!r}, got {high!r})")
    return (low, high), detected


def _check_data(u, y, signals) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    u = np.asarray(u, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if len(u) != len(y):
        raise SpecError(f"u and y differ in length (expected equal, got {len(u)} and {len(y)})")
    if len(y) < MIN_SAMPLES:
        raise SpecError(f"too few samples (expected at least {MIN_SAMPLES}, got {len(y)})")
    out = {}
    for name, values in (signals or {}).items():
        values = np.asarray(values, dtype=float).ravel()
        if len(values) != len(y):
            raise SpecError(f"signal {name} differs in length from y (expected {len(y)}, got {len(values)})")
        out[name] = values
    for name, values in (("u", u), ("y", y), *out.items()):
        if not np.all(np.isfinite(values)):
            raise SpecError(f"{name}: non-finite samples (expected finite numbers, got NaN or inf at sample {int(np.argmin(np.isfinite(values)))})")
    if np.ptp(u) <= 1e-12 * max(1.0, float(np.max(np.abs(u)))):
        raise SpecError("u does not excite the plant (expected a varying input, got a constant)")
    return u, y, out


def _fixed_states(sdp, signal_names) -> dict[str, Var]:
    fixed: dict[str, Var] = {}
    items = sdp.items() if isinstance(sdp, Mapping) else (parse_sdp(t, signal_names) for t in (sdp or ()))
    for name, state in items:
        if isinstance(state, str):
            name, state = parse_sdp(f"{name}={state}", signal_names)
        if state is not None and state[0] not in ("y", "u", *signal_names):
            raise UsageError(f"--sdp: {name}: unknown signal {state[0][:20]!r} (expected y, u or a declared signal)")
        fixed[name] = state
    return fixed


def _allowed(fixed: dict[str, Var], n: int | None, delay: int | None) -> tuple[int | None, list[int] | None]:
    """Check the fixed states' causality for a given delay."""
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
    return n, orders


def identify(u, y, *, signals: Mapping[str, Any] | None = None, n: int | None = None, delay: int | None = None,
             sdp: Mapping[str, Any] | Sequence[str] | None = None, name: str = "identified",
             poles: Sequence[complex] | str | None = None, source: str = "<memory>", kind: str = "RW",
             detect_limits: bool = True, y_min: float | None = None, y_max: float | None = None) -> Identification:
    """Identify an SDP model from u, y (and measured signals) and write its model file text.

    ``detect_limits`` looks for an output saturation in y (:func:`output_limits`);
    ``y_min``/``y_max`` force a limit on that side (they must not cut the record).
    The limits found or given are written into ``[model]`` and clamp every free run.
    """
    started = time.perf_counter()
    u, y, signals = _check_data(u, y, signals)
    limits, detected = _limits(y, detect_limits, y_min, y_max)
    if kind not in KINDS:
        raise UsageError(f"kind: expected one of {', '.join(KINDS)}, got {str(kind)[:20]!r}")
    for label, value in (("n", n), ("delay", delay)):
        if value is not None and (not isinstance(value, (int, np.integer)) or value < 1):
            raise UsageError(f"--{label}: expected an integer >= 1, got {value!r:.20}")
    fixed = _fixed_states(sdp, tuple(signals))
    _, orders = _allowed(fixed, n, delay)
    ns = None if n is not None or not orders else max(orders)
    ranking = _ranking(y, u, signals, n, delay, fixed, kind, ns, limits)
    searched = time.perf_counter()
    chosen, score, finals = _final_choice(y, u, signals, ranking, kind, limits)
    structure = chosen.structure
    stage_a = backfit(y, u, signals, structure, kind=kind)
    stage_b = refine(stage_a, y, u, signals, limits=limits)
    medians = {"y": float(np.median(y)), "u": float(np.median(u)), **{k: float(np.median(v)) for k, v in signals.items()}}
    if isinstance(poles, str):
        poles = parse_poles(poles)
    chosen_poles = [complex(p) for p in poles] if poles is not None else default_poles(structure, stage_b.sdps, medians)
    figures = _figures(y, u, signals, structure, stage_a, stage_b, chosen, score, limits)
    figures.update(seconds_search=searched - started, seconds=time.perf_counter() - started,
                   final_heldout=[{"structure": c.structure.label(), "heldout_rmse": value} for value, c in finals],
                   y_min=limits[0], y_max=limits[1], y_min_detected=detected[0], y_max_detected=detected[1],
                   samples_at_y_min=_at(y, limits[0]), samples_at_y_max=_at(y, limits[1]))
    header = _header(source, len(y), structure, figures, poles is None, chosen_poles)
    text = model_text(name=name, structure=structure, sdps=stage_b.sdps, poles=chosen_poles, y=y,
                      signal_levels={k: medians[k] for k in signals}, header=header, limits=limits)
    spec_from_mapping(tomllib.loads(text), source=f"model identified from {source}")  # it must read back
    return Identification(text, structure, ranking, stage_a.curves, stage_b.sdps, chosen_poles, figures, limits)


def _at(y: np.ndarray, limit: float | None) -> int:
    """How many samples of y sit exactly at ``limit`` (0 without one)."""
    return 0 if limit is None else int(np.count_nonzero(y == limit))


def _final_choice(y, u, signals, ranking, kind, limits=NO_LIMITS) -> tuple[Candidate, float, list[tuple[float, Candidate]]]:
    """Of the best structure of each n, the one whose refined tables (fitted on the first part)
    simulate the held-out part best, with parsimony (module docstring)."""
    if len(ranking) == 1:
        return ranking[0], ranking[0].criterion, []
    cut = split_point(len(y))
    head = {k: v[:cut] for k, v in signals.items()}
    finals: list[Candidate] = []
    for candidate in ranking:  # the best of each n, so that parsimony has a choice
        if all(c.structure.n != candidate.structure.n for c in finals):
            finals.append(candidate)
    finals = finals[:FINAL_CANDIDATES]
    start = max(c.structure.start for c in finals)
    scores = []
    for candidate in finals:
        stage_b = refine(backfit(y[:cut], u[:cut], head, candidate.structure, kind=kind), y[:cut], u[:cut], head, limits=limits)
        error = simulation_error(candidate.structure, stage_b.sdps, y, u, signals, start, limits)[cut - start:]
        scores.append((float(np.sqrt(np.mean(error ** 2))), candidate))
    best = min(score for score, _ in scores)
    # parsimony for control: the smallest n (then the fewest parameters) within PARSIMONY of the best
    # or within NOISE_FLOOR * std(y) of it (differences a 40 dB measurement cannot tell apart)
    tolerance = max(PARSIMONY * best, NOISE_FLOOR * float(np.std(y[cut:])))
    near = [(score, c) for score, c in scores if score <= best + tolerance]
    score, chosen = min(near, key=lambda item: (item[1].structure.n, item[1].parameters, item[0]))
    return chosen, score, scores


def identify_log(log, **options) -> Identification:
    """:func:`identify` on a :class:`~sdpgen.identification.data.Log` (fields source, u, y, signals)."""
    return identify(log.u, log.y, signals=log.signals, source=log.source, **options)


def _ranking(y, u, signals, n, delay, fixed, kind, at_least, limits=NO_LIMITS) -> list[Candidate]:
    if at_least is not None:
        from .search import N_RANGE
        if at_least > max(N_RANGE):
            raise UsageError(f"--sdp: a{at_least} needs --n (the search covers n = 1..{max(N_RANGE)})")
    ranking = search(y, u, signals, n=n, delay=delay, fixed=fixed, kind=kind, limits=limits)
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


def _figures(y, u, signals, structure, stage_a, stage_b, chosen, score, limits=NO_LIMITS) -> dict[str, Any]:
    L = structure.start
    simulated = free_run(structure, stage_b.sdps, [t.v[None, :] for t in stage_b.sdps], y, u, signals, (1, len(y)), limits=limits)[0, 0]
    error = simulated[L:] - y[L:]
    rt2 = 1.0 - float(np.var(error)) / max(float(np.var(y[L:])), 1e-300)
    return {
        "samples": int(len(y)), "heldout_rmse_stage_a": float(chosen.criterion), "heldout_rmse": float(score),
        "prediction_rmse": stage_a.prediction_rmse, "simulation_rmse": stage_b.simulation_rmse,
        "simulation_rmse_stage_a": stage_b.initial_rmse, "rt2": rt2, "backfitting_iterations": stage_a.iterations,
        "simulations": stage_b.evaluations, "table_values": int(sum(len(t.v) for t in stage_b.sdps)),
    }


def _header(source, samples, structure, figures, default, poles) -> list[str]:
    rule = ("default design: all poles at the one real pole settling twice as fast as the model's dominant mode "
            "at its median operating point") if default else "poles given"
    limits = [f"{key} = {figures[key]!r} ({figures[f'samples_at_{key}']} samples at it)"
              for key in ("y_min", "y_max") if figures[key] is not None]
    return [
        f"identified by sdpgen identify from {source}: {samples} samples",
        *([f"output saturation: {', '.join(limits)}; the model's free run is clamped there"] if limits else []),
        f"structure: {structure.label()} (held-out simulation RMSE {figures['heldout_rmse']:.4g}; one-step RMSE {figures['prediction_rmse']:.4g})",
        f"free-run simulation RMSE {figures['simulation_rmse']:.4g} (stage (a) tables {figures['simulation_rmse_stage_a']:.4g}), "
        f"R_T^2 {figures['rt2']:.4f}",
        f"{rule}: {poles[0].real:g}" if default else rule,
    ]
