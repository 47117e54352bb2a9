"""The firmware contract: what one controller step does, in which order, and what it reports.

Every implementation of a controller reads this module: the generated C
(floating point and fixed point), the bit-exact fixed-point twin, the scaling
run, :class:`~sdpgen.sim.controller.ControllerBase`, and the verification's
tolerances. The reference controller stays independent code (it is the
check) but takes its flag values from here.

One step (``NAME_step``), in order:

1. **condition** — a non-finite y becomes the model's one-step prediction
   (the last y if that is not finite either), a non-finite r the last valid
   r, a non-finite measured signal its last valid value (INPUT_FAULT);
2. **gains** — the SDPs at chi[k+tau] and the algebraic pole assignment;
3. **hold** — where |b_tau| < b_min the previous sample's gains are applied
   instead (GAINS_HELD, section 3.1 of the paper);
4. **law** — the incremental control law (general eq. 18), one division by
   b_tau; a non-finite u returns the last applied u (NUMERIC_FAULT);
5. **limits** — the rate limit from the last applied u, then the magnitude
   limit, which wins (RATE_LIMIT, U_LIMIT);
6. **commit** — histories shift, this sample's gains become the previous
   ones; a non-finite value never enters the state (NUMERIC_FAULT).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "STEP_ORDER", "StatusFlag", "STATUS_FLAGS", "FIXED_STATUS_FLAGS", "FLAG_VALUES",
    "U_LIMIT", "RATE_LIMIT", "GAINS_HELD", "INPUT_FAULT", "NUMERIC_FAULT", "SATURATED",
    "DOUBLE_TOLERANCE", "FLOAT_TOLERANCE", "FIXED_TOLERANCE", "DIVERGENCE_FACTOR", "SETTLING_FRACTION", "tolerance",
]

#: The stages of one step, in the order every implementation runs them.
STEP_ORDER = ("condition", "gains", "hold", "law", "limits", "commit")


@dataclass(frozen=True)
class StatusFlag:
    """One bit of ``NAME_status()``."""

    name: str  # the macro's suffix: NAME_STATUS_<name>
    value: int  # its bit
    meaning: str  # what the last step did when it is set (the header's comment)


#: Status bits of every build, in the order of the contract (not sticky: each step sets them anew).
STATUS_FLAGS: tuple[StatusFlag, ...] = (
    StatusFlag("U_LIMIT", 1, "u was clamped to [u_min, u_max]"),
    StatusFlag("RATE_LIMIT", 2, "the change of u was limited to du_max"),
    StatusFlag("GAINS_HELD", 4, "|b_tau| < b_min: the previous sample's gains were applied"),
    StatusFlag("INPUT_FAULT", 8, "a non-finite y, r (or applied u) was replaced"),
    StatusFlag("NUMERIC_FAULT", 16, "a non-finite intermediate: the last u was returned or a value kept"),
)

#: The fixed-point build's flags: every build's, and SATURATED.
FIXED_STATUS_FLAGS: tuple[StatusFlag, ...] = STATUS_FLAGS + (
    StatusFlag("SATURATED", 32, "a value reached the limit of its Q format (or a table's range) and was saturated"),
)

#: Every flag's value by name.
FLAG_VALUES: dict[str, int] = {flag.name: flag.value for flag in FIXED_STATUS_FLAGS}

U_LIMIT = FLAG_VALUES["U_LIMIT"]
RATE_LIMIT = FLAG_VALUES["RATE_LIMIT"]
GAINS_HELD = FLAG_VALUES["GAINS_HELD"]
INPUT_FAULT = FLAG_VALUES["INPUT_FAULT"]
NUMERIC_FAULT = FLAG_VALUES["NUMERIC_FAULT"]
SATURATED = FLAG_VALUES["SATURATED"]

#: Relative bound of verification for a double build: max |y - y_d| <= bound * max(1, max|r|).
DOUBLE_TOLERANCE = 1e-9
#: The same for a float build.
FLOAT_TOLERANCE = 1e-4
#: The default of ``[codegen.fixed] tolerance`` for the fixed-point build.
FIXED_TOLERANCE = 1e-3
#: A run diverged when |y - y_d| exceeds this many max(1, max|r|) (or is not finite).
DIVERGENCE_FACTOR = 10.0
#: verify warns when the run ends before the design response to the last reference step
#: stays within this fraction of the step (2 %).
SETTLING_FRACTION = 0.02


def tolerance(real: str) -> float:
    """Relative bound of verification: 1e-9 for double, 1e-4 for float (fixed point: ``[codegen.fixed] tolerance``)."""
    return DOUBLE_TOLERANCE if real == "double" else FLOAT_TOLERANCE
