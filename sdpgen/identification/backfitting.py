"""The default estimator: the SDPs by backfitting random walks along their sorted states.

The model is y_k = sum_i phi_i,k p_i(chi_i,k) + e_k with phi = (-y_{k-1}, ...,
-y_{k-n}, u_{k-delay}) and each p_i a function of one lagged variable chi_i
(Young, McKenna & Bruun 2001; CAPTAIN ``sdp``). For each varying SDP in turn
the partial residual r_i = y - sum_{j != i} phi_j p_j is formed, the samples
are sorted by chi_i, and p_i is estimated as a random walk (RW, order 1) or
integrated random walk (IRW, order 2) along the sorted order:

    r_i[t] = phi_i[t] p[t] + e[t],   (Delta^d p)[t] = eta[t],   var(eta) = NVR var(e).

The Kalman filter and fixed-interval smoother of that state-space model with a
diffuse initial state give the same estimate as the banded linear system
(H'H + D'D / NVR) p = H' r (the smoother is the information-form solution,
Kohn & Ansley 1987), and its prediction-error-decomposition likelihood the
same concentrated value, (N - d) ln(S / (N - d)) + ln det A - (N - d) ln(1/NVR);
both are computed here with one banded Cholesky factorisation (O(N), no Python
loop), which is what keeps 10^5 samples fast. The NVR maximises that
likelihood (bounded search over log10 NVR), the standard errors are the
smoothed covariance sigma^2 diag(A^-1) (a Takahashi recursion on the factor),
and the smoother's effective degrees of freedom are trace(H A^-1 H').
After every sweep the constant SDPs and a scale factor of each varying curve are
refitted jointly by least squares (see :func:`_constants`).

:class:`Backfitting` is an :class:`~sdpgen.identification.fit.Estimator`; the
registry (:mod:`.estimators`) offers it as ``RW`` (order 1) and ``IRW`` (order 2).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from .data import Log
from .fit import FitOptions, SdpCurve, SdpEstimate
from .structure import Regression, Structure, regression

__all__ = ["Backfitting", "Smoothed", "smooth", "LOG10_NVR_BOUNDS", "RANDOM_WALK", "INTEGRATED_RANDOM_WALK"]

RANDOM_WALK, INTEGRATED_RANDOM_WALK = 1, 2  # the order d of the random walk: RW, IRW
LOG10_NVR_BOUNDS = (-9.0, 2.0)


def _penalty(N: int, order: int) -> np.ndarray:
    """D'D of the order-d difference operator in the upper banded form of cholesky_banded."""
    coefficients = np.array([1.0, -1.0]) if order == 1 else np.array([1.0, -2.0, 1.0])
    bands = np.zeros((order + 1, N))
    rows = N - order
    for j in range(order + 1):  # offset j: entry (i, i + j) = sum over rows r of c[i - r] c[i + j - r]
        diagonal = np.zeros(N - j)
        for a in range(order + 1 - j):
            diagonal[a:a + rows] += coefficients[a] * coefficients[a + j]
        bands[order - j, j:] = diagonal
    return bands


@dataclass
class Smoothed:
    """The smoother's estimate along one sorted order."""

    p: np.ndarray  # the estimate at each (sorted) sample
    factor: np.ndarray  # the upper banded Cholesky factor of A = H'H + D'D / NVR
    nll: float  # the concentrated -2 ln L (up to a constant)
    sigma2: float  # the estimated observation noise variance


def smooth(z: np.ndarray, h: np.ndarray, nvr: float, order: int, penalty: np.ndarray | None = None) -> Smoothed:
    """The FIS estimate of p along the given (sorted) order, and the concentrated -2 ln L."""
    from scipy.linalg import cho_solve_banded, cholesky_banded  # scipy loads when identifying, not with sdpgen
    N = len(z)
    if penalty is None:
        penalty = _penalty(N, order)
    lam = 1.0 / nvr
    bands = lam * penalty
    bands[-1] += h * h + 1e-12 * (float(np.mean(h * h)) + 1e-300)
    factor = cholesky_banded(bands, lower=False, check_finite=False)
    p = cho_solve_banded((factor, False), h * z, check_finite=False)
    rough = np.diff(p, n=order)
    S = float(np.sum((z - h * p) ** 2) + lam * np.sum(rough * rough))
    dof = max(N - order, 1)
    nll = dof * np.log(max(S, 1e-300) / dof) + 2.0 * float(np.sum(np.log(factor[-1]))) - dof * np.log(lam)
    return Smoothed(p, factor, float(nll), S / dof)


def _ml_nvr(z: np.ndarray, h: np.ndarray, order: int, penalty: np.ndarray) -> float:
    from scipy.optimize import minimize_scalar
    result = minimize_scalar(
        lambda q: smooth(z, h, 10.0 ** q, order, penalty).nll,
        bounds=LOG10_NVR_BOUNDS, method="bounded", options={"xatol": 0.05, "maxiter": 40},
    )
    return float(10.0 ** result.x)


def _inverse_diagonal(factor: np.ndarray) -> np.ndarray:
    """diag(A^-1) from the upper banded Cholesky factor U of A = U'U (Takahashi's recursion)."""
    b = factor.shape[0] - 1
    N = factor.shape[1]
    off = [factor[b - j, j:].tolist() for j in range(b + 1)]  # off[j][i] = U[i, i + j]
    sig = [[0.0] * (N - j) for j in range(b + 1)]  # sig[j][i] = Sigma[i, i + j]
    for i in range(N - 1, -1, -1):
        uii = off[0][i]
        reach = min(b, N - 1 - i)
        for j in range(reach, 0, -1):
            s = 0.0
            for k in range(1, reach + 1):
                d = k - j
                s += off[k][i] * (sig[d][i + j] if d >= 0 else sig[-d][i + k])
            sig[j][i] = -s / uii
        s = 0.0
        for k in range(1, reach + 1):
            s += off[k][i] * sig[k][i]
        sig[0][i] = (1.0 / uii - s) / uii
    return np.asarray(sig[0])


def _constants(z: np.ndarray, Phi: np.ndarray, P: np.ndarray, varying: list[int]) -> None:
    """The constants and a scale of each varying curve, jointly by least squares.

    Backfitting alone converges slowly when a constant SDP's regressor is nearly
    collinear with a varying one's (a level traded between them, 100+ passes);
    this joint step after every sweep moves the levels at once.
    """
    columns = [Phi[:, i] * P[:, i] if i in varying else Phi[:, i] for i in range(Phi.shape[1])]
    theta, *_ = np.linalg.lstsq(np.column_stack(columns), z, rcond=None)
    for i, value in enumerate(theta):
        if i in varying:
            P[:, i] *= value
        else:
            P[:, i] = value


@dataclass(frozen=True)
class Backfitting:
    """The backfitting estimator: each varying SDP a random walk of ``order`` along its sorted state."""

    order: int = RANDOM_WALK  # the random walk's order d: 1 (RW) or 2 (IRW)
    max_iter: int = 30  # at most this many passes over the SDPs
    screening_iter: int = 8  # ... when the fit only ranks structures (FitOptions.screening)
    nvr_iters: int = 30  # the NVRs are re-estimated by ML on the first passes only
    tol: float = 1e-4  # stop when the largest relative change of an SDP in a pass is below this
    nvr: Mapping[str, float] = field(default_factory=dict)  # fixed NVRs by SDP name (the others by ML)
    bands: bool = True  # compute the standard errors (Takahashi's recursion), else NaN

    def __call__(self, log: Log, structure: Structure, options: FitOptions = FitOptions()) -> SdpEstimate:
        """The SDPs of ``structure`` on ``log`` by backfitting; see the module docstring."""
        order = self.order
        fixed = self.nvr
        layout = regression(log, structure, options.start)
        z, Phi = layout.z, layout.phi
        N = Phi.shape[0]
        theta, *_ = np.linalg.lstsq(Phi, z, rcond=None)
        P = np.tile(theta, (N, 1))
        varying = [i for i, state in enumerate(structure.states) if state is not None]
        orders = {i: np.argsort(layout.states[:, i], kind="stable") for i in varying}
        penalty = _penalty(N, order)
        nvrs = {i: fixed.get(structure.names[i], 0.0) for i in varying}
        factors: dict[int, np.ndarray] = {}
        iteration = 0
        for iteration in range(1, (self.screening_iter if options.screening else self.max_iter) + 1):
            change = 0.0
            for i in varying:
                o = orders[i]
                partial = z - np.sum(Phi * P, axis=1) + Phi[:, i] * P[:, i]
                zs, hs = partial[o], Phi[o, i]
                if iteration <= self.nvr_iters and structure.names[i] not in fixed:
                    previous = nvrs[i]
                    nvrs[i] = _ml_nvr(zs, hs, order, penalty)
                    if previous > 0.0:
                        change = max(change, abs(np.log10(nvrs[i] / previous)) * 1e-2)
                result = smooth(zs, hs, nvrs[i], order, penalty)
                new = np.empty(N)
                new[o] = result.p
                scale = float(np.max(np.abs(P[:, i]))) + 1e-12
                change = max(change, float(np.max(np.abs(new - P[:, i]))) / scale)
                P[:, i] = new
                factors[i] = result.factor
            _constants(z, Phi, P, varying)
            if change < self.tol:
                break
        residual = z - np.sum(Phi * P, axis=1)
        sigma2 = float(np.mean(residual ** 2))
        curves, edf = self._curves(structure, layout, P, orders, _Smoothers(factors, nvrs), sigma2)
        return SdpEstimate(structure, P, curves, residual, edf, iteration)

    def _curves(self, structure: Structure, layout: Regression, P: np.ndarray, orders: dict[int, np.ndarray],
                smoothers: _Smoothers, sigma2: float) -> tuple[list[SdpCurve], float]:
        """Each SDP against its sorted state with its standard errors, and the total effective number of parameters."""
        Phi, X = layout.phi, layout.states
        curves = []
        edf = 0.0
        for i, (name, state) in enumerate(zip(structure.names, structure.states)):
            if state is None:
                h = Phi[:, i]
                se = np.sqrt(sigma2 / max(float(h @ h), 1e-300))
                curves.append(SdpCurve(name, None, np.zeros(1), P[:1, i].copy(), np.array([se]), 0.0, 1.0))
                edf += 1.0
                continue
            o = orders[i]
            h = Phi[o, i]
            if self.bands:
                diag = _inverse_diagonal(smoothers.factors[i])
                dof_i = float(np.sum(h * h * diag))
                se = np.sqrt(sigma2 * diag)
            else:
                dof_i, se = float("nan"), np.full(len(o), np.nan)
            edf += dof_i
            curves.append(SdpCurve(name, state, X[o, i].copy(), P[o, i].copy(), se, float(smoothers.nvrs[i]), dof_i))
        return curves, edf


@dataclass(frozen=True)
class _Smoothers:
    """The last pass's smoother of each varying SDP (by column): its factor and its NVR."""

    factors: dict[int, np.ndarray]
    nvrs: dict[int, float]
