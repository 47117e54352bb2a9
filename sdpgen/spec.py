"""The model file: its schema (frozen dataclasses) and the one validation pass.

This is the only module that reads user files. :func:`load_spec` reads TOML
with the standard library and hands the mapping to :func:`spec_from_mapping`,
which validates everything before any maths, in a fixed order, stopping at
the first failure:

1. TOML syntax;
2. keys and types (unknown keys are errors);
3. expression syntax;
4. plant explicit (every signal lag >= 1);
5. controller causal (y lags >= delay, u lags >= delay + 1);
6. poles (count n + delay, finite, inside the unit circle, conjugate pairs);
7. assignability at start (b with all signals zero finite and non-zero; the
   a_m finite there too, so that zero history is defined).

Every failure is a :class:`~sdpgen.errors.SpecError` with a one-line message
``FILE: FIELD: what is wrong (expected ..., got ...)``.
"""

from __future__ import annotations

import csv
import json
import math
import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

from .errors import SpecError, located
from .expr import FUNCTION_ARITY, Expr, compile_numeric, format_expression, number_expression, parse_expression, signals_in

__all__ = [
    "REAL_TYPES",
    "ModelSection",
    "DesignSection",
    "CodegenSection",
    "FixedSection",
    "SimulationSection",
    "Spec",
    "load_spec",
    "spec_from_mapping",
    "with_real",
]

REAL_TYPES = ("double", "float", "fixed")
FIXED_WORDS = (16, 32)
ROUNDING_MODES = ("nearest", "floor")
MIN_TABLE_SIZE, MAX_TABLE_SIZE = 9, 65537
FUTURE_OUTPUTS = ("error", "design", "model")
FORMAT_VERSIONS = (1,)
MAX_STEPS = 10_000_000

_C_KEYWORDS = frozenset(
    """auto break case char const continue default do double else enum extern float for goto
    if inline int long register restrict return short signed sizeof static struct switch
    typedef union unsigned void volatile while _Bool _Complex _Imaginary _Alignas _Alignof
    _Atomic _Generic _Noreturn _Static_assert _Thread_local""".split()
)
_C_HEADER_STEMS = frozenset(
    """assert complex ctype errno fenv float inttypes iso646 limits locale math setjmp signal
    stdalign stdarg stdatomic stdbool stddef stdint stdio stdlib stdnoreturn string tgmath
    threads time uchar wchar wctype""".split()
)
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
# Names a measured signal may not take: the built-in signals and symbols, the
# functions, and the identifiers the generated step/track/init_at use.
_RESERVED_SIGNALS = frozenset(
    {"y", "u", "r", "k", "pi", "s", "table", "sample", "status", "u_applied", "y0", "u0", "trusted", "flags"} | set(FUNCTION_ARITY)
)
_GENERATED_LOCAL = re.compile(r"v\d+\Z")  # the fixed-point build's value locals v0, v1, ...
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+(\[\d+\])*\Z")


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
    tolerance: float = 1e-3  # verify passes when max |y - y_d| <= tolerance * max(1, max|r|)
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


def with_real(spec: Spec, real: str | None) -> Spec:
    """Return ``spec`` with its C real type overridden (``None`` keeps it)."""
    if real is None:
        return spec
    if real not in REAL_TYPES:
        raise SpecError(located(spec.source, "codegen.real", f"unknown real type (expected one of {', '.join(REAL_TYPES)}, got {real!r})"))
    return replace(spec, codegen=replace(spec.codegen, real=real))


def load_spec(path: str | Path) -> Spec:
    """Read and validate a model file.

    Parameters
    ----------
    path : str or pathlib.Path
        A TOML model file.

    Returns
    -------
    Spec
        The validated specification.

    Raises
    ------
    SpecError
        If the file cannot be read, is not valid TOML, or fails validation.
    """
    source = str(path)
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise SpecError(located(source, "", f"cannot read the model file ({exc.strerror or exc})")) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError(located(source, "", f"not UTF-8 text (byte {exc.start})")) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(located(source, "", f"TOML syntax error: {exc}")) from None
    except (ValueError, RecursionError) as exc:  # e.g. integers beyond Python's digit limit, absurd nesting
        reason = "nested too deeply" if isinstance(exc, RecursionError) else str(exc).splitlines()[0]
        raise SpecError(located(source, "", f"TOML not readable: {reason}")) from None
    return spec_from_mapping(data, source)


# ---------------------------------------------------------------- phase 2: keys and types


def _describe(value: Any) -> str:
    kinds = {bool: "boolean", int: "integer", float: "float", str: "string", list: "array", dict: "table"}
    kind = kinds.get(type(value), type(value).__name__)
    shown = repr(value)
    if len(shown) > 60:
        shown = shown[:57] + "..."
    return f"{kind} {shown}"


class _Reader:
    """Checks one TOML table against its allowed keys and reads typed values."""

    def __init__(self, source: str, table: Any, path: str, allowed: tuple[str, ...]):
        self.source = source
        self.path = path
        if not isinstance(table, dict):
            raise self.error("", f"wrong type (expected a table, got {_describe(table)})")
        for key in table:
            if key not in allowed:
                raise self.error(key, f"unknown key (expected one of {', '.join(allowed)}, got {key!r})")
        self.table = table

    def field(self, key: str) -> str:
        # Keys that are not bare TOML keys are shown quoted, so a message stays one line.
        shown = key if _BARE_KEY.match(key) else json.dumps(key)
        return f"{self.path}.{shown}" if self.path else shown

    def error(self, key: str, what: str) -> SpecError:
        return SpecError(located(self.source, self.field(key) if key else self.path, what))

    def get(self, key: str, expected: str, check: Callable[[Any], bool], default: Any = ...) -> Any:
        if key not in self.table:
            if default is ...:
                raise self.error(key, f"missing (expected {expected})")
            return default
        value = self.table[key]
        if not check(value):
            raise self.error(key, f"wrong value (expected {expected}, got {_describe(value)})")
        return value


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _is_finite(value: int | float) -> bool:
    try:
        return math.isfinite(float(value))
    except OverflowError:  # an integer too large for a double
        return False


def _is_expression(value: Any) -> bool:
    return isinstance(value, str) or _is_number(value)


def _check_name(source: str, name: str) -> None:
    def bad(what: str) -> SpecError:
        return SpecError(located(source, "name", f"{what}, got {name!r})"))

    if not _IDENTIFIER.match(name):
        raise bad("not a C identifier (expected letters, digits and _, not starting with a digit")
    if name in _C_KEYWORDS:
        raise bad("is a C keyword (expected a name that is not a C keyword")
    if name.lower() in _C_HEADER_STEMS:  # NAME.h would shadow it, on case-insensitive file systems too
        raise bad("is the stem of a standard C header (expected a name whose NAME.h cannot shadow one")
    if name.startswith("_"):
        raise bad("starts with an underscore, reserved in C (expected a name starting with a letter")


def _read_parameters(reader: _Reader) -> tuple[int, int, list[Any], Any]:
    """n, delay, the a entries and b of a [model]-shaped table (types only)."""
    n = reader.get("n", "an integer >= 1", lambda v: _is_int(v) and v >= 1)
    delay = reader.get("delay", "an integer >= 1", lambda v: _is_int(v) and v >= 1)
    a_raw = reader.get("a", f"an array of n = {n} expressions", lambda v: isinstance(v, list))
    if len(a_raw) != n:
        raise reader.error("a", f"wrong number of a-parameters (expected n = {n}, got {len(a_raw)})")
    for index, entry in enumerate(a_raw):
        if not _is_expression(entry):
            raise reader.error(f"a[{index}]", f"wrong type (expected an expression string or a number, got {_describe(entry)})")
    b_raw = reader.get("b", "an expression string or a number", _is_expression)
    return n, delay, a_raw, b_raw


def _parse_pole(source: str, field_name: str, value: Any) -> complex:
    if _is_number(value):
        try:
            return complex(float(value))
        except OverflowError:  # an integer too large for a double
            return complex(math.inf)
    if isinstance(value, str):
        try:
            return complex(value.replace(" ", ""))
        except ValueError:
            pass
    raise SpecError(located(source, field_name, f"not a pole (expected a number or a complex literal like \"0.5+0.4j\", got {_describe(value)})"))


def _read_reference(reader: _Reader, default: tuple[tuple[int, float], ...]) -> tuple[tuple[int, float], ...]:
    if "reference" not in reader.table:
        return default
    return _read_profile(reader, reader.table["reference"], "reference")


def _read_profile(reader: _Reader, raw: Any, key: str) -> tuple[tuple[int, float], ...]:
    """A piecewise-constant profile: [sample, value] pairs, samples strictly increasing from 0."""
    if not isinstance(raw, list) or not raw:
        raise reader.error(key, f"wrong value (expected a non-empty array of [sample, value] pairs, got {_describe(raw)})")
    pairs: list[tuple[int, float]] = []
    for index, pair in enumerate(raw):
        where = f"{key}[{index}]"
        if not (isinstance(pair, list) and len(pair) == 2 and _is_int(pair[0]) and _is_number(pair[1])):
            raise reader.error(where, f"wrong value (expected a [sample, value] pair of an integer and a number, got {_describe(pair)})")
        sample, value = pair
        if not _is_finite(value):
            raise reader.error(where, f"profile value is not finite (expected a finite number, got {value})")
        if index == 0 and sample != 0:
            raise reader.error(where, f"profile must start at sample 0 (expected 0, got {sample})")
        if index > 0 and sample <= pairs[-1][0]:
            raise reader.error(where, f"samples must be strictly increasing (expected a sample > {pairs[-1][0]}, got {sample})")
        pairs.append((int(sample), float(value)))
    return tuple(pairs)


def spec_from_mapping(data: dict[str, Any], source: str = "<memory>") -> Spec:
    """Validate a parsed model file (a TOML mapping) and build the :class:`Spec`.

    Parameters
    ----------
    data : dict
        The mapping ``tomllib`` produced.
    source : str
        File name used in error messages.

    Returns
    -------
    Spec

    Raises
    ------
    SpecError
        On the first failure, in the order given in the module docstring.
    """
    # Phase 2: keys and types, for the whole file.
    top = _Reader(source, data, "", ("format", "name", "model", "design", "codegen", "simulation", "plant"))
    version = top.get("format", f"one of {', '.join(map(str, FORMAT_VERSIONS))}", lambda v: _is_int(v) and v in FORMAT_VERSIONS, 1)
    name = top.get("name", "a string: the C prefix and file stem", lambda v: isinstance(v, str))
    _check_name(source, name)

    model_table = top.get("model", "a [model] table", lambda v: True)
    model = _Reader(source, model_table, "model", ("n", "delay", "a", "b", "signals"))
    n, delay, a_raw, b_raw = _read_parameters(model)
    signal_names = model.get("signals", "an array of signal names", lambda v: isinstance(v, list), [])
    for index, signal_name in enumerate(signal_names):
        where = f"signals[{index}]"
        if not isinstance(signal_name, str) or not _IDENTIFIER.match(signal_name):
            raise model.error(where, f"not a C identifier (expected a name of letters, digits and _, got {_describe(signal_name)})")
        if signal_name in _RESERVED_SIGNALS or signal_name in _C_KEYWORDS or signal_name.startswith("_") or _GENERATED_LOCAL.match(signal_name):
            raise model.error(where, (
                f"reserved name (expected a name other than y, u, r, k, pi, the functions, C keywords "
                f"and the generated code's own identifiers, got {signal_name!r})"
            ))
        if signal_name.startswith(f"{name}_"):
            raise model.error(where, (
                f"starts with the model's C prefix (expected a name not starting with {name + '_'!r}, "
                f"the prefix of the generated types and functions, got {signal_name!r})"
            ))
        if signal_name in signal_names[:index]:
            raise model.error(where, f"declared twice (expected distinct names, got {signal_name!r} again)")
    signal_names = tuple(signal_names)

    plant = None
    if "plant" in top.table:
        plant_reader = _Reader(source, top.table["plant"], "plant", ("n", "delay", "a", "b"))
        plant = (plant_reader, *_read_parameters(plant_reader))

    design_table = top.get("design", "a [design] table", lambda v: True)
    design = _Reader(source, design_table, "design", ("poles", "future_outputs"))
    poles_raw = design.get("poles", f"an array of n + delay = {n + delay} poles", lambda v: isinstance(v, list))
    future = design.get("future_outputs", f"one of {', '.join(map(repr, FUTURE_OUTPUTS))}", lambda v: v in FUTURE_OUTPUTS, "error")
    poles = tuple(_parse_pole(source, f"design.poles[{i}]", p) for i, p in enumerate(poles_raw))

    codegen = _Reader(source, top.get("codegen", "a [codegen] table", lambda v: True, {}), "codegen", ("real", "u_min", "u_max", "du_max", "b_min", "fixed"))
    real = codegen.get("real", f"one of {', '.join(map(repr, REAL_TYPES))}", lambda v: v in REAL_TYPES, CodegenSection.real)
    finite = lambda v: _is_number(v) and _is_finite(v)  # noqa: E731
    u_min = codegen.get("u_min", "a finite number", finite, None)
    u_max = codegen.get("u_max", "a finite number", finite, None)
    du_max = codegen.get("du_max", "a finite number > 0", lambda v: finite(v) and v > 0, None)
    b_min = codegen.get("b_min", "a finite number >= 0", lambda v: finite(v) and v >= 0, CodegenSection.b_min)
    if u_min is not None and u_max is not None and not u_min < u_max:
        raise codegen.error("u_max", f"limits out of order (expected u_max > u_min = {u_min}, got {u_max})")
    fixed = _read_fixed(codegen, real, signal_names)

    simulation = _Reader(source, top.get("simulation", "a [simulation] table", lambda v: True, {}), "simulation", ("steps", "reference", "signals"))
    steps = simulation.get("steps", f"an integer in 1..{MAX_STEPS}", lambda v: _is_int(v) and 1 <= v <= MAX_STEPS, SimulationSection.steps)
    reference = _read_reference(simulation, SimulationSection.reference)
    profiles_raw = simulation.get("signals", "a table of signal profiles", lambda v: True, {})
    profiles = _Reader(source, profiles_raw, "simulation.signals", signal_names)
    signal_profiles = tuple(
        (signal_name, _read_profile(profiles, profiles.table[signal_name], signal_name) if signal_name in profiles.table else ((0, 0.0),))
        for signal_name in signal_names
    )

    # Phase 3: expression syntax (table files are read here, relative to the model file).
    def expression(raw: Any, field_name: str) -> Expr:
        if isinstance(raw, str):
            reader = lambda file: _read_table_file(source, field_name, file)  # noqa: E731
            return parse_expression(raw, source, field_name, ("y", "u") + signal_names, read_table=reader)
        return number_expression(raw, source, field_name)

    a = tuple(expression(entry, f"model.a[{i}]") for i, entry in enumerate(a_raw))
    b = expression(b_raw, "model.b")
    parameters = [(f"model.a[{i}]", expr) for i, expr in enumerate(a)] + [("model.b", b)]
    plant_parameters = []
    if plant is not None:
        plant_a = tuple(expression(entry, f"plant.a[{i}]") for i, entry in enumerate(plant[3]))
        plant_b = expression(plant[4], "plant.b")
        plant_parameters = [(f"plant.a[{i}]", expr) for i, expr in enumerate(plant_a)] + [("plant.b", plant_b)]

    # Phase 4: the plant must be explicit: every output and input is a past value.
    for field_name, expr in parameters + plant_parameters:
        for signal in signals_in(expr):
            if signal.name in ("y", "u") and signal.lag < 1:
                raise SpecError(located(source, field_name, (
                    f"term {format_expression(signal)} is not a past value, so the model is not explicit "
                    f"(expected {signal.name}[k-L] with L >= 1, got L = {signal.lag})"
                )))

    # Phase 5: the controller must be causal (section 3.3).
    for field_name, expr in parameters:
        for signal in signals_in(expr):
            needed = delay - signal.lag  # the term at shift tau is signal[k + needed]
            if signal.name == "y" and signal.lag < delay and future == "error":
                raise SpecError(located(source, field_name, (
                    f"term y[k-{signal.lag}] at shift delay = {delay} needs y[k+{needed}], "
                    f"which is not measured yet at sample k (expected y lag >= delay = {delay}, got {signal.lag}); "
                    f'to use predicted outputs set [design] future_outputs = "design" or "model"'
                )))
            if signal.name not in ("y", "u") and signal.lag < delay:
                future_value = f"{signal.name}[k]" if needed == 0 else f"{signal.name}[k+{needed}]"
                raise SpecError(located(source, field_name, (
                    f"term {format_expression(signal)} at shift delay = {delay} needs {future_value}, "
                    f"which is not measured yet at sample k (expected {signal.name} lag >= delay = {delay}, got {signal.lag})"
                )))
            if signal.name == "u" and signal.lag < delay + 1:
                future = "u[k]" if needed == 0 else f"u[k+{needed}]"
                raise SpecError(located(source, field_name, (
                    f"term u[k-{signal.lag}] at shift delay = {delay} needs {future}, "
                    f"which is not known before u[k] is computed "
                    f"(expected u lag >= delay + 1 = {delay + 1}, got {signal.lag})"
                )))

    # Phase 6: poles.
    if len(poles) != n + delay:
        raise design.error("poles", f"wrong number of poles (expected n + delay = {n + delay}, got {len(poles)})")
    for index, pole in enumerate(poles):
        where = f"poles[{index}]"
        if not (math.isfinite(pole.real) and math.isfinite(pole.imag)):
            raise design.error(where, f"pole is not finite (expected a finite number, got {_format_pole(pole)})")
        if abs(pole) >= 1.0:
            raise design.error(where, f"pole not strictly inside the unit circle (expected |p| < 1, got |{_format_pole(pole)}| = {abs(pole)})")
    unmatched = [index for index, pole in enumerate(poles) if pole.imag != 0.0]
    while unmatched:
        index = unmatched.pop(0)
        partner = next((j for j in unmatched if poles[j] == poles[index].conjugate()), None)
        if partner is None:
            raise design.error(f"poles[{index}]", (
                f"complex pole without its conjugate (expected {_format_pole(poles[index].conjugate())} "
                f"among the poles, got {_format_pole(poles[index])} alone)"
            ))
        unmatched.remove(partner)

    # Phase 7: assignable at start: b with all signals zero; and zero history
    # itself well defined: every a_m finite with all signals zero.
    b_at_zero = compile_numeric(b)(_zero_signals)
    if not math.isfinite(b_at_zero) or b_at_zero == 0.0:
        raise SpecError(located(source, "model.b", (
            f"not pole-assignable at start (expected b_tau finite and non-zero with all signals zero, got {b_at_zero!r})"
        )))
    for index, tree in enumerate(a):
        a_at_zero = compile_numeric(tree)(_zero_signals)
        if not math.isfinite(a_at_zero):
            raise SpecError(located(source, f"model.a[{index}]", (
                f"zero history is not defined (expected a finite value with all signals zero, got {a_at_zero!r})"
            )))

    plant_section = None
    if plant is not None:
        plant_section = ModelSection(
            n=plant[1], delay=plant[2], a=plant_a, b=plant_b,
            a_text=tuple(str(entry) for entry in plant[3]), b_text=str(plant[4]), signals=signal_names,
        )
    return Spec(
        name=name,
        model=ModelSection(
            n=n,
            delay=delay,
            a=a,
            b=b,
            a_text=tuple(str(entry) for entry in a_raw),
            b_text=str(b_raw),
            signals=signal_names,
        ),
        design=DesignSection(poles=poles, future_outputs=future),
        plant=plant_section,
        codegen=CodegenSection(
            real=real,
            u_min=None if u_min is None else float(u_min),
            u_max=None if u_max is None else float(u_max),
            du_max=None if du_max is None else float(du_max),
            b_min=float(b_min),
            fixed=fixed,
        ),
        simulation=SimulationSection(steps=steps, reference=reference, signals=signal_profiles),
        format=version,
        source=source,
    )


def _read_fixed(codegen: _Reader, real: str, signal_names: tuple[str, ...]) -> FixedSection:
    """``[codegen.fixed]``: only with ``real = "fixed"``; ranges only of y, r, u and declared signals."""
    if "fixed" not in codegen.table:
        return FixedSection()
    if real != "fixed":
        raise codegen.error("fixed", f'options of the fixed-point controller without it (expected real = "fixed", got real = {real!r})')
    allowed_ranges = ("y", "r", "u") + signal_names
    keys = ("word", "rounding", "headroom", "table_size", "tolerance", "montecarlo_runs", "montecarlo_spread", "montecarlo_noise", "montecarlo_seed")
    keys += tuple(f"range_{name}" for name in allowed_ranges)
    fixed = _Reader(codegen.source, codegen.table["fixed"], "codegen.fixed", keys)
    default = FixedSection()
    word = fixed.get("word", f"one of {', '.join(map(str, FIXED_WORDS))}", lambda v: _is_int(v) and v in FIXED_WORDS, default.word)
    rounding = fixed.get("rounding", f"one of {', '.join(map(repr, ROUNDING_MODES))}", lambda v: v in ROUNDING_MODES, default.rounding)
    headroom = fixed.get("headroom", "a finite number in 1..1e6", lambda v: _is_number(v) and _is_finite(v) and 1 <= v <= 1e6, default.headroom)
    size = fixed.get(
        "table_size", f"an integer in {MIN_TABLE_SIZE}..{MAX_TABLE_SIZE}",
        lambda v: _is_int(v) and MIN_TABLE_SIZE <= v <= MAX_TABLE_SIZE, default.table_size,
    )
    tolerance = fixed.get("tolerance", "a finite number > 0", lambda v: _is_number(v) and _is_finite(v) and v > 0, default.tolerance)
    runs = fixed.get("montecarlo_runs", "an integer in 0..10000", lambda v: _is_int(v) and 0 <= v <= 10_000, default.montecarlo_runs)
    spread = fixed.get("montecarlo_spread", "a finite number in 0..1", lambda v: _is_number(v) and _is_finite(v) and 0 <= v <= 1, default.montecarlo_spread)
    noise = fixed.get("montecarlo_noise", "a finite number >= 0", lambda v: _is_number(v) and _is_finite(v) and v >= 0, default.montecarlo_noise)
    seed = fixed.get("montecarlo_seed", "an integer >= 0", lambda v: _is_int(v) and v >= 0, default.montecarlo_seed)
    ranges = []
    for name in allowed_ranges:
        key = f"range_{name}"
        pair = fixed.get(
            key, "[min, max], two finite numbers",
            lambda v: isinstance(v, list) and len(v) == 2 and all(_is_number(x) and _is_finite(x) for x in v), None,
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


def _read_table_file(source: str, field_name: str, file: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Two columns (x, v) from a CSV file relative to the model file.

    Blank lines and lines starting with ``#`` are skipped, and so is a first
    row that is not numeric (a header). Errors name the CSV row.
    """
    path = Path(source).parent / file

    def bad(what: str) -> SpecError:
        return SpecError(located(source, field_name, f"table file {file!r}: {what}"))

    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise bad(f"not found (expected a CSV file beside the model file, got {str(path)!r})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise bad(f"cannot be read ({getattr(exc, 'strerror', None) or exc})") from None
    x: list[float] = []
    v: list[float] = []
    seen_data = False
    for number, row in enumerate(csv.reader(text.splitlines()), start=1):
        cells = [cell.strip() for cell in row]
        if not any(cells) or cells[0].startswith("#"):
            continue
        if len(cells) != 2:
            raise bad(f"row {number}: expected 2 columns (x, v), got {len(cells)}")
        try:
            values = [float(cell) for cell in cells]
        except ValueError:
            if not seen_data and not x:
                seen_data = True  # a header row
                continue
            raise bad(f"row {number}: not a number (expected x, v as numbers, got {','.join(cells)!r})") from None
        seen_data = True
        for value in values:
            if not math.isfinite(value):
                raise bad(f"row {number}: not finite (expected finite numbers, got {','.join(cells)!r})")
        if x and not values[0] > x[-1]:
            raise bad(f"row {number}: breakpoints must be strictly increasing (expected x > {x[-1]!r}, got {values[0]!r})")
        x.append(values[0])
        v.append(values[1])
    if len(x) < 2:
        raise bad(f"needs at least 2 data rows (expected >= 2, got {len(x)})")
    return tuple(x), tuple(v)


def _zero_signals(name: str, lag: int) -> float:
    return 0.0


def _format_pole(pole: complex) -> str:
    if pole.imag == 0.0:
        return f"{pole.real}"
    return f"{pole.real}{pole.imag:+}j"
