"""The EVA driver: a C main that calls every entry point of one controller over its whole input domain.

The driver is C text written from the controller's routine (the same typed
data its header is laid out from): it declares nondeterministic inputs with
Frama-C's builtins (``__fc_builtin.h``) — every double or float, NaN and the
infinities included, for a floating-point build; every integer of the word
for a fixed-point one — and, in a loop of ``steps`` samples, calls one of
``NAME_init``, ``NAME_init_at``, ``NAME_step`` and ``NAME_track`` chosen
nondeterministically, then ``NAME_status`` (and, for a fixed-point build,
every conversion function). The properties are ACSL assertions, each with
its own name, that EVA evaluates at every call:

* ``u_finite`` — the u of ``NAME_step`` is finite (floating point);
* ``u_within_limits`` — u within [u_min, u_max] where limits are set;
* ``u_rate`` — u within du_max of the last applied u, when a rate limit is
  set (and, with magnitude limits too, the last applied u within them: the
  magnitude limit wins);
* ``state_finite_<member>`` — every stored value of the state is finite
  after each call (floating point);

and, for a fixed-point build, EVA's own alarms on signed overflow.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ..codegen import Routine

__all__ = ["Driver", "Property", "driver_source", "state_values"]

# "TYPE name[d1][d2]" of a struct member declaration.
_MEMBER = re.compile(r"^(?P<type>\w+)\s+(?P<name>\w+)(?P<dims>(?:\[\d+\])*)$")
_DIMENSION = re.compile(r"\[(\d+)\]")


@dataclass(frozen=True)
class Property:
    """One ACSL assertion of the driver."""

    name: str  # the assertion's label
    meaning: str  # what it says, for the report
    line: int = 0  # its line in the driver (how the report's statuses are matched to it)


@dataclass(frozen=True)
class Driver:
    """The driver's C text and the properties it asserts."""

    source: str
    properties: tuple[Property, ...]


def _elements(name: str, dims: str) -> list[str]:
    """Every element of ``name`` with the dimensions ``dims`` ("[3][2]"), as C lvalue suffixes."""
    paths = [name]
    for size in (int(text) for text in _DIMENSION.findall(dims)):
        paths = [f"{path}[{index}]" for path in paths for index in range(size)]
    return paths


def state_values(routine: Routine) -> list[str]:
    """C lvalues, relative to the state, of every stored value of the routine's value type.

    The gain set is expanded member by member; the status word (unsigned) is left out.
    """
    gains = []
    for field in routine.gain_fields:
        match = _MEMBER.match(field.declaration)
        if match and match["type"] == routine.value_type:
            gains += _elements(match["name"], match["dims"])
    values = []
    for field in routine.state_fields:
        match = _MEMBER.match(field.declaration)
        if not match:
            continue
        if match["type"] == routine.value_type:
            values += _elements(match["name"], match["dims"])
        elif match["type"] == f"{routine.name}_gain_set":
            values += [f"{path}.{member}" for path in _elements(match["name"], match["dims"]) for member in gains]
    return values


def _label(path: str) -> str:
    return re.sub(r"_+", "_", re.sub(r"\W", "_", path)).strip("_")


def _input_helpers(routine: Routine, floating: bool, real: str) -> list[str]:
    T = routine.value_type
    if floating:
        interval = "Frama_C_float_interval" if real == "float" else "Frama_C_double_interval"
        largest = routine.largest  # type: ignore[attr-defined]
        return [
            f"/* Any {real}: every finite value (denormals included), both infinities, NaN. */",
            f"static {T} any_value(void)",
            "{",
            "    switch (Frama_C_interval(0, 3)) {",
            f"    case 0: return ({T})INFINITY;",
            f"    case 1: return -({T})INFINITY;",
            f"    case 2: return ({T})NAN;",
            f"    default: return {interval}(-{largest}, {largest});",
            "    }",
            "}",
            "",
        ]
    word = routine.word  # type: ignore[attr-defined]
    lines = [
        f"/* Any {word}-bit integer. */",
        f"static {T} any_value(void)",
        "{",
        f"    return ({T})Frama_C_interval(INT{word}_MIN, INT{word}_MAX);",
        "}",
        "",
        "/* Any double: every finite value, both infinities, NaN (the conversions' argument). */",
        "static double any_double(void)",
        "{",
        "    switch (Frama_C_interval(0, 3)) {",
        "    case 0: return (double)INFINITY;",
        "    case 1: return -(double)INFINITY;",
        "    case 2: return (double)NAN;",
        "    default: return Frama_C_double_interval(-1.7976931348623157e+308, 1.7976931348623157e+308);",
        "    }",
        "}",
        "",
    ]
    return lines


def driver_source(routine: Routine, real: str, steps: int = 1000) -> Driver:
    """The driver of ``routine`` (real type ``real``: "double", "float" or "fixed") over ``steps`` samples.

    Parameters
    ----------
    routine : Routine
        The controller's routine (:func:`sdpgen.codegen.controller_routine` or
        :func:`sdpgen.codegen.fixed_routine`).
    real : str
        The build's real type.
    steps : int
        Samples of the loop.

    Returns
    -------
    Driver
    """
    N, T = routine.name, routine.value_type
    floating = real != "fixed"
    signals = [signal.name for signal in routine.signals]
    limits = routine.limits
    properties: list[Property] = []
    lines = [
        f"/* EVA driver of {N}, written by sdpgen prove: every entry point, every input, {steps} samples. */",
        "#include \"__fc_builtin.h\"",
        "#include <math.h>",
        "#include <stdint.h>",
        f"#include \"{N}.h\"",
        "",
    ]
    lines += _input_helpers(routine, floating, real)
    lines += ["int main(void)", "{", f"    {N}_state s;", f"    {T} u;", f"    {T} u_last;", "    unsigned status;", "    int k;"]
    lines += [f"    {T} {name};" for name in signals]
    if limits.upper is not None:
        lines.append(f"    const {T} u_max = {limits.upper};")
    if limits.lower is not None:
        lines.append(f"    const {T} u_min = {limits.lower};")
    if limits.rate is not None:
        rate_type = routine.wide_type if not floating else T  # type: ignore[attr-defined]
        lines.append(f"    const {rate_type} du_max = {limits.rate};")
    lines += [f"    {N}_init(&s);", f"    for (k = 0; k < {steps}; ++k) {{"]
    lines += [f"        {name} = any_value();" for name in signals]
    arguments = "".join(f", {name}" for name in signals)
    lines += [
        "        switch (Frama_C_interval(0, 3)) {",
        "        case 0:",
        "            u_last = s.u[0];",
        f"            u = {N}_step(&s, any_value(), any_value(){arguments});",
    ]
    if floating:
        lines.append("            /*@ assert u_finite: \\is_finite(u); */")
        properties.append(Property("u_finite", f"u of {N}_step is finite"))
    def within(value: str) -> list[str]:
        return ([f"u_min <= {value}"] if limits.lower is not None else []) + ([f"{value} <= u_max"] if limits.upper is not None else [])

    bounds = within("u")
    if bounds:
        lines.append(f"            /*@ assert u_within_limits: {' && '.join(bounds)}; */")
        properties.append(Property("u_within_limits", f"u of {N}_step within [u_min, u_max]"))
    if limits.rate is not None:
        premise = within("u_last")
        condition = "u_last - du_max <= u && u <= u_last + du_max"
        if floating:  # the code's own sums, rounded as it rounds them
            rounding = "\\round_float" if real == "float" else "\\round_double"
            condition = f"{rounding}(\\NearestEven, u_last - du_max) <= u && u <= {rounding}(\\NearestEven, u_last + du_max)"
        text = f"({' && '.join(premise)}) ==> ({condition})" if premise else condition
        lines.append(f"            /*@ assert u_rate: {text}; */")
        properties.append(Property("u_rate", f"u of {N}_step within du_max of the last applied u"))
    lines += [
        "            break;",
        "        case 1:",
        f"            {N}_track(&s, any_value(), any_value(){arguments}, any_value());",
        "            break;",
        "        case 2:",
        f"            {N}_init_at(&s, any_value(), any_value(){arguments});",
        "            break;",
        "        default:",
        f"            {N}_init(&s);",
        "            break;",
        "        }",
        f"        status = {N}_status(&s);",
        "        (void)status;",
    ]
    if floating:
        for path in state_values(routine):
            label = f"state_finite_{_label(path)}"
            lines.append(f"        /*@ assert {label}: \\is_finite(s.{path}); */")
            properties.append(Property(label, f"stored {path} is finite after every call"))
    else:
        for conversion in routine.formats:  # type: ignore[attr-defined]
            lines.append(f"        (void){N}_{conversion.signal}_from_real(any_double());")
            lines.append(f"        (void){N}_{conversion.signal}_to_real(any_value());")
    lines += ["    }", "    return 0;", "}", ""]
    where = {}
    for number, line in enumerate(lines, start=1):
        match = re.search(r"/\*@ assert (\w+):", line)
        if match:
            where[match[1]] = number
    return Driver("\n".join(lines), tuple(Property(p.name, p.meaning, where[p.name]) for p in properties))
