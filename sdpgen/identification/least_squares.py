"""A baseline estimator: the SDPs as tables on fixed breakpoints, fitted at once by linear least squares.

Each varying SDP is the model file's ``table()`` of its scheduling variable
chi_i on ``knots`` equally spaced breakpoints over the range chi_i visits,
p_i(chi) = sum_j v_ij h_j(chi) with the hat functions h_j of the table's
linear interpolation; a constant SDP is one coefficient. The one-step
prediction y_k = sum_i phi_i,k p_i(chi_i,k) is then linear in every table
value, so one least-squares solve of the stacked regressors phi_i h_j(chi_i)
fits all SDPs jointly (no smoothing, no iteration, no noise-variance ratio).
The covariance of the values is sigma^2 (A'A)^+ (A the stacked regressors,
sigma^2 the residual sum of squares over N - rank(A)); an SDP's standard
error at a sample is sqrt(h' C_i h), h the hat weights there and C_i its
block of the covariance. The effective number of parameters is rank(A).

It is the baseline the backfitting (:mod:`.backfitting`) is judged against:
it cannot follow an SDP between breakpoints, and a breakpoint in a sparsely
visited stretch is poorly determined (a wide band, which the reduction to
the fewest breakpoints, :func:`~.tables.choose_knots`, then takes into account).
The registry (:mod:`.estimators`) offers it as ``LS``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import UsageError
from .data import Log
from .fit import FitOptions, SdpCurve, SdpEstimate
from .structure import Structure, regression
from .tables import MAX_KNOTS, flat_range, hat_basis

__all__ = ["LeastSquaresTables"]


@dataclass(frozen=True)
class LeastSquaresTables:
    """The least-squares estimator: each varying SDP a table on ``knots`` fixed breakpoints."""

    knots: int = MAX_KNOTS  # equally spaced breakpoints over each state's visited range, >= 2

    def __post_init__(self) -> None:
        if isinstance(self.knots, bool) or not isinstance(self.knots, int) or self.knots < 2:
            raise UsageError(f"knots: expected an integer >= 2 (breakpoints of a table), got {self.knots!r:.20}")

    def __call__(self, log: Log, structure: Structure, options: FitOptions = FitOptions()) -> SdpEstimate:
        """The SDPs of ``structure`` on ``log`` by one joint least-squares solve; see the module docstring."""
        layout = regression(log, structure, options.start)
        bases = [self._basis(layout.states[:, i]) if state is not None else None
                 for i, state in enumerate(structure.states)]
        blocks = [layout.phi[:, i:i + 1] * (basis if basis is not None else 1.0) for i, basis in enumerate(bases)]
        design = np.hstack(blocks)
        theta, _, rank, _ = np.linalg.lstsq(design, layout.z, rcond=None)
        residual = layout.z - design @ theta
        sigma2 = float(residual @ residual) / max(len(residual) - rank, 1)
        covariance = sigma2 * np.linalg.pinv(design.T @ design)
        values = np.empty_like(layout.phi)
        curves = []
        at = 0
        for i, (name, state, basis) in enumerate(zip(structure.names, structure.states, bases)):
            size = 1 if basis is None else basis.shape[1]
            coefficients, block = theta[at:at + size], covariance[at:at + size, at:at + size]
            at += size
            if basis is None:
                values[:, i] = coefficients[0]
                curves.append(SdpCurve(name, None, np.zeros(1), coefficients.copy(), np.sqrt(np.diag(block)), None, 1.0))
                continue
            values[:, i] = basis @ coefficients
            order = np.argsort(layout.states[:, i], kind="stable")
            weights = basis[order]
            se = np.sqrt(np.maximum(np.einsum("kj,jl,kl->k", weights, block, weights), 0.0))
            curves.append(SdpCurve(name, state, layout.states[order, i].copy(), values[order, i].copy(), se, None, float(size)))
        return SdpEstimate(structure, values, curves, residual, float(rank), 1)

    def _basis(self, x: np.ndarray) -> np.ndarray:
        """The hat weights of ``knots`` breakpoints over the range of ``x`` (one column of ones when x does not vary)."""
        lo, hi = float(np.min(x)), float(np.max(x))
        if flat_range(lo, hi):
            return np.ones((len(x), 1))
        return hat_basis(x, np.linspace(lo, hi, self.knots))
