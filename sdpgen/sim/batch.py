"""Perturbed plants, batched: many closed loops at once for Monte Carlo and the fixed-point scaling runs."""

from __future__ import annotations

import math
from typing import Callable, Sequence, TextIO

import numpy as np

from .. import expr as ex
from ..design.assignment import characteristic_polynomial
from ..expr.functions import FUNCTIONS
from ..spec import Spec
from ..contract import ControllerBase
from .profiles import design_response, reference_signal, run_divergence

__all__ = ["perturbed_closed_loops", "diverged_runs", "perturbed_numeric"]


def perturbed_numeric(tree: ex.Expr, factor: Callable[[], np.ndarray]) -> Callable[[Callable[[str, int], np.ndarray]], np.ndarray]:
    """Compile ``tree`` to a function over arrays of runs, each coefficient scaled by ``factor()``.

    ``factor`` is called once per perturbable coefficient (and table value),
    in traversal order, and returns that coefficient's per-run factor.
    """

    def build(node: ex.Expr, exponent: bool = False):
        if isinstance(node, ex.Number):
            value = node.value * (factor() if not node.integer and not exponent else 1.0)
            return lambda lookup: value
        if isinstance(node, ex.NamedConstant):
            return lambda lookup: math.pi
        if isinstance(node, ex.Signal):
            name, lag = node.name, node.lag
            return lambda lookup: lookup(name, lag)
        if isinstance(node, ex.Unary):
            operand = build(node.operand, exponent)
            return (lambda lookup: -operand(lookup)) if node.op == "-" else operand
        if isinstance(node, ex.Binary):
            left = build(node.left, exponent)
            right = build(node.right, exponent or node.op == "**")
            operation = {"+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide, "**": np.power}[node.op]
            return lambda lookup: operation(left(lookup), right(lookup))
        if isinstance(node, ex.Call):
            function = FUNCTIONS[node.func].vector
            args = [build(arg, exponent) for arg in node.args]
            return lambda lookup: function(*(arg(lookup) for arg in args))
        if isinstance(node, ex.Table):
            arg = build(node.arg, exponent)
            x = np.asarray(node.x)
            values = np.stack([value * factor() for value in node.v], axis=-1)  # (runs, points)

            def lookup_table(lookup):
                a = np.asarray(arg(lookup), dtype=float)
                clipped = np.clip(a, x[0], x[-1])
                index = np.clip(np.searchsorted(x, clipped, side="right") - 1, 0, len(x) - 2)
                fraction = (clipped - x[index]) / (x[index + 1] - x[index])
                rows = np.arange(values.shape[0])
                result = values[rows, index] + fraction * (values[rows, index + 1] - values[rows, index])
                return np.where(np.isnan(a), np.nan, result)

            return lookup_table
        raise TypeError(f"not an expression node: {node!r}")

    return build(tree)


def perturbed_closed_loops(
    spec: Spec,
    controllers: Sequence[ControllerBase],
    spread: float,
    noise: float = 0.0,
    seed: int = 0,
    progress: TextIO | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """One closed loop per controller, each against its own perturbed plant, batched.

    Each run scales every floating-point coefficient of the plant's a and b
    (and every table value) by an independent factor uniform in
    [1 - spread, 1 + spread], and adds Gaussian measurement noise of standard
    deviation ``noise``; the plant's output is clamped to its ``y_min``/``y_max``
    (not perturbed); the model file's run is followed. The plant is
    simulated for all runs at once (numpy). The same seed gives the same
    result. Returns y and u, each of shape (runs, steps).
    """
    runs = len(controllers)
    rng = np.random.default_rng(seed)
    section = spec.plant or spec.model
    steps = spec.simulation.steps
    r = reference_signal(spec.simulation.reference, steps)
    signals = {name: reference_signal(profile, steps) for name, profile in spec.simulation.signals}

    def factor() -> np.ndarray:
        return 1.0 + spread * rng.uniform(-1.0, 1.0, runs)

    a_functions = [perturbed_numeric(tree, factor) for tree in section.a]
    b_function = perturbed_numeric(section.b, factor)
    noise_samples = rng.normal(0.0, noise, (runs, steps)) if noise > 0 else np.zeros((runs, steps))
    for controller in controllers:
        controller.reset()
    before = spec.start_values  # at rest at the operating point
    y = np.zeros((runs, steps))
    u = np.zeros((runs, steps))
    ticks = max(1, steps // 20)
    for k in range(steps):

        def lookup(name: str, lag: int, k: int = k) -> np.ndarray:
            index = k - lag
            if index < 0:
                return np.full(runs, before[name])
            if name == "y":
                return y[:, index]
            if name == "u":
                return u[:, index]
            return np.full(runs, signals[name][index])

        with np.errstate(all="ignore"):
            y_k = -sum(f(lookup) * lookup("y", m) for m, f in enumerate(a_functions, start=1))
            y_k = y_k + b_function(lookup) * lookup("u", section.delay)
            if section.y_min is not None or section.y_max is not None:  # the plant's output saturation (NaN stays NaN)
                y_k = np.clip(y_k, section.y_min, section.y_max)
        y[:, k] = y_k
        measured = y_k + noise_samples[:, k]
        extra = [signals[name][k] for name in spec.model.signals]
        for run, controller in enumerate(controllers):
            u[run, k] = controller.step(measured[run], r[k], *extra)
        if progress is not None and (k % ticks == 0 or k == steps - 1):
            done = (k + 1) / steps
            progress.write(f"\rmontecarlo {runs} runs [{'#' * int(30 * done):<30}] {100 * done:5.1f}%")
            progress.flush()
    if progress is not None:
        progress.write("\n")
    return y, u


def diverged_runs(spec: Spec, y: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
    """Which runs (rows of ``y``, with ``u`` when given) diverged by the one divergence rule
    (:func:`sdpgen.contract.divergence`, verify's), against the design response to the model file's reference."""
    steps = y.shape[1]
    r = reference_signal(spec.simulation.reference, steps)
    y_design = design_response(characteristic_polynomial(spec.design.poles), spec.model.delay, r, spec.start[0])
    return run_divergence(spec, y, u, y_design, r).diverged
