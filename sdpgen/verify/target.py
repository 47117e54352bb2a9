"""Processor in the loop (``sdpgen verify --target``): the controller on an emulated Cortex-M core in
closed loop, judged as a host run is, and against the same C built for the host."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Callable

import numpy as np

from ..sim import Plant, Trace, closed_loop
from ..spec import Spec
from ..target import TargetController, mean_per_step, non_v6m, target_controllers
from .judge import abs_error, failure_at, judge_run, max_abs
from .verdict import Verification

__all__ = ["verify_on_target", "verify_target_controllers", "target_verification", "HOST_TOLERANCE"]

#: The two libm (newlib and glibc) differ by an ulp on some arguments, so not bit for bit.
HOST_TOLERANCE = 1e-5


def _silent(stage: str, done: int = 0, total: int = 0) -> None:
    """The progress callback when none is given."""


def verify_on_target(spec: Spec, target: str, optimization: str = "-Os", workdir: str | Path | None = None,
                     progress: Callable[..., None] | None = None) -> tuple[Verification, Trace]:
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
    progress : callable, optional
        ``progress(stage, done=0, total=0)`` hears of each stage (the builds, the two closed
        loops with their samples, the replay), as for :func:`sdpgen.verify.verify`.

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
    report = progress or _silent
    report(f"cross-compiling for {target} ({optimization}) and building the host driver")
    emulated, host = target_controllers(spec, target, optimization, workdir)
    return verify_target_controllers(spec, emulated, host, target, optimization, report)


def verify_target_controllers(spec: Spec, emulated: TargetController, host: TargetController, target: str,
                              optimization: str, progress: Callable[..., None] | None = None) -> tuple[Verification, Trace]:
    """:func:`verify_on_target` on controllers already built by :func:`sdpgen.target.target_controllers`
    (afterwards ``emulated.counts`` holds the run's step counts, e.g. for a function-by-function split)."""
    report = progress or _silent
    stage = f"closed loop on the emulated {target}"
    trace = closed_loop(emulated, Plant.from_model(spec), progress=lambda done, total: report(stage, done, total))
    counts = list(emulated.counts)
    host_trace = closed_loop(host, Plant.from_model(spec), progress=lambda done, total: report("closed loop of the host build", done, total))
    verification = judge_run(spec, emulated, trace, report)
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
        measure, bound = abs_error(trace.u, host.u), 0.0
        measure[trace.status != host.status] = math.inf  # a flag apart counts as a difference
    else:
        measure = abs_error(trace.u, host.u) / max(1.0, max_abs(host.u) if np.all(np.isfinite(host.u)) else 1.0)
        bound = HOST_TOLERANCE
        violated = ~(measure <= bound)
    failures = verification.failures
    if np.any(violated):
        failures = failures + (failure_at("host", violated, np.where(violated, np.maximum(measure, 0.0), 0.0), bound, status),)
    totals = np.array([count.total for count in counts], dtype=float)
    return replace(
        verification,
        target=target,
        optimization=optimization,
        instructions_mean=float(np.mean(totals)) if len(totals) else None,
        instructions_max=int(np.max(totals)) if len(totals) else None,
        instructions_by_library=tuple(mean_per_step(counts, "by_library").items()),
        host_u_difference=max_abs(measure) if len(measure) else 0.0,
        host_bound=bound,
        failures=failures,
        target_problems=problems,
    )
