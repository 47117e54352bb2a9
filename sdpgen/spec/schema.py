"""The model file's schema: frozen dataclasses with defaults, one comment per field.

This is the one home of the model file's shape. :mod:`sdpgen.spec.load`
reads a file into these classes after validating it; nothing else builds
them from user data.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field, replace

from ..contract import FIXED_TOLERANCE
from ..errors import SpecError, located
from ..expr import Expr

__all__ = [
    "REAL_TYPES", "FIXED_WORDS", "ROUNDING_MODES", "MIN_TABLE_SIZE", "MAX_TABLE_SIZE", "FUTURE_OUTPUTS",
    "FORMAT_VERSIONS", "MAX_STEPS", "MAX_MONTECARLO_RUNS", "MAX_MODEL_FILE", "MAX_TABLE_FILE",
    "MAX_DATA_FILE", "MAX_CELL", "MAX_UNIT", "MAX_SAMPLES", "MAX_SAMPLE_TIME",
    "ModelSection", "DesignSection", "FixedSection", "CodegenSection", "SimulationSection", "Spec", "with_real",
    "OperatingPointSection",
]

REAL_TYPES = ("double", "float", "fixed")
FIXED_WORDS = (16, 32)
ROUNDING_MODES = ("nearest", "floor")
MIN_TABLE_SIZE, MAX_TABLE_SIZE = 9, 65537
FUTURE_OUTPUTS = ("error", "design", "model")
FORMAT_VERSIONS = (1,)
MAX_STEPS = 10_000_000
MAX_MONTECARLO_RUNS = 10_000
MAX_MODEL_FILE = 1 << 20  # bytes: a model file is at most 1 MiB
MAX_TABLE_FILE = 4 << 20  # bytes: a table file is at most 4 MiB
MAX_DATA_FILE = 64 << 20  # bytes: a data file (a CSV log for identify and validate) is at most 64 MiB
MAX_CELL = 128 << 10  # characters of one cell of a table file or a data log, in any column (csv's default limit)
MAX_UNIT = 32  # characters of a [units] entry
# The most samples anything counts: a verification run's steps, or the rows of a data log (fewer than its bytes).
MAX_SAMPLES = max(MAX_STEPS, MAX_DATA_FILE)
# The largest sample_time: the time k * sample_time of every sample k up to MAX_SAMPLES is a finite double
# (MAX_SAMPLES is a power of two, so this quotient is exact), about 2.68e300 s.
MAX_SAMPLE_TIME = sys.float_info.max / MAX_SAMPLES


@dataclass(frozen=True)
class ModelSection:
    """``[model]``: the SDP model y_k = -sum a_m{chi_k} y_{k-m} + b{chi_k} u_{k-tau}."""

    n: int  # number of a-parameters (output lags), >= 1
    delay: int  # pure time delay tau in samples, >= 1
    a: tuple[Expr, ...]  # a_1 .. a_n as expression trees
    b: Expr  # b_tau as an expression tree
    a_text: tuple[str, ...] = ()  # a_1 .. a_n as written, for messages and `show`
    b_text: str = ""  # b_tau as written
    signals: tuple[str, ...] = ()  # declared measured scheduling signals, usable as name[k-L]
    y_min: float | None = None  # output saturation: a simulated y below it is clamped to it (None: no limit)
    y_max: float | None = None  # output saturation: a simulated y above it is clamped to it (None: no limit)

    def clamp(self, y: float) -> float:
        """``y`` clamped to [y_min, y_max], the section's output limits (NaN stays NaN)."""
        if self.y_max is not None and y > self.y_max:
            return self.y_max
        if self.y_min is not None and y < self.y_min:
            return self.y_min
        return y


@dataclass(frozen=True)
class DesignSection:
    """``[design]``: the closed-loop poles."""

    poles: tuple[complex, ...]  # exactly n + delay poles, |p| < 1, complex ones in conjugate pairs
    future_outputs: str = "error"  # y lags < delay: "error", "design" (y_d as the paper) or "model" (SDP prediction)


@dataclass(frozen=True)
class FixedSection:
    """``[codegen.fixed]``: the integer controller of ``real = "fixed"``."""

    word: int = 32  # bits of every stored value and result (16 or 32); intermediates use twice as many
    rounding: str = "nearest"  # "nearest" (shifts round half up, divisions half away from zero) or "floor"
    headroom: float = 2.0  # factor >= 1 on the ranges observed in the verification run
    ranges: tuple[tuple[str, tuple[float, float]], ...] = ()  # explicit (signal, (min, max)) for y, r, u and measured signals
    table_size: int = 257  # at most this many entries per lookup table replacing a transcendental function
    tolerance: float = FIXED_TOLERANCE  # verify passes when max |y - y_d| <= tolerance * max(1, max|r|)
    montecarlo_runs: int = 0  # perturbed-plant runs whose ranges the formats also cover (diverged runs ignored)
    montecarlo_spread: float = 0.1  # their uniform relative spread of each plant coefficient
    montecarlo_noise: float = 0.0  # their measurement noise (standard deviation)
    montecarlo_seed: int = 0  # their random seed (same seed, same formats)

    def range_of(self, signal: str) -> tuple[float, float] | None:
        """The explicit range of ``signal``, or None to use the observed one."""
        return dict(self.ranges).get(signal)


@dataclass(frozen=True)
class CodegenSection:
    """``[codegen]``: options of the generated C."""

    real: str = "double"  # NAME_real: "double" or "float", or "fixed" for the integer controller
    u_min: float | None = None  # lower limit of the applied input (None: no limit)
    u_max: float | None = None  # upper limit of the applied input (None: no limit)
    du_max: float | None = None  # largest change of u per sample, > 0 (None: no rate limit)
    b_min: float = 1e-6  # hold the previous gains when |b_tau{chi_{k+tau}}| < b_min (section 3.1)
    fixed: FixedSection = field(default_factory=FixedSection)  # used when real = "fixed"


@dataclass(frozen=True)
class SimulationSection:
    """``[simulation]``: the verification run."""

    steps: int = 200  # number of closed-loop samples, >= 1
    reference: tuple[tuple[int, float], ...] = ((0, 0.0), (10, 1.0))  # piecewise-constant r_k as (sample, value)
    signals: tuple[tuple[str, tuple[tuple[int, float], ...]], ...] = ()  # (name, profile) per declared signal, in order


@dataclass(frozen=True)
class OperatingPointSection:
    """``[operating_point]``: where ``NAME_init`` starts the controller (the state after an infinite run there)."""

    y: float  # y0, finite: every stored y and the last command r
    u: float  # u0, finite: as written, or the model's equilibrium input at y0 (and the signals)
    signals: tuple[tuple[str, float], ...] = ()  # (name, value) per declared signal, in declared order (default 0.0)
    u_given: bool = True  # False when u0 was solved from the model (u not written)


@dataclass(frozen=True)
class Spec:
    """A validated model file."""

    name: str  # C prefix and output file stem: a C identifier, not a keyword or header stem
    model: ModelSection
    design: DesignSection
    codegen: CodegenSection = field(default_factory=CodegenSection)
    simulation: SimulationSection = field(default_factory=SimulationSection)
    plant: ModelSection | None = None  # [plant]: a different model simulated as the plant (mismatch studies)
    format: int = 1  # model-file format version; 1 is the only one so far
    source: str = "<memory>"  # where the spec came from, for messages
    operating_point: OperatingPointSection | None = None  # [operating_point]: NAME_init's state (None: zero history)
    sample_time: float | None = None  # seconds per sample, finite and > 0 (None: not given, plots in samples)
    units: tuple[tuple[str, str], ...] = ()  # [units]: (signal, unit) for y, u and declared signals, in that order

    @property
    def start(self) -> tuple[float, float, tuple[float, ...]]:
        """(y0, u0, signal values) of the state ``NAME_init`` sets: the operating point, else zeros."""
        point = self.operating_point
        if point is None:
            return 0.0, 0.0, tuple(0.0 for _ in self.model.signals)
        return point.y, point.u, tuple(value for _, value in point.signals)

    @property
    def start_values(self) -> dict[str, float]:
        """:attr:`start` by signal name: ``y``, ``u`` and each declared signal before sample 0."""
        y0, u0, values = self.start
        return {"y": y0, "u": u0, **dict(zip(self.model.signals, values))}

    def unit_of(self, signal: str) -> str:
        """The unit of ``signal`` ("y", "u", "r" takes y's, or a declared signal), "" if not given."""
        return dict(self.units).get("y" if signal == "r" else signal, "")


def with_real(spec: Spec, real: str | None) -> Spec:
    """Return ``spec`` with its C real type overridden (``None`` keeps it)."""
    if real is None:
        return spec
    if real not in REAL_TYPES:
        raise SpecError(located(spec.source, "codegen.real", f"unknown real type (expected one of {', '.join(REAL_TYPES)}, got {real!r})"))
    return replace(spec, codegen=replace(spec.codegen, real=real))
