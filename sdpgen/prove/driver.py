"""The EVA driver: a C main that calls every entry point of one controller over its whole input domain.

The driver is laid out by ``templates/eva_driver.c.j2`` from the controller's
routine (the same typed data its header is laid out from; the assertions'
conditions are decided here): it declares nondeterministic inputs with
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

from ..codegen import Routine, environment

__all__ = ["Driver", "Property", "driver_source", "state_values"]

# "TYPE name[d1][d2]" of a struct member declaration.
_MEMBER = re.compile(r"^(?P<type>\w+)\s+(?P<name>\w+)(?P<dims>(?:\[[\[\]0-9]*)?)$")  # dims: "" or "[3][2]", read by _DIMENSION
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


def driver_source(routine: Routine, real: str, steps: int = 1000) -> Driver:
    """The driver of ``routine`` (real type ``real``: "double", "float" or "fixed") over ``steps`` samples.

    Parameters
    ----------
    routine : Routine
        The controller's routine (:func:`sdpgen.codegen.floating_routine` or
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
    limits = routine.limits
    constants = []  # the limits the assertions compare with, as the C declares them
    if limits.upper is not None:
        constants.append(f"{T} u_max = {limits.upper}")
    if limits.lower is not None:
        constants.append(f"{T} u_min = {limits.lower}")
    if limits.rate is not None:
        constants.append(f"{T if floating else routine.wide_type} du_max = {limits.rate}")  # type: ignore[attr-defined]
    properties: list[Property] = []
    step_assertions: list[tuple[str, str]] = []
    if floating:
        step_assertions.append(("u_finite", "\\is_finite(u)"))
        properties.append(Property("u_finite", f"u of {N}_step is finite"))

    def within(value: str) -> list[str]:
        return ([f"u_min <= {value}"] if limits.lower is not None else []) + ([f"{value} <= u_max"] if limits.upper is not None else [])

    bounds = within("u")
    if bounds:
        step_assertions.append(("u_within_limits", " && ".join(bounds)))
        properties.append(Property("u_within_limits", f"u of {N}_step within [u_min, u_max]"))
    if limits.rate is not None:
        premise = within("u_last")
        condition = "u_last - du_max <= u && u <= u_last + du_max"
        if floating:  # the code's own sums, rounded as it rounds them
            rounding = "\\round_float" if real == "float" else "\\round_double"
            condition = f"{rounding}(\\NearestEven, u_last - du_max) <= u && u <= {rounding}(\\NearestEven, u_last + du_max)"
        step_assertions.append(("u_rate", f"({' && '.join(premise)}) ==> ({condition})" if premise else condition))
        properties.append(Property("u_rate", f"u of {N}_step within du_max of the last applied u"))
    state_assertions = [(f"state_finite_{_label(path)}", path) for path in state_values(routine)] if floating else []
    properties += [Property(label, f"stored {path} is finite after every call") for label, path in state_assertions]
    source = environment().get_template("eva_driver.c.j2").render(
        N=N, T=T, real=real, steps=steps, floating=floating,
        interval="Frama_C_float_interval" if real == "float" else "Frama_C_double_interval",
        largest=routine.largest if floating else "",  # type: ignore[attr-defined]
        word=routine.word if not floating else 0,  # type: ignore[attr-defined]
        signals=[signal.name for signal in routine.signals],
        arguments="".join(f", {signal.name}" for signal in routine.signals),
        constants=constants, step_assertions=step_assertions, state_assertions=state_assertions,
        conversions=[] if floating else [conversion.signal for conversion in routine.formats],  # type: ignore[attr-defined]
    )
    where = {}
    for number, line in enumerate(source.splitlines(), start=1):
        match = re.search(r"/\*@ assert (\w+):", line)
        if match:
            where[match[1]] = number
    return Driver(source, tuple(Property(p.name, p.meaning, where[p.name]) for p in properties))
