"""Verification: a closed loop through the generated C, judged by Theorem 2 and the reference controller.

A floating-point build is compared with the independent reference
controller replayed on the C run's own history; a fixed-point build with its
bit-exact twin. Either way the output must follow the design transfer
function (13) within the tolerance of :mod:`sdpgen.contract`, and the loop
must not diverge (the rule Monte Carlo uses, whatever the plant). Each
violated bound is reported with its first and worst sample and the status
flags active then; a run that does not excite the loop is warned about. The
report text ``sdpgen verify`` prints is made here too.

:func:`verify_on_target` is the processor-in-the-loop mode (``sdpgen verify
--target``): the same closed loop with the controller running on an emulated
Cortex-M core (:mod:`sdpgen.target`), judged the same way, and also against
the same C built for the host (``gcc -O2 -ffp-contract=off``) in its own
closed loop: fixed point bit for bit, floating point within
:data:`HOST_TOLERANCE` relative; the instructions of every step are counted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np

from .compile import FixedController
from .contract import FIXED_STATUS_FLAGS, SATURATED, ControllerBase, SETTLING_FRACTION, STATUS_FLAGS, tolerance
from .design.assignment import characteristic_polynomial
from .fixedpoint import headroom_report, watching_twin
from .pipeline import build
from .sim import (
    Plant, Trace, closed_loop, divergence_limit, divergence_measure, reference_controller, sdp_series, settling_samples,
)
from .spec import Spec
from .target import TargetController, mean_per_step, non_v6m, target_controllers

__all__ = [
    "Verification", "Failure", "verify", "verify_trace", "verify_on_target", "verify_target_controllers", "target_verification",
    "report_text", "excitation_warnings", "HOST_TOLERANCE",
]

#: Target against host (floating point): max |u_target - u_host| / max(1, max|u_host|) in closed loop.
#: The two libm (newlib and glibc) differ by an ulp on some arguments, so not bit for bit.
HOST_TOLERANCE = 1e-5

#: What each bound of a :class:`Failure` is called in the report text.
BOUND_LABELS = {
    "divergence": "diverged",
    "saturation": "saturated",
    "y": "max |y - y_d|",
    "u": "max |u_C - u_Py|",
    "host": "max |u_target - u_host|",
}


def _max_abs(values: np.ndarray) -> float:
    if not np.all(np.isfinite(values)):
        return math.inf
    return float(np.max(np.abs(values))) if len(values) else 0.0


def _min_abs_finite(values: np.ndarray) -> float:
    finite = np.abs(values[np.isfinite(values)])
    return float(np.min(finite)) if len(finite) else math.nan


def _plain(value: float | None) -> float | None:
    """A figure for JSON: non-finite numbers become None (null)."""
    return value if value is None or math.isfinite(value) else None


def _error(values: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """|values - reference| per sample, infinite where either is not finite."""
    with np.errstate(all="ignore"):
        error = np.abs(np.asarray(values, dtype=float) - np.asarray(reference, dtype=float))
    return np.where(np.isfinite(error), error, math.inf)


def _flag_names(status: int) -> tuple[str, ...]:
    return tuple(flag.name for flag in FIXED_STATUS_FLAGS if status & flag.value)


@dataclass(frozen=True)
class Failure:
    """One violated bound of a run: where it was first and worst violated, and the flags active then."""

    bound: str  # "divergence", "saturation", "y" (Theorem 2) or "u" (C against the reference controller)
    first_sample: int
    worst_sample: int
    value: float | None  # the worst |y - y_d| or |u_C - u_Py| (None for saturation)
    limit: float | None  # the bound it broke (None for saturation)
    flags_at_first: tuple[str, ...]  # the controller's status flags at first_sample, by name
    flags_at_worst: tuple[str, ...]
    detail: str = ""  # saturation: which value saturated, when known

    def as_dict(self) -> dict[str, object]:
        return {
            "bound": self.bound,
            "first_sample": self.first_sample,
            "worst_sample": self.worst_sample,
            "value": _plain(self.value),
            "limit": _plain(self.limit),
            "flags_at_first": list(self.flags_at_first),
            "flags_at_worst": list(self.flags_at_worst),
            "detail": self.detail,
        }

    def text(self) -> str:
        """One report line: ``  failed           : <bound> ...``."""
        if self.bound == "saturation":
            what = f"saturated ({self.detail or 'a value reached its format limit'})"
        elif self.bound == "divergence":
            what = f"diverged (|y - y_d| > {self.limit:.3e}, or y or u not finite)"
        else:
            what = f"{BOUND_LABELS[self.bound]} > {self.limit:.3e}"
        worst = "" if self.value is None else f" = {self.value:.3e}"
        return (
            f"  failed           : {what}: first at sample {self.first_sample} (flags: {', '.join(self.flags_at_first) or 'none'}), "
            f"worst at sample {self.worst_sample}{worst} (flags: {', '.join(self.flags_at_worst) or 'none'})\n"
        )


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
    diverged_at: int | None = None  # the first sample of divergence (contract.DIVERGENCE_FACTOR), None if none
    saturated_value: str = ""  # fixed point: which value saturated, when the twin says ("" otherwise)
    saturated_sample: int | None = None  # fixed point: at which sample (the first flagged one if the twin does not say)
    failures: tuple[Failure, ...] = ()  # every violated bound, divergence first
    flag_counts: tuple[tuple[str, int], ...] = ()  # samples with each status flag set, in the contract's order
    warnings: tuple[str, ...] = ()  # why the run may test little (see excitation_warnings)
    sample_time: float | None = None  # seconds per sample from the model file (None: not given)
    # processor in the loop (verify_on_target); empty or None for a host run
    target: str = ""  # the emulated core, e.g. "cortex-m4f"
    optimization: str = ""  # the cross compiler's -Os or -O2
    instructions_mean: float | None = None  # instructions per NAME_step on the target, callees included
    instructions_max: int | None = None
    instructions_by_library: tuple[tuple[str, float], ...] = ()  # mean per step: controller, libgcc, libm, libc
    host_u_difference: float | None = None  # max |u_target - u_host| (float: over max(1, max|u_host|)); 0 = bit for bit
    host_bound: float | None = None  # its bound (0 for fixed point: bit for bit, u and flags)
    target_problems: tuple[str, ...] = ()  # the image broke the core's rules (ARMv6-M: a Thumb-2 encoding executed)

    @property
    def relative_y_error(self) -> float:
        """max |y - y_d| / max(1, max|r|)."""
        return self.max_y_error / self.r_scale

    @property
    def diverged(self) -> bool:
        """y or u not finite, or |y - y_d| > DIVERGENCE_FACTOR max(1, max|r|) somewhere: a FAIL, whatever the plant."""
        return self.diverged_at is not None

    @property
    def passed(self) -> bool:
        """The errors finite and within their bounds, and no divergence (a non-finite run never passes).

        With a mismatched ``[plant]`` Theorem 2 does not apply: only the C
        against the reference controller (and divergence) is judged, the
        deviation from the design is reported."""
        figures = (self.max_y_error, self.max_u_error, self.u_bound)
        if not all(math.isfinite(value) for value in figures):
            return False
        if self.max_u_error > self.u_bound or self.saturated or self.diverged or self.target_problems:
            return False
        if any(failure.bound == "host" for failure in self.failures):
            return False
        return not self.theorem2 or self.max_y_error <= self.y_bound

    @property
    def verdict(self) -> str:
        """``PASS``, ``FAIL (diverged at sample k)``, ``FAIL (saturated: <value> at sample k)``
        or ``FAIL (out of tolerance: <bound>)``."""
        if self.passed:
            return "PASS"
        if self.diverged:
            return f"FAIL (diverged at sample {self.diverged_at})"
        if self.saturated:
            value = self.saturated_value or "a value reached its format limit"
            return f"FAIL (saturated: {value} at sample {self.saturated_sample})"
        if self.target_problems:
            return f"FAIL (target: {self.target_problems[0]})"
        bounds = [BOUND_LABELS[failure.bound] for failure in self.failures if failure.bound in ("y", "u", "host")]
        return f"FAIL (out of tolerance: {', '.join(bounds)})" if bounds else "FAIL (out of tolerance)"

    def as_dict(self) -> dict[str, object]:
        """The figures as plain data; non-finite numbers become None (JSON null). A target run adds
        ``target``, ``optimization``, ``instructions_mean``, ``instructions_max``,
        ``instructions_by_library``, ``host_u_difference``, ``host_bound`` and ``target_problems``."""
        figures = self._figures()
        if self.target:
            figures.update({
                "target": self.target,
                "optimization": self.optimization,
                "instructions_mean": _plain(self.instructions_mean),
                "instructions_max": self.instructions_max,
                "instructions_by_library": {name: _plain(value) for name, value in self.instructions_by_library},
                "host_u_difference": _plain(self.host_u_difference),
                "host_bound": _plain(self.host_bound),
                "target_problems": list(self.target_problems),
            })
        return figures

    def _figures(self) -> dict[str, object]:
        return {
            "name": self.name,
            "real": self.real,
            "steps": self.steps,
            "max_abs_y_error": _plain(self.max_y_error),
            "relative_y_error": _plain(self.relative_y_error),
            "y_bound": _plain(self.y_bound),
            "max_abs_u_error": _plain(self.max_u_error),
            "u_bound": _plain(self.u_bound),
            "min_abs_b_tau": _plain(self.min_abs_b),
            "max_abs_u": _plain(self.max_abs_u),
            "theorem2": self.theorem2,
            "min_headroom_bits": _plain(self.min_headroom_bits),
            "saturated": self.saturated,
            "saturated_value": self.saturated_value,
            "saturated_sample": self.saturated_sample,
            "diverged": self.diverged,
            "diverged_at": self.diverged_at,
            "failures": [failure.as_dict() for failure in self.failures],
            "flag_counts": dict(self.flag_counts),
            "warnings": list(self.warnings),
            "verdict": self.verdict,
            "passed": self.passed,
            "sample_time": self.sample_time,
        }


def _failure(bound: str, violated: np.ndarray, measure: np.ndarray | None, limit: float | None, status: np.ndarray,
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
    controller starts from), or the run ends before the design response to the last reference step
    has settled within ``SETTLING_FRACTION`` (2 %) of that step."""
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


def _flag_counts(status: np.ndarray, real: str) -> tuple[tuple[str, int], ...]:
    flags = FIXED_STATUS_FLAGS if real == "fixed" else STATUS_FLAGS
    return tuple((flag.name, int(np.count_nonzero(status & flag.value))) for flag in flags)


def _judge(trace: Trace, u_error: np.ndarray, fixed: dict | None = None, saturation: np.ndarray | None = None) -> Verification:
    """The verdict and its figures from the per-sample |u_C - u_Py| (``u_error``); ``fixed`` holds the
    fixed-point figures (then the u bound is 0) and ``saturation`` the samples the C saturated at."""
    spec = trace.spec
    real = spec.codegen.real
    bound = spec.codegen.fixed.tolerance if real == "fixed" else tolerance(real)
    max_u = _max_abs(trace.u)
    r_scale = max(1.0, _max_abs(trace.r))
    y_error = _error(trace.y, trace.y_design)
    y_bound = bound * r_scale
    u_bound = 0.0 if fixed is not None else bound * max(1.0, max_u)
    status = trace.status if len(trace.status) == len(trace.y) else np.zeros(len(trace.y), dtype=np.int64)
    measure = divergence_measure(trace.y, trace.u, trace.y_design)
    limit = divergence_limit(trace.r)
    failures = []
    if np.any(measure > limit):
        failures.append(_failure("divergence", measure > limit, measure, limit, status))
    extra = dict(fixed or {})
    if saturation is not None and np.any(saturation):
        sample = extra.get("saturated_sample")
        failure = _failure("saturation", saturation, None, None, status, worst=sample, detail=extra.get("saturated_value", ""))
        extra["saturated_sample"] = failure.first_sample if sample is None else sample
        failures.append(failure)
    if spec.plant is None and not np.all(y_error <= y_bound):
        failures.append(_failure("y", ~(y_error <= y_bound), y_error, y_bound, status))
    if not np.all(u_error <= u_bound):
        failures.append(_failure("u", ~(u_error <= u_bound), u_error, u_bound, status))
    b_tau = sdp_series(spec, trace.y, trace.u, shift=spec.model.delay, signals=trace.signals)[:, -1]
    return Verification(
        name=spec.name,
        real=real,
        steps=len(trace.y),
        max_y_error=_max_abs(y_error),
        y_bound=y_bound,
        r_scale=r_scale,
        max_u_error=_max_abs(u_error),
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
    return _judge(trace, _error(trace.u, u_reference))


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
    return _judge_run(spec, controller, trace, report), trace


def _judge_run(spec: Spec, controller: ControllerBase, trace: Trace, report: Callable[..., None]) -> Verification:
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
    u_error = np.maximum(_error(u_c, u_twin), _error(u_c, trace.u))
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


def verify_on_target(spec: Spec, target: str, optimization: str = "-Os",
                     workdir: str | Path | None = None) -> tuple[Verification, Trace]:
    """Processor in the loop: the controller on an emulated Cortex-M core in closed loop with the
    model as plant, judged as :func:`verify` judges a host run, and against the host build.

    The target's run is judged by Theorem 2 and by the reference controller replayed on its
    history (fixed point: by the bit-exact twin, and the target's own replay); the same driver
    built for the host with ``gcc -O2 -ffp-contract=off`` runs its own closed loop, and the two
    u sequences must agree: bit for bit (u and status flags) in fixed point, within
    :data:`HOST_TOLERANCE` relative in floating point. On ARMv6-M every executed instruction
    must be a v6-M encoding.

    Parameters
    ----------
    spec, target, optimization, workdir
        As for :func:`sdpgen.target.target_controllers`, which builds the two controllers.

    Returns
    -------
    (Verification, Trace)
        The verdict with the target figures, and the target's closed-loop run.

    Raises
    ------
    UsageError
        If the target is unknown, or unicorn, pyelftools or the cross compiler is missing.
    BuildError
        If a compiler fails.
    """
    emulated, host = target_controllers(spec, target, optimization, workdir)
    return verify_target_controllers(spec, emulated, host, target, optimization)


def verify_target_controllers(spec: Spec, emulated: TargetController, host: TargetController, target: str,
                              optimization: str) -> tuple[Verification, Trace]:
    """:func:`verify_on_target` on controllers already built by :func:`sdpgen.target.target_controllers`
    (afterwards ``emulated.counts`` holds the run's step counts, e.g. for a function-by-function split)."""
    trace = closed_loop(emulated, Plant.from_model(spec))
    counts = list(emulated.counts)
    host_trace = closed_loop(host, Plant.from_model(spec))
    verification = _judge_run(spec, emulated, trace, lambda stage, done=0, total=0: None)
    problems = ()
    if emulated.firmware.core.v6m:
        wrong = non_v6m(emulated.firmware, emulated.backend.total_executed)
        if wrong:
            problems = (f"{len(wrong)} executed instructions are not ARMv6-M, first {wrong[0][1]} at {wrong[0][0]:#x}",)
    return target_verification(verification, trace, host_trace, counts, target, optimization, problems), trace


def target_verification(verification: Verification, trace: Trace, host: Trace, counts: list, target: str, optimization: str,
                        problems: tuple[str, ...]) -> Verification:
    """``verification`` of the target's run with the target's figures and its comparison with the host run added.

    Parameters
    ----------
    verification : Verification
        The target's run judged as :func:`verify` judges a host run.
    trace, host : Trace
        The target's closed-loop run and the host build's.
    counts : list
        The instruction counts of each step (:class:`sdpgen.target.StepCount`).
    target, optimization : str
        The core and the cross compiler's optimisation, for the report.
    problems : tuple of str
        Further failures of the run (executed instructions outside ARMv6-M).
    """
    status = trace.status
    if verification.real == "fixed":
        violated = (trace.u != host.u) | (trace.status != host.status)
        measure, bound = _error(trace.u, host.u), 0.0
        measure[trace.status != host.status] = math.inf  # a flag apart counts as a difference
    else:
        measure = _error(trace.u, host.u) / max(1.0, _max_abs(host.u) if np.all(np.isfinite(host.u)) else 1.0)
        bound = HOST_TOLERANCE
        violated = ~(measure <= bound)
    failures = verification.failures
    if np.any(violated):
        failures = failures + (_failure("host", violated, np.where(violated, np.maximum(measure, 0.0), 0.0), bound, status),)
    totals = np.array([count.total for count in counts], dtype=float)
    return replace(
        verification,
        target=target,
        optimization=optimization,
        instructions_mean=float(np.mean(totals)) if len(totals) else None,
        instructions_max=int(np.max(totals)) if len(totals) else None,
        instructions_by_library=tuple(mean_per_step(counts, "by_library").items()),
        host_u_difference=_max_abs(measure) if len(measure) else 0.0,
        host_bound=bound,
        failures=failures,
        target_problems=problems,
    )


def report_text(verification: Verification) -> str:
    """What ``sdpgen verify`` prints: the verdict and its figures, one per line; then the status flags
    counted over the run, and each violated bound with its first and worst sample."""
    if verification.theorem2:
        deviation = f"  max |y - y_d|    = {verification.max_y_error:.3e}   (bound {verification.y_bound:.3e})\n"
    else:
        deviation = (
            f"  max |y - y_d|    = {verification.max_y_error:.3e}   "
            "(deviation from the design: the [plant] differs from the model, Theorem 2 is not claimed)\n"
        )
    counts = ", ".join(
        f"{name} {count}" + (" samples" if index == 0 else "") for index, (name, count) in enumerate(verification.flag_counts)
    )
    return (
        f"{verification.name} ({verification.real}, {verification.steps} samples): {verification.verdict}\n"
        + _sample_time_text(verification)
        + deviation
        + f"  max |u_C - u_Py| = {verification.max_u_error:.3e}   (bound {verification.u_bound:.3e})\n"
        f"  min |b_tau|      = {verification.min_abs_b:.6g}\n"
        f"  max |u|          = {verification.max_abs_u:.6g}\n"
        + _fixed_report_text(verification)
        + _target_report_text(verification)
        + (f"  status flags     = {counts}\n" if counts else "")
        + "".join(failure.text() for failure in verification.failures)
    )


def _sample_time_text(verification: Verification) -> str:
    if verification.sample_time is None:
        return ""
    duration = verification.steps * verification.sample_time
    return f"  sample time      = {verification.sample_time!r} s   ({verification.steps} samples = {duration:.6g} s)\n"


def _fixed_report_text(verification: Verification) -> str:
    if verification.min_headroom_bits is None:
        return ""
    if verification.saturated:
        where = f" at sample {verification.saturated_sample}" if verification.saturated_sample is not None else ""
        saturated = f"yes: {verification.saturated_value or 'a value reached its format limit'}{where}"
    else:
        saturated = "no"
    return (
        f"  relative error   = {verification.relative_y_error:.3e}   (max |y - y_d| / max(1, max|r|); tolerance {verification.y_bound / verification.r_scale:.3e})\n"
        f"  C = Python twin  : {'bit for bit' if verification.max_u_error == 0.0 else 'NO (see max |u_C - u_Py|)'}\n"
        f"  min headroom     = {verification.min_headroom_bits:.2f} bits ({verification.tightest})\n"
        f"  saturated        = {saturated}\n"
    )


def _target_report_text(verification: Verification) -> str:
    if not verification.target:
        return ""
    if verification.host_bound == 0.0:
        agreement = "bit for bit (u and status flags)" if verification.host_u_difference == 0.0 else "NO (see the failure below)"
        host = f"  target = host C  : {agreement}\n"
    else:
        host = (
            f"  max |u_target - u_host| / max(1, max|u_host|) = {verification.host_u_difference:.3e}   "
            f"(bound {verification.host_bound:.0e}; host gcc -O2 -ffp-contract=off, closed loop)\n"
        )
    split = ", ".join(f"{name} {value:.1f}" for name, value in verification.instructions_by_library)
    mean = "n/a" if verification.instructions_mean is None else f"{verification.instructions_mean:.1f}"
    return (
        f"  target           = {verification.target} ({verification.optimization}, emulated by Unicorn)\n"
        + host
        + f"  instructions     = {mean} per step (max {verification.instructions_max}; {split})\n"
        + "".join(f"  target problem   : {problem}\n" for problem in verification.target_problems)
    )
