"""Phase 2 of validation: every section's keys and types, read into plain values.

One function per section; each refuses unknown keys and wrong types with a
located one-line :class:`~sdpgen.errors.SpecError`. Expressions stay text
here: phase 3 parses them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..errors import SpecError, located
from .names import check_name, check_signal_names
from .reader import Reader, describe, is_expression, is_finite, is_finite_number, is_int, is_number
from .schema import (
    FIXED_WORDS, FORMAT_VERSIONS, FUTURE_OUTPUTS, MAX_MONTECARLO_RUNS, MAX_SAMPLE_TIME, MAX_SAMPLES, MAX_STEPS, MAX_TABLE_SIZE, MAX_UNIT, MIN_TABLE_SIZE, REAL_TYPES,
    ROUNDING_MODES, CodegenSection, FixedSection, SimulationSection,
)

__all__ = ["RawParameters", "RawOperatingPoint", "RawSpec", "read_sections", "default_reference"]


@dataclass(frozen=True)
class RawParameters:
    """A [model]-shaped table after phase 2: sizes checked, expressions still as written."""

    n: int
    delay: int
    a: tuple[Any, ...]  # expression strings or numbers
    b: Any
    y_min: float | None = None  # output limits, finite and in order
    y_max: float | None = None


@dataclass(frozen=True)
class RawOperatingPoint:
    """``[operating_point]`` after phase 2: finite numbers; u is None when it is to be solved (phase 7)."""

    y: float
    u: float | None
    signals: tuple[tuple[str, float], ...]  # every declared signal, in order (0.0 when not written)


@dataclass(frozen=True)
class RawSpec:
    """The whole file after phase 2."""

    format: int
    name: str
    model: RawParameters
    signals: tuple[str, ...]
    plant: RawParameters | None
    poles: tuple[complex, ...]
    future_outputs: str
    design: Reader  # kept for phase 6's located errors
    codegen: CodegenSection
    simulation: SimulationSection
    operating_point: RawOperatingPoint | None = None
    sample_time: float | None = None  # top-level sample_time, seconds
    units: tuple[tuple[str, str], ...] = ()  # [units], in the order y, u, declared signals


def read_sections(data: dict[str, Any], source: str) -> RawSpec:
    """Phase 2: keys and types of the whole file, in the file's section order."""
    top = Reader(
        source, data, "", ("format", "name", "model", "design", "codegen", "simulation", "plant", "operating_point", "sample_time", "units"),
    )
    version = top.get("format", f"one of {', '.join(map(str, FORMAT_VERSIONS))}", lambda v: is_int(v) and v in FORMAT_VERSIONS, 1)
    name = top.get("name", "a string: the C prefix and file stem", lambda v: isinstance(v, str))
    check_name(source, name)

    model = Reader(source, top.get("model", "a [model] table", lambda v: True), "model", ("n", "delay", "a", "b", "signals", "y_min", "y_max"))
    parameters = _read_parameters(model)
    signals = check_signal_names(source, name, model.get("signals", "an array of signal names", lambda v: isinstance(v, list), []))
    plant = None
    if "plant" in top.table:
        plant = _read_parameters(Reader(source, top.table["plant"], "plant", ("n", "delay", "a", "b", "y_min", "y_max")))

    design = Reader(source, top.get("design", "a [design] table", lambda v: True), "design", ("poles", "future_outputs"))
    poles_raw = design.get("poles", f"an array of n + delay = {parameters.n + parameters.delay} poles", lambda v: isinstance(v, list))
    future = design.get("future_outputs", f"one of {', '.join(map(repr, FUTURE_OUTPUTS))}", lambda v: v in FUTURE_OUTPUTS, "error")
    poles = tuple(_parse_pole(source, f"design.poles[{i}]", p) for i, p in enumerate(poles_raw))

    point = _read_operating_point(top, signals)
    _check_point_in_limits(source, point, (("model", parameters), ("plant", plant)))
    return RawSpec(
        format=version, name=name, model=parameters, signals=signals, plant=plant, poles=poles, future_outputs=future,
        design=design, codegen=_read_codegen(top, signals), simulation=_read_simulation(top, signals, point),
        operating_point=point, sample_time=_read_sample_time(top), units=_read_units(top, signals),
    )


def _read_operating_point(top: Reader, signals: tuple[str, ...]) -> RawOperatingPoint | None:
    """``[operating_point]``: y (required), u (optional: solved in phase 7) and each declared signal (default 0)."""
    if "operating_point" not in top.table:
        return None
    point = Reader(top.source, top.table["operating_point"], "operating_point", ("y", "u") + signals)
    y = point.get("y", "a finite number: the output y0 the controller starts at rest at", is_finite_number)
    u = point.get("u", "a finite number: the input u0 holding y0 (omit it to solve it from the model)", is_finite_number, None)
    values = tuple((signal, float(point.get(signal, f"a finite number: the value of {signal} at rest", is_finite_number, 0.0))) for signal in signals)
    return RawOperatingPoint(float(y), None if u is None else float(u), values)


def _check_point_in_limits(source: str, point: RawOperatingPoint | None, sections: tuple[tuple[str, RawParameters | None], ...]) -> None:
    """The operating point's y0 inside each section's output limits (a plant at rest cannot sit outside them)."""
    if point is None:
        return
    for label, section in sections:
        if section is None:
            continue
        low = -math.inf if section.y_min is None else section.y_min
        high = math.inf if section.y_max is None else section.y_max
        if not low <= point.y <= high:
            raise SpecError(located(source, "operating_point.y", (
                f"outside the {label}'s output limits (expected {label}.y_min <= y <= {label}.y_max, "
                f"[{section.y_min}, {section.y_max}], got {point.y!r})"
            )))


def default_reference(y0: float, steps: int) -> tuple[tuple[int, float], ...]:
    """The verification run's reference about an operating point y0: at rest at y0, a step up by
    10 % of |y0| (1 when y0 = 0) at sample 10, and one down to as far below y0 halfway through the rest."""
    step = 0.1 * abs(y0) if y0 != 0.0 else 1.0
    return ((0, y0), (10, y0 + step), (10 + max(1, (steps - 10) // 2), y0 - step))


def _read_sample_time(top: Reader) -> float | None:
    """Top-level ``sample_time``: seconds per sample, finite and > 0 (optional)."""
    value = top.get("sample_time", "a finite number of seconds > 0", lambda v: is_finite_number(v) and v > 0, None)
    if value is not None and not value <= MAX_SAMPLE_TIME:  # else a run's duration or a plot's time axis overflows to inf
        raise top.error("sample_time", (
            f"too large (expected at most {MAX_SAMPLE_TIME:.6g} s, so that the time of every sample, up to "
            f"{MAX_SAMPLES} of them, is a finite number of seconds; got {value!r})"
        ))
    return None if value is None else float(value)


def _read_units(top: Reader, signals: tuple[str, ...]) -> tuple[tuple[str, str], ...]:
    """``[units]``: a short text per signal (y, u, declared signals); unknown names are errors."""
    names = ("y", "u") + signals
    units = Reader(top.source, top.get("units", "a [units] table", lambda v: True, {}), "units", names)
    printable = lambda v: isinstance(v, str) and 0 < len(v) <= MAX_UNIT and v.isprintable() and "*/" not in v  # noqa: E731
    expected = f"a unit as a string of 1..{MAX_UNIT} printable characters, e.g. \"V\""
    return tuple((name, units.get(name, expected, printable)) for name in names if name in units.table)


def _read_parameters(reader: Reader) -> RawParameters:
    """n, delay, the a entries and b of a [model]-shaped table (types only)."""
    n = reader.get("n", "an integer >= 1", lambda v: is_int(v) and v >= 1)
    delay = reader.get("delay", "an integer >= 1", lambda v: is_int(v) and v >= 1)
    a_raw = reader.get("a", f"an array of n = {n} expressions", lambda v: isinstance(v, list))
    if len(a_raw) != n:
        raise reader.error("a", f"wrong number of a-parameters (expected n = {n}, got {len(a_raw)})")
    for index, entry in enumerate(a_raw):
        if not is_expression(entry):
            raise reader.error(f"a[{index}]", f"wrong type (expected an expression string or a number, got {describe(entry)})")
    b_raw = reader.get("b", "an expression string or a number", is_expression)
    y_min = reader.get("y_min", "a finite number: the lowest output the plant can give", is_finite_number, None)
    y_max = reader.get("y_max", "a finite number: the highest output the plant can give", is_finite_number, None)
    if y_min is not None and y_max is not None and not y_min < y_max:
        raise reader.error("y_max", f"output limits out of order (expected y_max > y_min = {y_min}, got {y_max})")
    return RawParameters(n, delay, tuple(a_raw), b_raw, None if y_min is None else float(y_min), None if y_max is None else float(y_max))


def _parse_pole(source: str, field_name: str, value: Any) -> complex:
    if is_number(value):
        try:
            return complex(float(value))
        except OverflowError:  # an integer too large for a double
            return complex(math.inf)
    if isinstance(value, str) and value.isascii():  # complex() would read other scripts' digits too ("０.５")
        try:
            return complex(value.replace(" ", ""))
        except ValueError:
            pass
    raise SpecError(located(source, field_name, f"not a pole (expected a number or a complex literal like \"0.5+0.4j\" in ASCII digits, got {describe(value)})"))


def _read_codegen(top: Reader, signals: tuple[str, ...]) -> CodegenSection:
    codegen = Reader(top.source, top.get("codegen", "a [codegen] table", lambda v: True, {}), "codegen", ("real", "u_min", "u_max", "du_max", "b_min", "fixed"))
    real = codegen.get("real", f"one of {', '.join(map(repr, REAL_TYPES))}", lambda v: v in REAL_TYPES, CodegenSection.real)
    u_min = codegen.get("u_min", "a finite number", is_finite_number, None)
    u_max = codegen.get("u_max", "a finite number", is_finite_number, None)
    du_max = codegen.get("du_max", "a finite number > 0", lambda v: is_finite_number(v) and v > 0, None)
    b_min = codegen.get("b_min", "a finite number >= 0", lambda v: is_finite_number(v) and v >= 0, CodegenSection.b_min)
    if u_min is not None and u_max is not None and not u_min < u_max:
        raise codegen.error("u_max", f"limits out of order (expected u_max > u_min = {u_min}, got {u_max})")
    return CodegenSection(
        real=real,
        u_min=None if u_min is None else float(u_min),
        u_max=None if u_max is None else float(u_max),
        du_max=None if du_max is None else float(du_max),
        b_min=float(b_min),
        fixed=_read_fixed(codegen, real, signals),
    )


def _read_simulation(top: Reader, signals: tuple[str, ...], point: RawOperatingPoint | None = None) -> SimulationSection:
    simulation = Reader(top.source, top.get("simulation", "a [simulation] table", lambda v: True, {}), "simulation", ("steps", "reference", "signals"))
    steps = simulation.get("steps", f"an integer in 1..{MAX_STEPS}", lambda v: is_int(v) and 1 <= v <= MAX_STEPS, SimulationSection.steps)
    reference = _read_reference(simulation, SimulationSection.reference if point is None else default_reference(point.y, steps))
    profiles = Reader(top.source, simulation.get("signals", "a table of signal profiles", lambda v: True, {}), "simulation.signals", signals)
    at_rest = dict(point.signals) if point is not None else {}
    signal_profiles = tuple(
        (
            signal_name,
            _read_profile(profiles, profiles.table[signal_name], signal_name)
            if signal_name in profiles.table else ((0, at_rest.get(signal_name, 0.0)),),
        )
        for signal_name in signals
    )
    return SimulationSection(steps=steps, reference=reference, signals=signal_profiles)


def _read_reference(reader: Reader, default: tuple[tuple[int, float], ...]) -> tuple[tuple[int, float], ...]:
    if "reference" not in reader.table:
        return default
    return _read_profile(reader, reader.table["reference"], "reference")


def _read_profile(reader: Reader, raw: Any, key: str) -> tuple[tuple[int, float], ...]:
    """A piecewise-constant profile: [sample, value] pairs, samples strictly increasing from 0."""
    if not isinstance(raw, list) or not raw:
        raise reader.error(key, f"wrong value (expected a non-empty array of [sample, value] pairs, got {describe(raw)})")
    pairs: list[tuple[int, float]] = []
    for index, pair in enumerate(raw):
        where = f"{key}[{index}]"
        if not (isinstance(pair, list) and len(pair) == 2 and is_int(pair[0]) and is_number(pair[1])):
            raise reader.error(where, f"wrong value (expected a [sample, value] pair of an integer and a number, got {describe(pair)})")
        sample, value = pair
        if not is_finite(value):
            raise reader.error(where, f"profile value is not finite (expected a finite number, got {value})")
        if index == 0 and sample != 0:
            raise reader.error(where, f"profile must start at sample 0 (expected 0, got {sample})")
        if index > 0 and sample <= pairs[-1][0]:
            raise reader.error(where, f"samples must be strictly increasing (expected a sample > {pairs[-1][0]}, got {sample})")
        pairs.append((int(sample), float(value)))
    return tuple(pairs)

def _read_fixed(codegen: Reader, real: str, signal_names: tuple[str, ...]) -> FixedSection:
    """``[codegen.fixed]``: only with ``real = "fixed"``; ranges only of y, r, u and declared signals."""
    if "fixed" not in codegen.table:
        return FixedSection()
    if real != "fixed":
        raise codegen.error("fixed", f'options of the fixed-point controller without it (expected real = "fixed", got real = {real!r})')
    allowed_ranges = ("y", "r", "u") + signal_names
    keys = ("word", "rounding", "headroom", "table_size", "tolerance", "montecarlo_runs", "montecarlo_spread", "montecarlo_noise", "montecarlo_seed")
    keys += tuple(f"range_{name}" for name in allowed_ranges)
    fixed = Reader(codegen.source, codegen.table["fixed"], "codegen.fixed", keys)
    default = FixedSection()
    word = fixed.get("word", f"one of {', '.join(map(str, FIXED_WORDS))}", lambda v: is_int(v) and v in FIXED_WORDS, default.word)
    rounding = fixed.get("rounding", f"one of {', '.join(map(repr, ROUNDING_MODES))}", lambda v: v in ROUNDING_MODES, default.rounding)
    headroom = fixed.get("headroom", "a finite number in 1..1e6", lambda v: is_finite_number(v) and 1 <= v <= 1e6, default.headroom)
    size = fixed.get(
        "table_size", f"an integer in {MIN_TABLE_SIZE}..{MAX_TABLE_SIZE}",
        lambda v: is_int(v) and MIN_TABLE_SIZE <= v <= MAX_TABLE_SIZE, default.table_size,
    )
    tolerance = fixed.get("tolerance", "a finite number > 0", lambda v: is_finite_number(v) and v > 0, default.tolerance)
    runs = fixed.get("montecarlo_runs", f"an integer in 0..{MAX_MONTECARLO_RUNS}", lambda v: is_int(v) and 0 <= v <= MAX_MONTECARLO_RUNS, default.montecarlo_runs)
    spread = fixed.get("montecarlo_spread", "a finite number in 0..1", lambda v: is_finite_number(v) and 0 <= v <= 1, default.montecarlo_spread)
    noise = fixed.get("montecarlo_noise", "a finite number >= 0", lambda v: is_finite_number(v) and v >= 0, default.montecarlo_noise)
    seed = fixed.get("montecarlo_seed", "an integer >= 0", lambda v: is_int(v) and v >= 0, default.montecarlo_seed)
    ranges = []
    for name in allowed_ranges:
        key = f"range_{name}"
        pair = fixed.get(
            key, "[min, max], two finite numbers",
            lambda v: isinstance(v, list) and len(v) == 2 and all(is_finite_number(x) for x in v), None,
        )
        if pair is None:
            continue
        if not pair[0] < pair[1]:
            raise fixed.error(key, f"range out of order (expected min < max, got [{pair[0]}, {pair[1]}])")
        ranges.append((name, (float(pair[0]), float(pair[1]))))
    return FixedSection(
        word=word, rounding=rounding, headroom=float(headroom), ranges=tuple(ranges), table_size=size, tolerance=float(tolerance),
        montecarlo_runs=runs, montecarlo_spread=float(spread), montecarlo_noise=float(noise), montecarlo_seed=seed,
    )
