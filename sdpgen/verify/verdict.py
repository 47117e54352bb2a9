"""What a verification found: the figures, the violated bounds and the verdict, and the report text
``sdpgen verify`` prints (:func:`report_text`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..contract import DIVERGENCE_FACTOR, DIVERGENCE_GROWTH

__all__ = ["Failure", "Verification", "report_text", "BOUND_LABELS"]

BOUND_LABELS = {
    "divergence": "diverged",
    "saturation": "saturated",
    "y": "max |y - y_d|",
    "u": "max |u_C - u_Py|",
    "host": "max |u_target - u_host|",
}




def _plain(value: float | None) -> float | None:
    """A figure for JSON: non-finite numbers become None (null)."""
    return value if value is None or math.isfinite(value) else None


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
    detail: str = ""  # saturation: which value saturated, when known; divergence: "growing" for the relative test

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
        elif self.bound == "divergence" and self.detail == "growing":
            what = (f"diverged (|y - y_d| > {self.limit:.3e} = {DIVERGENCE_FACTOR:g} x the run's scale, and still growing, "
                    f"more than {DIVERGENCE_GROWTH:g} x per window over the run's last half)")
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
    diverged_at: int | None = None  # the first sample of divergence (contract.divergence), None if none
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
        """The loop diverged by :func:`sdpgen.contract.divergence` (y or u not finite, |y - y_d| far beyond
        max(1, max|r|), or large against the run's own scale and growing): a FAIL, whatever the plant."""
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
