"""The judgement of a closed-loop run: Theorem 2, the C against the reference controller (or the
fixed-point twin) on the run's own history, the one divergence rule, the excitation warnings."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable

import numpy as np

from ..compile import FixedController
from ..contract import FIXED_STATUS_FLAGS, SATURATED, SETTLING_FRACTION, STATUS_FLAGS, ControllerBase, numeric_resolution
from ..design.assignment import characteristic_polynomial
from ..fixedpoint import headroom_report, watching_twin
from ..pipeline import build
from ..sim import Plant, Trace, closed_loop, reference_controller, run_divergence, sdp_series, settling_samples, spec_tolerance
from ..spec import Spec
from .verdict import Failure, Verification

__all__ = ["verify", "verify_trace", "judge_run", "excitation_warnings", "failure_at", "abs_error", "max_abs"]


def max_abs(values: np.ndarray) -> float:
    if not np.all(np.isfinite(values)):
        return math.inf
    return float(np.max(np.abs(values))) if len(values) else 0.0


def _min_abs_finite(values: np.ndarray) -> float:
    finite = np.abs(values[np.isfinite(values)])
    return float(np.min(finite)) if len(finite) else math.nan


def abs_error(values: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """|values - reference| per sample, infinite where either is not finite."""
    with np.errstate(all="ignore"):
        error = np.abs(np.asarray(values, dtype=float) - np.asarray(reference, dtype=float))
    return np.where(np.isfinite(error), error, math.inf)


def _flag_names(status: int) -> tuple[str, ...]:
    return tuple(flag.name for flag in FIXED_STATUS_FLAGS if status & flag.value)




def failure_at(bound: str, violated: np.ndarray, measure: np.ndarray | None, limit: float | None, status: np.ndarray,
             worst: int | None = None, detail: str = "") -> Failure:
    """The failure of ``bound`` at the samples ``violated``; the worst is where ``measure`` is largest."""
    first = int(np.flatnonzero(violated)[0])
    if worst is None:
        worst = int(np.argmax(np.where(violated, measure, -math.inf))) if measure is not None else first
    return Failure(
        bound=bound,
        first_sample=first,
        worst_sample=worst,
        value=None if measure is None else float(measure[worst]),
        limit=limit,
        flags_at_first=_flag_names(int(status[first])),
        flags_at_worst=_flag_names(int(status[worst])),
        detail=detail,
    )


def _limit_warnings(trace: Trace) -> tuple[str, ...]:
    """The plant's output reached its saturation (``y_min``/``y_max`` of the simulated section):
    from there y is clamped and departs from the design response, so the Theorem-2 check fails."""
    section = trace.spec.plant or trace.spec.model
    label = "plant" if trace.spec.plant is not None else "model"
    found = []
    for key, hit in (("y_max", lambda v: trace.y >= v), ("y_min", lambda v: trace.y <= v)):
        value = getattr(section, key)
        if value is not None and len(trace.y) and np.any(hit(value)):
            first = int(np.flatnonzero(hit(value))[0])
            found.append(f"y reached {label}.{key} = {value!r} (the plant's output saturation) at sample {first}: from there y is "
                         "clamped and cannot follow the design response; keep the [simulation] reference inside the limits")
    return tuple(found)


def excitation_warnings(trace: Trace) -> tuple[str, ...]:
    """Why a run may test little: the reference never changes inside it (from the zero history the
    controller starts from), it moves by no more than y resolves at the run's magnitude
    (:func:`sdpgen.contract.numeric_resolution`) or, with the model as plant, than the y bound, or the
    run ends before the design response to the last reference step has settled within
    ``SETTLING_FRACTION`` (2 %) of that step."""
    r, steps = trace.r, len(trace.r)
    if steps == 0:
        return ("the run has no samples: nothing is tested",)
    spec = trace.spec
    y0 = spec.start[0]  # the controller starts at rest with r = y0 (zero history: 0)
    previous = np.concatenate([[y0], r[:-1]])
    changes = np.flatnonzero(r != previous)
    if len(changes) == 0:
        start = "the zero history" if spec.operating_point is None else "the operating point"
        return (
            f"the reference never changes inside the run (r = {y0:g} from {start} through sample {steps - 1}): "
            "nothing is excited and nothing is tested; make [simulation] steps longer than the first reference step",
        )
    small = _small_excursion(trace)
    if small:
        return small
    last = int(changes[-1])
    radius = max((abs(complex(pole)) for pole in spec.design.poles), default=0.0)
    order = len(spec.design.poles) + spec.model.delay
    decay = 0 if radius == 0.0 else 100_000 if radius >= 1.0 else math.ceil(math.log(1e-6) / math.log(radius))
    horizon = steps - last + order + min(4 * decay, 100_000)
    settle = settling_samples(characteristic_polynomial(spec.design.poles), spec.model.delay, SETTLING_FRACTION, horizon)
    if settle is not None and last + settle <= steps - 1:
        return ()
    when = "" if settle is None else f", at sample {last + settle}"
    return (
        f"the run ends at sample {steps - 1} before the design response to the reference step at sample {last} "
        f"has settled (within {100 * SETTLING_FRACTION:g} % of the step{when}): the loop is tested only in part; "
        "make [simulation] steps longer",
    )


def _small_excursion(trace: Trace) -> tuple[str, ...]:
    """The reference moves, but by no more than y resolves at the run's magnitude (or, with the model
    as plant, than the y bound, which a loop that never moved would then meet as well)."""
    spec = trace.spec
    y0 = spec.start[0]
    with np.errstate(all="ignore"):
        moves = np.abs(trace.r - y0)
    excursion = float(np.max(moves[np.isfinite(moves)], initial=0.0))
    magnitude = max(abs(y0), float(np.max(np.abs(trace.r[np.isfinite(trace.r)]), initial=0.0)))
    resolution = numeric_resolution(spec.codegen.real, magnitude)
    y_bound = spec_tolerance(spec) * max(1.0, float(np.max(np.abs(trace.r[np.isfinite(trace.r)]), initial=0.0)))
    what = f"the reference moves by at most {excursion:.3g} from {y0:g} (max |r - y0|)"
    if excursion <= resolution:
        return (f"{what}, within the numeric resolution of y at this magnitude ({resolution:.3g}): nothing is excited "
                "and nothing is tested; make the reference's steps larger",)
    if spec.plant is None and excursion <= y_bound:
        return (f"{what}, within the y bound ({y_bound:.3g}), which a loop that never moved would meet as well: "
                "Theorem 2 is tested only in part; make the reference's steps larger than the bound",)
    return ()


def _flag_counts(status: np.ndarray, real: str) -> tuple[tuple[str, int], ...]:
    flags = FIXED_STATUS_FLAGS if real == "fixed" else STATUS_FLAGS
    return tuple((flag.name, int(np.count_nonzero(status & flag.value))) for flag in flags)


def _judge(trace: Trace, u_error: np.ndarray, fixed: dict | None = None, saturation: np.ndarray | None = None) -> Verification:
    """The verdict and its figures from the per-sample |u_C - u_Py| (``u_error``); ``fixed`` holds the
    fixed-point figures (then the u bound is 0) and ``saturation`` the samples the C saturated at."""
    spec = trace.spec
    real = spec.codegen.real
    bound = spec_tolerance(spec)
    max_u = max_abs(trace.u)
    r_scale = max(1.0, max_abs(trace.r))
    y_error = abs_error(trace.y, trace.y_design)
    y_bound = bound * r_scale
    u_bound = 0.0 if fixed is not None else bound * max(1.0, max_u)
    status = trace.status if len(trace.status) == len(trace.y) else np.zeros(len(trace.y), dtype=np.int64)
    divergence = run_divergence(spec, trace.y, trace.u, trace.y_design, trace.r)
    failures = []
    if np.any(divergence.samples):  # the limit its first sample crossed: the absolute one, else the run's own scale
        failures.append(failure_at("divergence", divergence.samples, divergence.measure, divergence.limit(), status,
                                   detail="growing" if divergence.by_growth() else ""))
    extra = dict(fixed or {})
    if saturation is not None and np.any(saturation):
        sample = extra.get("saturated_sample")
        failure = failure_at("saturation", saturation, None, None, status, worst=sample, detail=extra.get("saturated_value", ""))
        extra["saturated_sample"] = failure.first_sample if sample is None else sample
        failures.append(failure)
    if spec.plant is None and not np.all(y_error <= y_bound):
        failures.append(failure_at("y", ~(y_error <= y_bound), y_error, y_bound, status))
    if not np.all(u_error <= u_bound):
        failures.append(failure_at("u", ~(u_error <= u_bound), u_error, u_bound, status))
    b_tau = sdp_series(spec, trace.y, trace.u, shift=spec.model.delay, signals=trace.signals)[:, -1]
    return Verification(
        name=spec.name,
        real=real,
        steps=len(trace.y),
        max_y_error=max_abs(y_error),
        y_bound=y_bound,
        r_scale=r_scale,
        max_u_error=max_abs(u_error),
        u_bound=u_bound,
        min_abs_b=_min_abs_finite(b_tau),
        max_abs_u=max_u,
        theorem2=spec.plant is None,
        diverged_at=failures[0].first_sample if failures and failures[0].bound == "divergence" else None,
        failures=tuple(failures),
        flag_counts=_flag_counts(status, real),
        warnings=excitation_warnings(trace) + _limit_warnings(trace),
        sample_time=spec.sample_time,
        **extra,
    )


def verify_trace(trace: Trace, u_reference: np.ndarray) -> Verification:
    """Judge a closed-loop run by Theorem 2 and by the reference controller's u on the same history
    (and by divergence); warn when the run does not excite the loop."""
    return _judge(trace, abs_error(trace.u, u_reference))


def verify(spec: Spec, workdir: str | Path | None = None, progress: Callable[..., None] | None = None) -> tuple[Verification, Trace]:
    """Build the controller, run it in closed loop against the model as plant, judge the run.

    The reference controller is replayed on the C run's own history. With an
    ``[operating_point]`` plant and controller start at rest there, and y is
    judged against the design response about it (y - y0 against
    D(1)/D(z^-1) (r - y0) delayed tau: Theorem 2 about the point).
    ``progress(stage, done=0, total=0)``, when given, hears of each stage
    and of the closed loop's samples (``sdpgen verify`` shows it on a terminal).
    """
    report = progress or (lambda stage, done=0, total=0: None)
    report("building the controller")
    controller = build(spec, workdir=workdir)
    trace = closed_loop(controller, Plant.from_model(spec), progress=lambda done, total: report("closed loop", done, total))
    return judge_run(spec, controller, trace, report), trace


def judge_run(spec: Spec, controller: ControllerBase, trace: Trace, report: Callable[..., None]) -> Verification:
    """A closed-loop run of ``controller`` judged: a fixed-point build against its bit-exact twin,
    a floating-point one against the reference controller, each replayed on the run's own history."""
    if spec.codegen.real == "fixed":
        report("replaying the run on the bit-exact twin")
        return _verify_fixed(controller, trace)
    report("replaying the run on the reference controller")
    u_reference = reference_controller(spec).replay(trace.y, trace.r, trace.u, signals=trace.signals)
    return verify_trace(trace, u_reference)


def _verify_fixed(controller: FixedController, trace: Trace) -> Verification:
    """The integer C against its bit-exact Python twin on the C run's own history.

    Both replay the run from ``NAME_init``'s state; u and the status flags must agree
    exactly (u_bound is 0). The twin also measures each variable's headroom.
    """
    spec = controller.spec
    u_c, flags_c = controller.replay(trace.y, trace.r, trace.u, signals=trace.signals, with_status=True)
    twin = watching_twin(spec, controller.program)
    u_twin, flags_twin = twin.replay(trace.y, trace.r, trace.u, signals=trace.signals, with_status=True)
    # the twin, and the C's own replay of its closed loop, must give the same u and flags exactly
    u_error = np.maximum(abs_error(u_c, u_twin), abs_error(u_c, trace.u))
    u_error[flags_c != flags_twin] = math.inf
    report = headroom_report(twin)
    saturation = (flags_c & SATURATED) != 0
    saturated = bool(np.any(saturation))
    fixed = {
        "min_headroom_bits": report.min_headroom_bits,
        "tightest": report.tightest,
        "saturated": saturated,
        # headroom_report may say which value saturated and when (read so as to work with and without)
        "saturated_value": str(getattr(report, "saturated_value", "") or "") if saturated else "",
        "saturated_sample": getattr(report, "saturated_sample", None) if saturated else None,
    }
    return _judge(trace, u_error, fixed=fixed, saturation=saturation)
