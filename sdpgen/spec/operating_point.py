"""Phase 7 of validation with an ``[operating_point]``: the equilibrium input and the start checks.

:func:`equilibrium_input` is sdpgen's one equilibrium solver: the
``[operating_point]`` and ``sdpgen linearize`` (through
:func:`sdpgen.analysis.equilibrium_input`) both solve u0 here.

At rest at an operating point every stored y is y0, every stored u is u0 and
each measured signal holds its value, so the model reads
``y0 = -sum a_m(chi) y0 + b(chi) u0``. Without ``u`` in the section u0 is
solved from that equation: in closed form when no SDP depends on u, else by a
scan for sign changes of the residual over a logarithmic grid (within the
input limits when they are given) and bisection of each to full precision.
No root, or more than one, is a :class:`~sdpgen.errors.SpecError` asking for
``u``. A written u must be an equilibrium of the model (unless a ``[plant]``
is simulated instead), so that the loop really starts at rest.
"""

from __future__ import annotations

import math
from typing import Callable

from ..errors import SdpgenError, SpecError, located
from ..expr import Lookup, compile_numeric, signals_in
from .schema import CodegenSection, ModelSection, OperatingPointSection
from .sections import RawOperatingPoint

__all__ = ["at_rest", "equilibrium_input", "resolve_operating_point", "EQUILIBRIUM_GRID"]

#: Magnitudes the scan for an equilibrium input visits, both signs and 0: 20 a decade from 1e-6 to 1e6.
EQUILIBRIUM_GRID = tuple(10.0 ** (exponent / 20.0) for exponent in range(-120, 121))
_RESIDUAL_TOLERANCE = 1e-6  # relative: a written u0 (or a bisected root) must leave at most this residual


def at_rest(y0: float, u0: float, signals: dict[str, float]) -> Lookup:
    """The signal lookup of a constant operating point: every y lag is y0, every u lag u0, each signal its value."""
    return lambda name, lag: y0 if name == "y" else (u0 if name == "u" else signals[name])


def _residual(model: ModelSection, y0: float, signals: dict[str, float]) -> Callable[[float], tuple[float, float]]:
    """u0 -> (y0 + sum a_m y0 - b u0, the scale it is judged against)."""
    a = [compile_numeric(tree) for tree in model.a]
    b = compile_numeric(model.b)

    def residual(u0: float) -> tuple[float, float]:
        lookup = at_rest(y0, u0, signals)
        restoring = sum(f(lookup) for f in a) * y0
        driving = b(lookup) * u0
        value = y0 + restoring - driving
        return value, max(1.0, abs(y0), abs(restoring), abs(driving))

    return residual


def _bisect(function: Callable[[float], float], left: float, right: float, left_negative: bool) -> float:
    """A sign change of ``function`` between ``left`` and ``right``, narrowed until no double lies between."""
    for _ in range(4096):
        middle = 0.5 * (left + right)
        if not left < middle < right:
            break
        value = function(middle)
        if value == 0.0:
            return middle
        if math.isnan(value):  # undefined inside the bracket: keep the half whose end is defined
            value = -1.0 if left_negative else 1.0
        if (value < 0.0) == left_negative:
            left = middle
        else:
            right = middle
    return 0.5 * (left + right)


def equilibrium_input(
    source: str, model: ModelSection, y0: float, signals: dict[str, float], options: CodegenSection | None = None,
    *, field: str = "operating_point.u", error: type[SdpgenError] = SpecError,
) -> float:
    """The input u0 that holds ``model`` at rest at y = y0 (and the signals at their values).

    Parameters
    ----------
    source : str
        The model file, for messages.
    model : ModelSection
    y0 : float
    signals : dict
        The value of each declared measured signal at rest.
    options : CodegenSection, optional
        Its ``u_min``/``u_max`` bound the search when given.
    field : str
        Where a message puts the blame: the place u0 can be written instead.
    error : type
        The exception raised (``linearize`` raises :class:`~sdpgen.errors.DesignError`).

    Returns
    -------
    float
        The unique equilibrium input: closed form when no SDP depends on u,
        else a root of the residual found on :data:`EQUILIBRIUM_GRID`
        (within the limits) and bisected to full precision.

    Raises
    ------
    SpecError
        (or ``error``) If there is none, or more than one (u0 then has to be
        written at ``field``), or it is not finite.
    """
    residual = _residual(model, y0, signals)
    where = f"at y = {y0!r}" + "".join(f", {name} = {value!r}" for name, value in signals.items())
    uses_u = any(signal.name == "u" for tree in model.a + (model.b,) for signal in signals_in(tree))
    if not uses_u:
        lookup = at_rest(y0, 0.0, signals)
        b = compile_numeric(model.b)(lookup)
        holding = y0 + sum(compile_numeric(tree)(lookup) for tree in model.a) * y0
        if math.isfinite(b) and b != 0.0 and math.isfinite(holding):
            u0 = holding / b
            if math.isfinite(u0):
                return u0
        if b == 0.0 and holding == 0.0:
            raise error(located(source, field, (
                f"the equilibrium input {where} is not unique (expected one input u0 with y0 = -sum a_m y0 + b u0, "
                "got b = 0 there, so every u0 holds y0); give u"
            )))
        raise error(located(source, field, (
            f"no finite equilibrium input {where} (expected y0 = -sum a_m y0 + b u0 to have a finite solution, "
            f"got b = {b!r} and (1 + sum a_m) y0 = {holding!r}); give u or change the operating point"
        )))
    low = -math.inf if options is None or options.u_min is None else options.u_min
    high = math.inf if options is None or options.u_max is None else options.u_max
    grid = sorted({0.0, *EQUILIBRIUM_GRID, *(-value for value in EQUILIBRIUM_GRID)} | {v for v in (low, high) if math.isfinite(v)})
    grid = [value for value in grid if low <= value <= high]
    values = [residual(value)[0] for value in grid]
    roots: list[float] = []
    for index, (point, value) in enumerate(zip(grid, values)):
        if value == 0.0:
            roots.append(point)
            continue
        if index + 1 < len(grid):
            following = values[index + 1]
            if math.isfinite(value) and math.isfinite(following) and following != 0.0 and (value < 0.0) != (following < 0.0):
                roots.append(_bisect(lambda u: residual(u)[0], point, grid[index + 1], value < 0.0))
    roots = [root for root in roots if _is_root(residual, root)]  # drops poles, where the residual only changes sign
    span = f"[{grid[0]:g}, {grid[-1]:g}]"
    if not roots:
        raise error(located(source, field, (
            f"no equilibrium input {where} (expected an input u0 in {span} with y0 = -sum a_m y0 + b u0, "
            f"found none on a grid of {len(grid)} inputs); give u or change the operating point"
        )))
    if len(roots) > 1:
        shown = ", ".join(f"{root:.6g}" for root in roots[:5]) + (", ..." if len(roots) > 5 else "")
        raise error(located(source, field, (
            f"the equilibrium input {where} is not unique (expected one input u0 in {span} with "
            f"y0 = -sum a_m y0 + b u0, got {len(roots)}: {shown}); give u"
        )))
    return roots[0]


def _is_root(residual: Callable[[float], tuple[float, float]], u0: float) -> bool:
    value, scale = residual(u0)
    return math.isfinite(value) and abs(value) <= _RESIDUAL_TOLERANCE * scale


def resolve_operating_point(
    source: str, model: ModelSection, raw: RawOperatingPoint, options: CodegenSection, plant_given: bool,
) -> OperatingPointSection:
    """The operating point with u0 solved (or a written u0 checked against the model).

    Raises
    ------
    SpecError
        If u0 cannot be solved uniquely, or a written u0 does not hold the
        model at rest (only without a ``[plant]``: a mismatch study may start
        the model off rest).
    """
    signals = dict(raw.signals)
    if raw.u is None:
        u0 = equilibrium_input(source, model, raw.y, signals, options)
        return OperatingPointSection(y=raw.y, u=u0, signals=raw.signals, u_given=False)
    if not plant_given:
        value, scale = _residual(model, raw.y, signals)(raw.u)
        if not (math.isfinite(value) and abs(value) <= _RESIDUAL_TOLERANCE * scale):
            try:
                hint = f"e.g. u = {equilibrium_input(source, model, raw.y, signals, options)!r}, or omit u to solve it"
            except SpecError:
                hint = "or omit u to solve it"
            raise SpecError(located(source, "operating_point.u", (
                f"not an equilibrium input of the model at y = {raw.y!r} (expected u0 with y0 = -sum a_m y0 + b u0 "
                f"within {_RESIDUAL_TOLERANCE:g} relative, {hint}; got u = {raw.u!r}, residual {value:.3g})"
            )))
    return OperatingPointSection(y=raw.y, u=raw.u, signals=raw.signals, u_given=True)
