"""Stage (a): the SDPs by backfitting random walks along their sorted states.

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
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Structure", "SdpCurve", "StageA", "regression", "smooth", "backfit", "KINDS"]

KINDS = {"RW": 1, "IRW": 2}
LOG10_NVR_BOUNDS = (-9.0, 2.0)

Var = tuple[str, int]


@dataclass(frozen=True)
class Structure:
    """n, the delay and each SDP's scheduling variable (None: a constant), a1..an then b."""

    n: int
    delay: int
    states: tuple[Var | None, ...]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f"a{m + 1}" for m in range(self.n)) + ("b",)

    @property
    def start(self) -> int:
        """L: the largest lag of y, u or a signal in the model, at least n and the delay."""
        lags = [self.n, self.delay] + [state[1] for state in self.states if state is not None]
        return max(lags)

    def label(self) -> str:
        parts = []
        for name, state in zip(self.names, self.states):
            parts.append(name if state is None else f"{name}{{{state[0]}[k-{state[1]}]}}")
        return f"n={self.n} delay={self.delay} " + " ".join(parts)


@dataclass
class SdpCurve:
    """One SDP against its state: sorted states, smoothed values and standard errors."""

    name: str
    state: Var | None
    x: np.ndarray
    value: np.ndarray
    se: np.ndarray
    nvr: float
    edf: float


@dataclass
class StageA:
    """The backfitting result: the SDP values at each sample and the fit figures."""

    structure: Structure
    values: np.ndarray  # (N - L, n + 1): each SDP at each sample
    curves: list[SdpCurve]
    residual: np.ndarray
    edf: float
    iterations: int
    criterion: float = field(default=float("nan"))

    @property
    def prediction_rmse(self) -> float:
        return float(np.sqrt(np.mean(self.residual ** 2)))


def _series(name: str, y: np.ndarray, u: np.ndarray, signals: dict[str, np.ndarray]) -> np.ndarray:
    if name == "y":
        return y
    if name == "u":
        return u
    return signals[name]


def regression(y, u, signals, structure: Structure, start: int | None = None):
    """(z, Phi, X): the observations y_L.., the regressors and the SDP states (zeros for constants)."""
    L = structure.start if start is None else start
    N = len(y)
    n = structure.n
    z = y[L:]
    Phi = np.empty((N - L, n + 1))
    for m in range(n):
        Phi[:, m] = -y[L - m - 1:N - m - 1]
    Phi[:, n] = u[L - structure.delay:N - structure.delay]
    X = np.zeros((N - L, n + 1))
    for i, state in enumerate(structure.states):
        if state is not None:
            series = _series(state[0], y, u, signals)
            X[:, i] = series[L - state[1]:N - state[1]]
    return z, Phi, X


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
class _Smooth:
    p: np.ndarray
    factor: np.ndarray
    nll: float
    sigma2: float


def smooth(z: np.ndarray, h: np.ndarray, nvr: float, order: int, penalty: np.ndarray | None = None) -> _Smooth:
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
    return _Smooth(p, factor, float(nll), S / dof)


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


def _constants(z, Phi, P, varying):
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


def backfit(y, u, signals, structure: Structure, *, kind: str = "RW", max_iter: int = 30, nvr_iters: int = 30,
            tol: float = 1e-4, nvr: dict[str, float] | None = None, start: int | None = None,
            bands: bool = True) -> StageA:
    """Stage (a) for one structure: backfitting with ML NVRs; see the module docstring."""
    order = KINDS[kind]
    signals = signals or {}
    z, Phi, X = regression(y, u, signals, structure, start)
    N, m = Phi.shape
    theta, *_ = np.linalg.lstsq(Phi, z, rcond=None)
    P = np.tile(theta, (N, 1))
    varying = [i for i, state in enumerate(structure.states) if state is not None]
    orders = {i: np.argsort(X[:, i], kind="stable") for i in varying}
    penalty = _penalty(N, order)
    nvrs = {i: (nvr or {}).get(structure.names[i], 0.0) for i in varying}
    factors: dict[int, np.ndarray] = {}
    iteration = 0
    for iteration in range(1, max_iter + 1):
        change = 0.0
        for i in varying:
            o = orders[i]
            partial = z - np.sum(Phi * P, axis=1) + Phi[:, i] * P[:, i]
            zs, hs = partial[o], Phi[o, i]
            if iteration <= nvr_iters and not (nvr and structure.names[i] in nvr):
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
        if change < tol:
            break
    residual = z - np.sum(Phi * P, axis=1)
    sigma2 = float(np.mean(residual ** 2))
    curves, edf = _curves(structure, Phi, X, P, orders, factors, nvrs, sigma2, bands)
    return StageA(structure, P, curves, residual, edf, iteration)


def _curves(structure, Phi, X, P, orders, factors, nvrs, sigma2, bands):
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
        if bands:
            diag = _inverse_diagonal(factors[i])
            dof_i = float(np.sum(h * h * diag))
            se = np.sqrt(sigma2 * diag)
        else:
            dof_i, se = float("nan"), np.full(len(o), np.nan)
        edf += dof_i
        curves.append(SdpCurve(name, state, X[o, i].copy(), P[o, i].copy(), se, float(nvrs[i]), dof_i))
    return curves, edf
