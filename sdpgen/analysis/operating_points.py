"""Operating points: problem regions of a run (scan), equilibria and linearisation."""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, replace
from typing import Callable, Sequence

import numpy as np

from .. import expr as ex
from ..errors import DesignError
from ..sim import Trace, sdp_series
from ..spec import ModelSection, Spec, at_rest
from ..spec import equilibrium_input as solve_equilibrium_input

__all__ = ["Scan", "scan", "equilibrium_input", "linearize"]


@dataclass(frozen=True)
class Scan:
    """Where pole assignability nearly fails, and how large u gets (section 3.1)."""

    min_abs_b: float  # over the trajectory, b_tau{chi_{k+tau}}
    min_abs_b_sample: int
    near_samples: tuple[int, ...]  # samples with |b_tau| below the margin
    margin: float
    max_abs_u: float
    max_abs_u_sample: int
    grid: tuple[tuple[float, float, float], ...]  # (y0, u0, b) at constant operating points
    warnings: tuple[str, ...]


def scan(spec: Spec, trace: Trace, grid_y: Sequence[float] = (), grid_u: Sequence[float] = ()) -> Scan:
    """Off-line investigation of problem regions over a closed-loop trajectory (and a grid)."""
    for label, grid in (("grid_y", grid_y), ("grid_u", grid_u)):
        if not all(math.isfinite(value) for value in grid):
            raise ValueError(f"scan: {label} must hold finite operating points, got {list(grid)!r}"[:200])
    tau = spec.model.delay
    b_tau = sdp_series(spec, trace.y, trace.u, shift=tau, signals=trace.signals)[:, -1]
    start = spec.start_values  # the operating point, else zero history
    b_zero = ex.compile_numeric(spec.model.b)(at_rest(start["y"], start["u"], start))
    margin = max(10.0 * spec.codegen.b_min, 0.1 * abs(b_zero))
    magnitude = np.abs(b_tau)
    finite = np.where(np.isfinite(magnitude), magnitude, np.inf)
    weakest = int(np.argmin(finite))
    near = tuple(int(k) for k in np.nonzero(finite < margin)[0])
    u_abs = np.where(np.isfinite(trace.u), np.abs(trace.u), np.inf)
    largest = int(np.argmax(u_abs))
    warnings = []
    if near:
        warnings.append(
            f"|b_tau| below {margin:.3g} (10 b_min or 10 % of |b| at {'zero' if spec.operating_point is None else 'the operating point'}) at {len(near)} samples, first at k = {near[0]}: "
            "pole assignability nearly fails; gains are held below b_min"
        )
    if not np.all(np.isfinite(trace.u)):
        warnings.append("u is not finite somewhere on the trajectory")
    b_function = ex.compile_numeric(spec.model.b)
    grid = []
    for y0 in grid_y:
        for u0 in grid_u:
            value = b_function(_at_rest(y0, u0))
            grid.append((float(y0), float(u0), float(value)))
            if not math.isfinite(value) or abs(value) < margin:
                warnings.append(f"operating point y = {y0:g}, u = {u0:g}: |b| = {abs(value):.3g} below {margin:.3g}")
    return Scan(
        min_abs_b=float(finite[weakest]),
        min_abs_b_sample=weakest,
        near_samples=near,
        margin=margin,
        max_abs_u=float(u_abs[largest]),
        max_abs_u_sample=largest,
        grid=tuple(grid),
        warnings=tuple(warnings),
    )


# ---------------------------------------------------------------- linearisation


def _at_rest(y0: float, u0: float) -> Callable[[str, int], float]:
    """Signal lookup of a constant operating point: every y is y0, every u is u0, measured signals 0."""
    return at_rest(y0, u0, defaultdict(float))


def equilibrium_input(spec: Spec, y0: float) -> float:
    """The input u0 that holds the model at rest at y = y0 (all signals constant, measured signals 0).

    The operating point's solver (:func:`sdpgen.spec.equilibrium_input`):
    closed form when no SDP depends on u, else every sign change of the
    residual on its logarithmic grid within ``[codegen] u_min``/``u_max``,
    bisected, and the root must be unique.

    Raises
    ------
    DesignError
        If there is no equilibrium input, or more than one (the message lists
        them; give u in ``--at``).
    """
    signals = {name: 0.0 for name in spec.model.signals}
    return solve_equilibrium_input(spec.source, spec.model, y0, signals, spec.codegen, field="--at", error=DesignError)


def linearize(spec: Spec, y0: float, u0: float) -> Spec:
    """A model with constant parameters: every SDP evaluated at y = y0, u = u0 (signals 0).

    The nonlinear model becomes the ``[plant]`` of the result (unless the file
    already had one), so the linear design is verified and simulated against
    the nonlinear plant.
    """

    def at(tree: ex.Expr) -> ex.Number:
        value = ex.compile_numeric(tree)(_at_rest(y0, u0))
        if not math.isfinite(value):
            raise DesignError(f"{spec.source}: model: an SDP is not finite at y = {y0}, u = {u0} (got {value})")
        return ex.Number(value)

    section = spec.model
    linear = ModelSection(
        n=section.n,
        delay=section.delay,
        a=tuple(at(tree) for tree in section.a),
        b=at(section.b),
        a_text=tuple(repr(at(tree).value) for tree in section.a),
        b_text=repr(at(section.b).value),
        signals=section.signals,
        y_min=section.y_min,
        y_max=section.y_max,
    )
    return replace(spec, name=f"{spec.name}_linear", model=linear, plant=spec.plant or section)
