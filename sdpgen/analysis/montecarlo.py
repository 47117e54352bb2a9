"""Monte Carlo robustness: the controller against many perturbed plants at once."""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Any, Callable, TextIO

import numpy as np

from .. import expr as ex
from ..design import characteristic_polynomial
from ..sim import design_response, diverged_runs, perturbed_closed_loops, reference_signal
from ..spec import Spec

__all__ = ["MonteCarlo", "monte_carlo", "perturbable_constants"]


def perturbable_constants(tree: ex.Expr) -> list[ex.Number]:
    """The floating-point coefficients of an expression, in traversal order.

    Integer literals and exponents are not coefficients; lags and table
    breakpoints are not numbers here at all. Table values are (see
    :func:`sdpgen.simulate.perturbed_closed_loops`)."""
    found: list[ex.Number] = []

    def visit(node: ex.Expr, exponent: bool = False) -> None:
        if isinstance(node, ex.Number):
            if not node.integer and not exponent:
                found.append(node)
        elif isinstance(node, ex.Unary):
            visit(node.operand, exponent)
        elif isinstance(node, ex.Binary):
            visit(node.left, exponent)
            visit(node.right, exponent or node.op == "**")
        elif isinstance(node, ex.Call):
            for arg in node.args:
                visit(arg, exponent)
        elif isinstance(node, ex.Table):
            visit(node.arg, exponent)

    visit(tree)
    return found




@dataclass(frozen=True)
class MonteCarlo:
    """Results of :func:`monte_carlo`; per-run figures over the runs that did not diverge."""

    runs: int
    spread: float
    noise: float
    seed: int
    k: np.ndarray
    r: np.ndarray
    y_design: np.ndarray
    y: np.ndarray  # (runs, steps): true plant outputs
    diverged: np.ndarray  # (runs,) bool
    rms_error: np.ndarray  # (runs,) RMS of r - y
    max_error: np.ndarray  # (runs,) max |r - y|
    rms_design_deviation: np.ndarray  # (runs,) RMS of y - y_d

    @property
    def diverged_fraction(self) -> float:
        return float(np.mean(self.diverged))

    def summary(self) -> dict[str, float]:
        ok = ~self.diverged
        rms, worst = self.rms_error[ok], self.max_error[ok]

        def pick(values: np.ndarray, function) -> float:
            return float(function(values)) if len(values) else math.nan

        return {
            "runs": self.runs,
            "diverged_fraction": self.diverged_fraction,
            "rms_error_mean": pick(rms, np.mean),
            "rms_error_p5": pick(rms, lambda v: np.percentile(v, 5)),
            "rms_error_p50": pick(rms, np.median),
            "rms_error_p95": pick(rms, lambda v: np.percentile(v, 95)),
            "max_error_max": pick(worst, np.max),
            "rms_design_deviation_p95": pick(self.rms_design_deviation[ok], lambda v: np.percentile(v, 95)),
        }


def monte_carlo(
    spec: Spec,
    controller_factory: Callable[[], Any],
    runs: int,
    spread: float = 0.1,
    noise: float = 0.0,
    seed: int = 0,
    progress: TextIO | None = sys.stderr,
) -> MonteCarlo:
    """Closed loops of the nominal controller against perturbed plants, batched over runs.

    Each run scales every floating-point coefficient of the plant's a and b
    (and every table value) by an independent factor uniform in
    [1 - spread, 1 + spread], and adds Gaussian measurement noise of standard
    deviation ``noise``. The plant is simulated for all runs at once (numpy);
    each run has its own controller (``controller_factory()``, e.g. the
    generated C). The same seed gives the same result.
    """
    steps = spec.simulation.steps
    r = reference_signal(spec.simulation.reference, steps)
    controllers = [controller_factory() for _ in range(runs)]
    y, u = perturbed_closed_loops(spec, controllers, spread, noise, seed, progress)
    y_design = design_response(characteristic_polynomial(spec.design.poles), spec.model.delay, r, spec.start[0])
    with np.errstate(all="ignore"):
        error = r[None, :] - y
        diverged = diverged_runs(spec, y, u)  # the one divergence rule, verify's (sdpgen.contract.divergence)
        rms = np.sqrt(np.mean(error**2, axis=1))
        worst = np.max(np.abs(error), axis=1)
        deviation = np.sqrt(np.mean((y - y_design[None, :]) ** 2, axis=1))
    return MonteCarlo(runs, spread, noise, seed, np.arange(steps), r, y_design, y, diverged, rms, worst, deviation)
