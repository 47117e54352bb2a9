"""Validation of a model file against a logged record: free-run simulation and one-step prediction.

The model simulated is the file's ``[model]`` section, the SDP model that
was identified and that the controller is designed from; a ``[plant]``
section (a stand-in for the process in closed-loop studies) is not used.

The free run starts from the first L measured outputs, where L is the
largest lag of y, u or a measured signal in the model, and at least n and
the delay (:func:`initial_samples`); from then on the recursion
y_k = -sum a_m{chi_k} y_{k-m} + b{chi_k} u_{k-delay} uses only its own
outputs, driven by the measured input and signals. The one-step prediction
evaluates the same recursion on the measured outputs. Both are compared
with the measured y over samples L ... N-1. With the section's output
limits ``y_min``/``y_max`` (the plant's saturation) every value of both is
clamped to them, as the model plant of a closed loop is. Expressions are evaluated with
C's floating-point semantics (:func:`sdpgen.expr.compile_numeric`): a
simulation that diverges goes on with infinities or NaN, which are counted
and reported, never raised.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..errors import SpecError, located
from ..expr import compile_numeric, signals_in
from ..spec import Spec, load_spec
from ..spec.schema import ModelSection
from .data import Log, float_vector, read_log
from .fit import Report, silent

__all__ = ["Validation", "validate", "simulate_open_loop", "predict_one_step", "initial_samples", "report_text"]

_REPORT_EVERY = 4096  # samples between progress reports


def initial_samples(spec: Spec) -> int:
    """L: the largest lag of y, u or a signal in the ``[model]`` SDPs, and at least n and the delay."""
    section = spec.model
    lags = [signal.lag for tree in (*section.a, section.b) for signal in signals_in(tree)]
    return max([section.n, section.delay, *lags])


def simulate_open_loop(spec: Spec, u: Sequence[float], y_init: Sequence[float],
                       signals: Mapping[str, Sequence[float]] | None = None) -> np.ndarray:
    """Free-run simulation of the spec's ``[model]`` driven by the input sequence ``u``.

    Returns y_0 ... y_{N-1} with N = len(u): the first L = len(y_init) values
    are ``y_init``, every later one the model's own output. L must be at
    least :func:`initial_samples` (the largest lag in the model, n and the
    delay). ``signals`` maps each measured signal the model declares to its
    N values. A diverging run continues with inf/NaN values.

    Raises
    ------
    SpecError
        ``y_init`` shorter than the model needs or longer than ``u``,
        missing or unknown signals, arrays of the wrong length or shape.
    """
    inputs, initial, measured = _arguments(spec, u, y_init, signals)
    y = np.empty(len(inputs))
    y[: len(initial)] = initial
    return _recursion(spec.model, inputs, y, measured, len(initial), free=True)


def predict_one_step(spec: Spec, u: Sequence[float], y: Sequence[float],
                     signals: Mapping[str, Sequence[float]] | None = None, start: int | None = None) -> np.ndarray:
    """The one-step-ahead prediction of the ``[model]`` from the measured ``y``: NaN before ``start`` (default L)."""
    begin = initial_samples(spec) if start is None else start
    outputs = float_vector(spec.source, "y", y)
    inputs, _, measured = _arguments(spec, u, outputs[:begin], signals)
    outputs = float_vector(spec.source, "y", outputs, len(inputs))
    return _recursion(spec.model, inputs, outputs, measured, begin, free=False)


def _arguments(spec: Spec, u: Any, y_init: Any, signals: Mapping[str, Any] | None) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """The checked inputs of a simulation: u, the initial outputs, the signals by name."""
    source = spec.source
    inputs = float_vector(source, "u", u)
    initial = float_vector(source, "y_init", y_init)
    needed = initial_samples(spec)
    if len(initial) < needed:
        raise SpecError(located(source, "y_init", (
            f"too few initial outputs (expected at least L = {needed}: the largest lag of y, u or a signal in the model, "
            f"n = {spec.model.n} and delay = {spec.model.delay}; got {len(initial)})"
        )))
    if len(initial) > len(inputs):
        raise SpecError(located(source, "y_init", f"longer than the input (expected at most len(u) = {len(inputs)} values, got {len(initial)})"))
    given = dict(signals or {})
    declared = spec.model.signals
    if set(given) != set(declared):
        raise SpecError(located(source, "signals", (
            f"expected exactly the model's measured signals ({', '.join(declared) or 'none'}), "
            f"got {', '.join(str(name)[:20] for name in given) or 'none'}"
        )))
    measured = {name: float_vector(source, f"signals[{name}]", given[name], len(inputs)) for name in declared}
    return inputs, initial, measured


def _recursion(section: ModelSection, u: np.ndarray, y: np.ndarray, signals: dict[str, np.ndarray], start: int,
               *, free: bool, report: Report = silent) -> np.ndarray:
    """y_k = -sum a_m{chi_k} y_{k-m} + b{chi_k} u_{k-delay} for k = start ... N-1.

    ``free``: each y_k is written into ``y`` and feeds the next samples (the
    free run); otherwise ``y`` is the measured record and the predictions are
    returned with NaN before ``start``.
    Every lag reaches back at most ``start`` samples, so no lookup leaves the record.
    """
    a: list[Callable[[Callable[[str, int], float]], float]] = [compile_numeric(tree) for tree in section.a]
    b = compile_numeric(section.b)
    delay = section.delay
    ys = y.tolist()
    us = u.tolist()
    values = {"y": ys, "u": us, **{name: array.tolist() for name, array in signals.items()}}
    results = ys if free else [math.nan] * len(us)
    now = [0]

    def lookup(name: str, lag: int) -> float:
        return values[name][now[0] - lag]

    stage = "free run" if free else "one-step prediction"
    for k in range(start, len(us)):
        if not k % _REPORT_EVERY:
            report(stage, k, len(us))
        now[0] = k
        total = -sum(f(lookup) * ys[k - m] for m, f in enumerate(a, start=1))
        total += b(lookup) * us[k - delay]
        results[k] = section.clamp(total)
    return np.array(results, dtype=float)


@dataclass(frozen=True, eq=False)
class Validation:
    """The figures of one model file against one record, and the series behind them.

    ``simulated`` and ``predicted`` have one value per sample of the log:
    ``simulated`` starts with the L measured outputs it was started from,
    ``predicted`` is NaN there. The figures are over samples L ... N-1.
    """

    model: str  # the model's name
    model_file: str  # the model file
    data: str  # the data file
    initial: int  # L, the measured samples that start the free run
    samples: int  # N - L, the samples compared
    simulation_rmse: float  # RMS of y - simulated over samples L ... N-1
    prediction_rmse: float  # RMS of y - predicted (one step ahead)
    rt2: float  # 1 - var(y - simulated) / var(y), variances about the mean (CAPTAIN's R_T^2)
    prediction_rt2: float  # 1 - var(y - predicted) / var(y)
    y_std: float  # the standard deviation of y over the same samples
    nonfinite: int  # samples where the free run is infinite or NaN (it diverged)
    first_nonfinite: int | None  # the first of them (0-based sample), None when there is none
    measured: np.ndarray  # y of the log
    simulated: np.ndarray
    predicted: np.ndarray
    u: np.ndarray

    @property
    def diverged(self) -> bool:
        """Whether the free run left the finite doubles."""
        return self.nonfinite > 0

    def as_dict(self) -> dict[str, Any]:
        """The figures as a JSON-safe dict (non-finite numbers become None)."""

        def number(value: float) -> float | None:
            return float(value) if math.isfinite(value) else None

        return {
            "model": self.model, "model_file": self.model_file, "data": self.data,
            "initial_samples": self.initial, "samples": self.samples,
            "simulation_rmse": number(self.simulation_rmse), "prediction_rmse": number(self.prediction_rmse),
            "rt2": number(self.rt2), "prediction_rt2": number(self.prediction_rt2), "y_std": number(self.y_std),
            "nonfinite_samples": self.nonfinite, "first_nonfinite_sample": self.first_nonfinite,
        }


def validate(spec: Spec | str | Path, log: Log | str | Path, progress: Report = silent) -> Validation:
    """Judge the model file's ``[model]`` against a record by free-run simulation and one-step prediction.

    ``spec`` is a loaded model or a model-file path, ``log`` a :class:`Log`
    or a CSV path (read with the model's measured signals); ``progress(stage,
    done, total)`` is called every few thousand samples (the command line shows
    it on a terminal). The free run
    starts from the first L measured outputs (:func:`initial_samples`);
    the figures are over samples L ... N-1, at least 2 of them.

    Raises
    ------
    SpecError
        An invalid model or data file, a log without the model's signals,
        or a log too short for the model.
    """
    model = spec if isinstance(spec, Spec) else load_spec(spec)
    record = log if isinstance(log, Log) else read_log(log, model.model.signals)
    missing = [name for name in model.model.signals if name not in record.signals]
    if missing:
        raise SpecError(located(record.source, "signals", f"the model {model.name} needs the measured signals {', '.join(missing)} (expected them in the log, got {', '.join(record.signals) or 'none'})"))
    start = initial_samples(model)
    if record.samples < start + 2:
        raise SpecError(located(record.source, "samples", (
            f"too few samples for the model {model.name} (expected at least L + 2 = {start + 2}: the first L = {start} "
            f"start the free run and at least 2 are compared; got {record.samples})"
        )))
    signals = {name: record.signals[name] for name in model.model.signals}
    inputs, initial, measured = _arguments(model, record.u, record.y[:start], signals)
    simulated = np.empty(len(inputs))
    simulated[:start] = initial
    simulated = _recursion(model.model, inputs, simulated, measured, start, free=True, report=progress)
    predicted = _recursion(model.model, inputs, np.array(record.y, dtype=float), measured, start, free=False, report=progress)
    y = record.y[start:]
    scale = _scale(y)  # squares of a y beyond 1e100 or below 1e-100 would overflow or lose their digits
    with np.errstate(all="ignore"):
        simulation_error = (y - simulated[start:]) / scale
        prediction_error = (y - predicted[start:]) / scale
        variance = float(np.var(y / scale))
        figures = {
            "simulation_rmse": float(np.sqrt(np.mean(simulation_error ** 2))) * scale,
            "prediction_rmse": float(np.sqrt(np.mean(prediction_error ** 2))) * scale,
            "rt2": _determination(simulation_error, variance),
            "prediction_rt2": _determination(prediction_error, variance),
        }
    bad = np.flatnonzero(~np.isfinite(simulated[start:]))
    return Validation(
        model=model.name, model_file=model.source, data=record.source, initial=start, samples=len(y),
        y_std=math.sqrt(variance) * scale, nonfinite=len(bad), first_nonfinite=int(bad[0]) + start if len(bad) else None,
        measured=record.y, simulated=simulated, predicted=predicted, u=record.u, **figures,
    )


def _scale(y: np.ndarray) -> float:
    """1, or for a y whose largest magnitude is beyond [1e-100, 1e100] the power of two near it (exact to divide by)."""
    largest = float(np.max(np.abs(y))) if len(y) else 0.0
    if largest == 0.0 or 1e-100 <= largest <= 1e100:
        return 1.0
    return math.ldexp(1.0, math.frexp(largest)[1])


def _determination(error: np.ndarray, variance: float) -> float:
    """1 - var(error) / var(y); NaN when y is constant or the error is not finite."""
    if not variance > 0.0 or not np.isfinite(error).all():
        return math.nan
    return 1.0 - float(np.var(error)) / variance


def report_text(validation: Validation) -> str:
    """The figures as ``sdpgen validate`` prints them."""

    def figure(value: float) -> str:
        return f"{value:.6g}" if math.isfinite(value) else "not finite"

    lines = [
        f"model    {validation.model} ({validation.model_file})",
        f"data     {validation.data}: {validation.initial + validation.samples} samples, the first L = {validation.initial} "
        f"start the free run, {validation.samples} compared",
        f"simulation RMSE           {figure(validation.simulation_rmse)}",
        f"one-step prediction RMSE  {figure(validation.prediction_rmse)}",
        f"R_T^2 (simulation)        {figure(validation.rt2)}",
        f"R^2 (one-step prediction) {figure(validation.prediction_rt2)}",
        f"std(y)                    {figure(validation.y_std)}",
    ]
    return "\n".join(lines) + "\n"
