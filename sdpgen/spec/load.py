"""Loading a model file: read it, then validate it in one pass, one function per phase.

This is the only module that reads user files (the model file and, through
:mod:`sdpgen.spec.tables`, its table files). Validation runs before any
maths, in a fixed order, stopping at the first failure:

1. TOML syntax (:func:`load_spec`);
2. keys and types, unknown keys are errors (:func:`sdpgen.spec.sections.read_sections`);
3. expression syntax (:func:`_parse_expressions`);
4. plant explicit: every signal lag >= 1 (:func:`_check_explicit`);
5. controller causal: y lags >= delay, u lags >= delay + 1 (:func:`_check_causal`);
6. poles: count n + delay, finite, inside the unit circle, conjugate pairs (:func:`_check_poles`);
7. assignable at start: b with all signals zero finite and non-zero, the
   a_m finite there too, so that zero history is defined (:func:`_check_start`);
   with an ``[operating_point]`` the same at that point instead, after its
   equilibrium input is solved or checked
   (:func:`sdpgen.spec.operating_point.resolve_operating_point`).

Every failure is a :class:`~sdpgen.errors.SpecError` with a one-line message
``FILE: FIELD: what is wrong (expected ..., got ...)``.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

from ..errors import SpecError, located
from ..expr import Expr, compile_numeric, format_expression, number_expression, parse_expression, signals_in
from .files import FileRefused, read_limited
from .operating_point import at_rest, resolve_operating_point
from .schema import MAX_MODEL_FILE, DesignSection, ModelSection, OperatingPointSection, Spec
from .sections import RawParameters, RawSpec, read_sections
from .tables import read_table_file

__all__ = ["load_spec", "spec_from_mapping"]

Parameters = list[tuple[str, Expr]]  # (field, tree) of a_1 .. a_n and b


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
        raw = read_limited(Path(path), MAX_MODEL_FILE)
    except FileRefused as exc:
        reason = str(exc).replace("too large", "model file too large", 1) if str(exc).startswith("too large") else f"cannot read the model file: {exc}"
        raise SpecError(located(source, "", reason)) from None
    try:
        text = raw.decode("utf-8-sig")  # a UTF-8 byte-order mark is allowed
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
    raw = read_sections(data, source)
    model = _parse_expressions(raw, raw.model, "model", source)
    plant = None if raw.plant is None else _parse_expressions(raw, raw.plant, "plant", source)
    parameters = _parameters(model, "model")
    _check_explicit(source, parameters + ([] if plant is None else _parameters(plant, "plant")))
    _check_causal(source, parameters, model.delay, raw.future_outputs)
    _check_poles(raw)
    point = None
    if raw.operating_point is None:
        _check_start(source, model)
    else:
        given = raw.operating_point
        # the SDPs defined there before the equilibrium solve or check (u0 unknown yet: NaN, where no SDP uses u)
        u_free = not any(signal.name == "u" for tree in model.a + (model.b,) for signal in signals_in(tree))
        if given.u is not None or u_free:
            _check_start(source, model, OperatingPointSection(given.y, math.nan if given.u is None else given.u, given.signals))
        point = resolve_operating_point(source, model, given, raw.codegen, plant is not None)
        _check_start(source, model, point)
    return Spec(
        name=raw.name,
        model=model,
        design=DesignSection(poles=raw.poles, future_outputs=raw.future_outputs),
        plant=plant,
        codegen=raw.codegen,
        simulation=raw.simulation,
        format=raw.format,
        source=source,
        operating_point=point,
        sample_time=raw.sample_time,
        units=raw.units,
    )


def _parse_expressions(raw: RawSpec, parameters: RawParameters, section: str, source: str) -> ModelSection:
    """Phase 3: the a_m and b of one section as trees (table files are read here, relative to the model file)."""

    def expression(entry: Any, field_name: str) -> Expr:
        if isinstance(entry, str):
            reader = lambda file: read_table_file(source, field_name, file)  # noqa: E731
            return parse_expression(entry, source, field_name, ("y", "u") + raw.signals, read_table=reader)
        return number_expression(entry, source, field_name)

    return ModelSection(
        n=parameters.n,
        delay=parameters.delay,
        a=tuple(expression(entry, f"{section}.a[{i}]") for i, entry in enumerate(parameters.a)),
        b=expression(parameters.b, f"{section}.b"),
        a_text=tuple(str(entry) for entry in parameters.a),
        b_text=str(parameters.b),
        signals=raw.signals,
        y_min=parameters.y_min,
        y_max=parameters.y_max,
    )


def _parameters(section: ModelSection, label: str) -> Parameters:
    return [(f"{label}.a[{i}]", tree) for i, tree in enumerate(section.a)] + [(f"{label}.b", section.b)]


def _check_explicit(source: str, parameters: Parameters) -> None:
    """Phase 4: the plant must be explicit: every output and input is a past value."""
    for field_name, expr in parameters:
        for signal in signals_in(expr):
            if signal.name in ("y", "u") and signal.lag < 1:
                raise SpecError(located(source, field_name, (
                    f"term {format_expression(signal)} is not a past value, so the model is not explicit "
                    f"(expected {signal.name}[k-L] with L >= 1, got L = {signal.lag})"
                )))


def _check_causal(source: str, parameters: Parameters, delay: int, future: str) -> None:
    """Phase 5: the controller must be causal (section 3.3)."""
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
                needed_input = "u[k]" if needed == 0 else f"u[k+{needed}]"
                raise SpecError(located(source, field_name, (
                    f"term u[k-{signal.lag}] at shift delay = {delay} needs {needed_input}, "
                    f"which is not known before u[k] is computed "
                    f"(expected u lag >= delay + 1 = {delay + 1}, got {signal.lag})"
                )))


def _check_poles(raw: RawSpec) -> None:
    """Phase 6: n + delay finite poles strictly inside the unit circle, complex ones in conjugate pairs."""
    design, poles = raw.design, raw.poles
    order = raw.model.n + raw.model.delay
    if len(poles) != order:
        raise design.error("poles", f"wrong number of poles (expected n + delay = {order}, got {len(poles)})")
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


def _check_start(source: str, model: ModelSection, point: OperatingPointSection | None = None) -> None:
    """Phase 7: assignable at start (b with all signals zero finite and non-zero) and zero history
    well defined (every a_m finite with all signals zero); with an operating point, the same there."""
    if point is None:
        lookup, state, start = _zero_signals, "with all signals zero", "zero history"
    else:
        lookup = at_rest(point.y, point.u, dict(point.signals))
        shown = (("y", point.y),) + ((("u", point.u),) if not math.isnan(point.u) else ()) + point.signals
        values = ", ".join(f"{name} = {value!r}" for name, value in shown)
        state, start = f"at the operating point {values}", "the operating point"
    b_at_zero = compile_numeric(model.b)(lookup)
    if not math.isfinite(b_at_zero) or b_at_zero == 0.0:
        raise SpecError(located(source, "model.b", (
            f"not pole-assignable at start (expected b_tau finite and non-zero {state}, got {b_at_zero!r})"
            + ("; give an [operating_point] to start the controller at rest elsewhere" if point is None else "")
        )))
    for index, tree in enumerate(model.a):
        a_at_zero = compile_numeric(tree)(lookup)
        if not math.isfinite(a_at_zero):
            raise SpecError(located(source, f"model.a[{index}]", (
                f"{start} is not defined (expected a finite value {state}, got {a_at_zero!r})"
                + ("; give an [operating_point] to start the controller at rest elsewhere" if point is None else "")
            )))


def _zero_signals(name: str, lag: int) -> float:
    return 0.0

def _format_pole(pole: complex) -> str:
    if pole.imag == 0.0:
        return f"{pole.real}"
    return f"{pole.real}{pole.imag:+}j"
