"""The fixed-point stage: a design lowered to an integer program, scaled, planned, and its twin."""

from .program import (
    FixedProgram,
    FixedTable,
    FixedTwin,
    Node,
    RangeReport,
    fixed_program,
    frac_bits,
    headroom_report,
    interval_ranges,
    interval_widening_bits,
    lower_design,
    plan_program,
    scale_program,
    to_integer,
    to_real,
    watching_twin,
)
from ..contract import SATURATED

__all__ = [
    "Node", "FixedTable", "FixedProgram", "FixedTwin",
    "lower_design", "scale_program", "plan_program", "fixed_program",
    "to_integer", "to_real", "frac_bits", "interval_ranges", "interval_widening_bits",
    "watching_twin", "headroom_report", "RangeReport", "SATURATED",
]
