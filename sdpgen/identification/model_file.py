"""The identified model as a complete model file, written by the model-file writer, and its default design.

Default design (``--poles`` overrides it): the identified model is linearised
at the operating point, each SDP taken at the median of its measured state;
the open-loop poles are the roots of z^n + a_1 z^(n-1) + ... + a_n and p_d is
the largest modulus. The plant's dominant mode alone settles (within
SETTLING = 2 %) in T_d = ln 0.02 / ln p_d samples; all n + delay closed-loop
poles are put at the one real pole p, kept in [POLE_MIN, POLE_MAX] =
[0.5, 0.98] and rounded to 4 decimals, that is the slowest whose design
response (delay included) settles within delay + T_d / SPEED_UP samples,
SPEED_UP = 2: twice as fast as the plant's own dominant mode, whatever the
number of poles (n + delay coincident poles at p_d^2 settle slower than the
plant itself once there are three or more). Real poles, no overshoot in the
design response, and no faster than that, so that the input moves moderately
and the controller tolerates the model's error.

Conditioning: the controller and verify's design response compute the
closed loop through the coefficients of D(z^-1) = (1 - p z^-1)^m, whose
direct-form recursion amplifies rounding errors by up to ((1 + p) / (1 - p))^m
(:func:`amplification`; measured: the error of a unit step response is about a
tenth of that bound times the double's epsilon, until the computed poles leave
the unit circle). n + delay coincident poles at p break down for long delays
(151 poles at 0.5: a bound of 1e71) and for slow poles (5 at 0.98: 1e10, a
Theorem-2 error of 2e-7 against verify's 1e-9). So when the bound exceeds
AMPLIFICATION_MAX = 1e6 (an error about 100 times below verify's double
tolerance), only m < n + delay poles are put at p, the others at the origin
(dead-beat modes: the delay's own samples and no more): the largest m whose
bound stays below it and whose slowest pole settling in time does settle in
time (else the largest m within the bound, at its fastest pole POLE_MIN).
Designs within the bound, such as the cascaded tanks' (4 poles at 0.8463, 2e4),
keep all n + delay poles at p.

[simulation]: four steps between the 25 %, 75 % and 50 % quantiles of the
measured y, so that ``sdpgen verify`` runs the model where it was identified;
each step is STEP_SAMPLES = 150 samples long, or, for a design whose response
(the delay included) settles slower, 1.25 times its settling time rounded up to
a multiple of 50 (at most MAX_STEP_SAMPLES = 5000), so that every step's response
settles inside the run. With output limits each level is kept at least
LIMIT_MARGIN = 5 % of the measured span inside them (a design response into the
limit would fail verify's Theorem-2 check). [codegen]: no input limits; ``b_min``
(where the controller holds its gains, default 1e-6 in b's units) is written
as B_MIN_SHARE = 1e-3 of the smallest |b| of the model when the default is not
that far below it (a b of 5e-7, from a y logged in other units, would hold the
gains everywhere).

The file is laid out as a model file's mapping, read by the model file's own
loader (:func:`sdpgen.spec.spec_from_mapping`, every rule of a model file
applies) and written by its one writer (:func:`sdpgen.spec.model_file_text`,
which ``linearize`` uses too).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..design.assignment import characteristic_polynomial
from ..sim.profiles import settling_samples
from ..errors import SpecError
from ..spec import model_file_text, spec_from_mapping
from ..spec.schema import CodegenSection
from .data import Log
from .options import IdentifyOptions
from .structure import NO_OUTPUT_LIMITS, OutputLimits, Structure
from .tables import RefinedTables, TableSdp

__all__ = [
    "default_poles", "model_file", "operating_point_model", "reference_profile", "step_samples", "amplification", "b_min",
    "SPEED_UP", "POLE_MIN", "POLE_MAX", "AMPLIFICATION_MAX",
]

SPEED_UP = 2.0
POLE_MIN = 0.5
POLE_MAX = 0.98
SETTLING = 0.02
AMPLIFICATION_MAX = 1e6
STEP_SAMPLES = 150
MAX_STEP_SAMPLES = 5000
STEP_MARGIN = 1.25
STEP_ROUNDING = 50
LIMIT_MARGIN = 0.05
B_MIN_SHARE = 1e-3


def _value_at(sdp: TableSdp, state_value: float) -> float:
    if sdp.x is None:
        return float(sdp.v[0])
    return float(np.interp(state_value, sdp.x, sdp.v))


def operating_point_model(structure: Structure, sdps: list[TableSdp], medians: dict[str, float]) -> tuple[np.ndarray, float]:
    """(a_1..a_n, b) with each SDP at the median of its state."""
    values = [_value_at(sdp, medians.get(sdp.state[0], 0.0) if sdp.state else 0.0) for sdp in sdps]
    return np.array(values[:structure.n]), values[structure.n]


def amplification(pole: float, count: int) -> float:
    """The bound ((1 + p) / (1 - p))^m on how much the direct-form recursion of (1 - p z^-1)^m amplifies rounding."""
    return float(((1.0 + pole) / (1.0 - pole)) ** count)


def _slowest_in_time(count: int, delay: int, target: int) -> tuple[float, bool]:
    """The slowest pole p on the 4-decimal grid of [POLE_MIN, POLE_MAX] whose m = count poles settle (the delay
    included) within ``target`` samples, and True; (POLE_MIN, False) when none does."""
    def settles(pole: float) -> bool:
        samples = settling_samples(characteristic_polynomial([pole] * count), delay, SETTLING, 4 * target + 16)
        return samples is not None and samples <= target

    low, high = int(POLE_MIN * 10_000), int(POLE_MAX * 10_000)  # on the 4-decimal grid; settling grows with p
    if not settles(low / 10_000):
        return POLE_MIN, False
    while low < high:
        middle = (low + high + 1) // 2
        low, high = (middle, high) if settles(middle / 10_000) else (low, middle - 1)
    return low / 10_000, True


def default_poles(structure: Structure, sdps: list[TableSdp], medians: dict[str, float]) -> list[complex]:
    """The default design rule of the module docstring."""
    a, _ = operating_point_model(structure, sdps, medians)
    roots = np.roots(np.concatenate([[1.0], a]))
    dominant = float(np.max(np.abs(roots))) if len(roots) else 0.0
    dominant = min(max(dominant, 1e-3), 0.999)
    order, delay = structure.n + structure.delay, structure.delay
    target = delay + max(1, int(np.ceil(np.log(SETTLING) / np.log(dominant) / SPEED_UP)))
    fallback: tuple[float, int] | None = None
    for count in range(order, 0, -1):  # m poles at p, the rest at the origin (module docstring)
        if count > 1 and amplification(POLE_MIN, count) > AMPLIFICATION_MAX:
            continue  # no pole of the range keeps this many well conditioned
        pole, in_time = _slowest_in_time(count, delay, target)
        if count > 1 and amplification(pole, count) > AMPLIFICATION_MAX:
            continue
        if count == order or in_time:
            return [complex(pole)] * count + [0j] * (order - count)
        fallback = fallback or (pole, count)
    pole, count = fallback or (POLE_MIN, 1)
    return [complex(pole)] * count + [0j] * (order - count)


def step_samples(poles: Sequence[complex], delay: int) -> int:
    """The length of each [simulation] step: STEP_SAMPLES, or longer for a design that settles slower."""
    settled = settling_samples(characteristic_polynomial(list(poles)), delay, SETTLING, MAX_STEP_SAMPLES)
    if settled is None:  # slower than the longest step: verify says that the run tests the loop only in part
        return MAX_STEP_SAMPLES
    return max(STEP_SAMPLES, min(MAX_STEP_SAMPLES, STEP_ROUNDING * int(np.ceil(STEP_MARGIN * settled / STEP_ROUNDING))))


def b_min(sdps: list[TableSdp], structure: Structure) -> float | None:
    """[codegen] b_min to write: None (the default) unless the default is not far enough below the smallest |b|."""
    smallest = float(np.min(np.abs(sdps[structure.n].v)))
    if not smallest > 0.0:
        raise SpecError("b: the identified b is zero (expected a b that keeps its sign over the record: "
                        "y carries no information about u at this delay)")
    if B_MIN_SHARE * smallest >= CodegenSection.b_min:
        return None
    return float(f"{B_MIN_SHARE * smallest:.1e}")


def _entry(sdp: TableSdp) -> float | str:
    """One SDP as the model file gives it: a number, or the expression table(var[k-L], x=[...], v=[...])."""
    if sdp.x is None:
        return float(sdp.v[0])
    name, lag = sdp.state
    return f"table({name}[k-{lag}], x=[{', '.join(map(repr, map(float, sdp.x)))}], v=[{', '.join(map(repr, map(float, sdp.v)))}])"


def _pole(pole: complex) -> float | str:
    """A pole as the model file gives it: a number, or a complex literal."""
    return float(pole.real) if pole.imag == 0 else str(complex(pole))


def reference_profile(y: np.ndarray, limits: OutputLimits = NO_OUTPUT_LIMITS, step: int = STEP_SAMPLES) -> list[tuple[int, float]]:
    """[simulation] reference: the steps between the quantiles of the measured ``y`` (module docstring)."""
    margin = LIMIT_MARGIN * (float(np.ptp(y)) or 1.0)
    low = -np.inf if limits[0] is None else limits[0] + margin
    high = np.inf if limits[1] is None else limits[1] - margin
    levels = np.clip(np.quantile(y, [0.25, 0.5, 0.75]), low, high) if low < high else np.quantile(y, [0.25, 0.5, 0.75])
    # 3 significant digits, unless rounding would take a level out of [low, high]
    q25, q50, q75 = (float(f"{q:.3g}") if low <= float(f"{q:.3g}") <= high else float(q) for q in levels)
    return [(0, q25), (step, q75), (2 * step, q50), (3 * step, q25)]


def model_file(log: Log, tables: RefinedTables, poles: Sequence[complex], limits: OutputLimits,
               options: IdentifyOptions, header: Sequence[str]) -> str:
    """The complete model file of the identified model (``limits``: the output saturation as [model] y_min, y_max).

    Raises
    ------
    SpecError
        When the model breaks a model file's rule (given poles, the name, the sample time or the units),
        ``model identified from SOURCE: FIELD: ...``.
    """
    structure, sdps = tables.structure, tables.sdps
    model: dict[str, Any] = {"n": structure.n, "delay": structure.delay,
                             "a": [_entry(sdp) for sdp in sdps[:structure.n]], "b": _entry(sdps[structure.n])}
    step = step_samples(poles, structure.delay)
    simulation: dict[str, Any] = {"steps": 4 * step, "reference": [list(level) for level in reference_profile(log.y, limits, step)]}
    if log.signals:
        model["signals"] = list(log.signals)
        simulation["signals"] = {name: [[0, float(np.median(values))]] for name, values in log.signals.items()}
    model.update((key, float(value)) for key, value in zip(("y_min", "y_max"), limits) if value is not None)
    design: dict[str, Any] = {"poles": [_pole(pole) for pole in poles]}
    if any(state is not None and state[0] == "y" and state[1] < structure.delay for state in structure.states):
        design["future_outputs"] = "model"
    codegen: dict[str, Any] = {"real": "double"}
    smallest_gain = b_min(sdps, structure)
    if smallest_gain is not None:
        codegen["b_min"] = smallest_gain
    mapping: dict[str, Any] = {"format": 1, "name": options.name, "model": model, "design": design,
                               "codegen": codegen, "simulation": simulation}
    if options.sample_time is not None:
        mapping["sample_time"] = options.sample_time
    if options.units is not None:
        mapping["units"] = dict(options.units)
    spec = spec_from_mapping(mapping, source=f"model identified from {log.source}")
    return model_file_text(spec, header=header, defaults=False)
