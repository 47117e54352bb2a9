"""Verification: a closed loop through the generated C, judged by Theorem 2 and the reference controller.

A floating-point build is compared with the independent reference
controller replayed on the C run's own history; a fixed-point build with its
bit-exact twin. Either way the output must follow the design transfer
function (13) within the tolerance of :mod:`sdpgen.contract`. The report
text ``sdpgen verify`` prints is made here too.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .compile import FixedController
from .contract import SATURATED, tolerance
from .fixedpoint import headroom_report, watching_twin
from .pipeline import build
from .sim import Plant, Trace, closed_loop, reference_controller, sdp_series
from .spec import Spec

__all__ = ["Verification", "verify", "verify_trace", "report_text"]


def _max_abs(values: np.ndarray) -> float:
    if not np.all(np.isfinite(values)):
        return math.inf
    return float(np.max(np.abs(values))) if len(values) else 0.0


def _min_abs_finite(values: np.ndarray) -> float:
    finite = np.abs(values[np.isfinite(values)])
    return float(np.min(finite)) if len(finite) else math.nan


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

    @property
    def relative_y_error(self) -> float:
        """max |y - y_d| / max(1, max|r|)."""
        return self.max_y_error / self.r_scale

    @property
    def passed(self) -> bool:
        """The errors finite and within their bounds (a non-finite run never passes).

        With a mismatched ``[plant]`` Theorem 2 does not apply: only the C
        against the reference controller is judged, the deviation from the
        design is reported."""
        figures = (self.max_y_error, self.max_u_error, self.u_bound)
        if not all(math.isfinite(value) for value in figures):
            return False
        if self.max_u_error > self.u_bound or self.saturated:
            return False
        return not self.theorem2 or self.max_y_error <= self.y_bound

    def as_dict(self) -> dict[str, object]:
        """The figures as plain data; non-finite numbers become None (JSON null)."""

        def plain(value: float) -> float | None:
            return value if math.isfinite(value) else None

        return {
            "name": self.name,
            "real": self.real,
            "steps": self.steps,
            "max_abs_y_error": plain(self.max_y_error),
            "relative_y_error": plain(self.relative_y_error),
            "y_bound": plain(self.y_bound),
            "max_abs_u_error": plain(self.max_u_error),
            "u_bound": plain(self.u_bound),
            "min_abs_b_tau": plain(self.min_abs_b),
            "max_abs_u": plain(self.max_abs_u),
            "theorem2": self.theorem2,
            "min_headroom_bits": None if self.min_headroom_bits is None else plain(self.min_headroom_bits),
            "saturated": self.saturated,
            "passed": self.passed,
        }


def verify_trace(trace: Trace, u_reference: np.ndarray) -> Verification:
    """Judge a closed-loop run by Theorem 2 and by the reference controller's u on the same history."""
    spec = trace.spec
    bound = spec.codegen.fixed.tolerance if spec.codegen.real == "fixed" else tolerance(spec.codegen.real)
    max_u = _max_abs(trace.u)
    b_tau = sdp_series(spec, trace.y, trace.u, shift=spec.model.delay, signals=trace.signals)[:, -1]
    return Verification(
        name=spec.name,
        real=spec.codegen.real,
        steps=len(trace.y),
        max_y_error=_max_abs(trace.y - trace.y_design),
        y_bound=bound * max(1.0, _max_abs(trace.r)),
        r_scale=max(1.0, _max_abs(trace.r)),
        max_u_error=_max_abs(trace.u - u_reference),
        u_bound=bound * max(1.0, max_u),
        min_abs_b=_min_abs_finite(b_tau),
        max_abs_u=max_u,
        theorem2=spec.plant is None,
    )


def verify(spec: Spec, workdir: str | Path | None = None) -> tuple[Verification, Trace]:
    """Build the controller, run it in closed loop against the model as plant, judge the run.

    The reference controller is replayed on the C run's own history.
    """
    controller = build(spec, workdir=workdir)
    trace = closed_loop(controller, Plant.from_model(spec))
    if isinstance(controller, FixedController):
        return _verify_fixed(controller, trace), trace
    u_reference = reference_controller(spec).replay(trace.y, trace.r, trace.u, signals=trace.signals)
    return verify_trace(trace, u_reference), trace


def _verify_fixed(controller: FixedController, trace: Trace) -> Verification:
    """The integer C against its bit-exact Python twin on the C run's own history.

    Both replay the run from zero history; u and the status flags must agree
    exactly (u_bound is 0). The twin also measures each variable's headroom.
    """
    spec = controller.spec
    u_c, flags_c = controller.replay(trace.y, trace.r, trace.u, signals=trace.signals, with_status=True)
    twin = watching_twin(spec, controller.program)
    u_twin, flags_twin = twin.replay(trace.y, trace.r, trace.u, signals=trace.signals, with_status=True)
    # the twin, and the C's own replay of its closed loop, must give the same u and flags exactly
    deviation = float(np.max(np.abs(np.concatenate([u_c - u_twin, u_c - trace.u])))) if len(u_c) else 0.0
    mismatch = math.inf if not np.array_equal(flags_c, flags_twin) else deviation
    report = headroom_report(twin)
    verification = verify_trace(trace, u_twin)
    return dataclasses.replace(
        verification,
        max_u_error=mismatch,
        u_bound=0.0,
        min_headroom_bits=report.min_headroom_bits,
        tightest=report.tightest,
        saturated=bool(np.any(flags_c & SATURATED)),
    )


def report_text(verification: Verification) -> str:
    """What ``sdpgen verify`` prints: the verdict and its figures, one per line."""
    verdict = "PASS" if verification.passed else "FAIL (out of tolerance)"
    if verification.theorem2:
        deviation = f"  max |y - y_d|    = {verification.max_y_error:.3e}   (bound {verification.y_bound:.3e})\n"
    else:
        deviation = (
            f"  max |y - y_d|    = {verification.max_y_error:.3e}   "
            "(deviation from the design: the [plant] differs from the model, Theorem 2 is not claimed)\n"
        )
    return (
        f"{verification.name} ({verification.real}, {verification.steps} samples): {verdict}\n"
        + deviation
        + f"  max |u_C - u_Py| = {verification.max_u_error:.3e}   (bound {verification.u_bound:.3e})\n"
        f"  min |b_tau|      = {verification.min_abs_b:.6g}\n"
        f"  max |u|          = {verification.max_abs_u:.6g}\n"
        + _fixed_report_text(verification)
    )


def _fixed_report_text(verification: Verification) -> str:
    if verification.min_headroom_bits is None:
        return ""
    return (
        f"  relative error   = {verification.relative_y_error:.3e}   (max |y - y_d| / max(1, max|r|); tolerance {verification.y_bound / verification.r_scale:.3e})\n"
        f"  C = Python twin  : {'bit for bit' if verification.max_u_error == 0.0 else 'NO (see max |u_C - u_Py|)'}\n"
        f"  min headroom     = {verification.min_headroom_bits:.2f} bits ({verification.tightest})\n"
        f"  saturated        = {'yes: a value reached its format limit' if verification.saturated else 'no'}\n"
    )
