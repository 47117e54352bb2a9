"""Linear PIP pole assignment in the CAPTAIN Toolbox's conventions.

``a`` is the denominator without its leading 1 (a_1 .. a_n); ``b`` the
numerator with the unit delay dropped and further delay as leading zeros
(b_1 .. b_m, b_1 multiplying z^-1), so y_k = -sum a_i y_{k-i} + sum b_j u_{k-j}.
The NMSS state is x_k = [y_k .. y_{k-n+1}, u_{k-1} .. u_{k-m+1}, z_k] with
z_k = z_{k-1} + r_k - y_k, and the control law u_k = -v x_k with
v = [f_0 .. f_{n-1}, g_1 .. g_{m-1}, -k_I] (Young et al. 1987). The linear case
allows zeros: any number of numerator terms.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .design.assignment import characteristic_polynomial

__all__ = ["pip", "pipcl", "nmss"]


def _polymul(*factors: Sequence[float]) -> np.ndarray:
    result = np.array([1.0])
    for factor in factors:
        result = np.convolve(result, np.asarray(factor, dtype=float))
    return result


def _pad(coefficients: np.ndarray, length: int) -> np.ndarray:
    out = np.zeros(length)
    out[: len(coefficients)] = coefficients
    return out


def pip(a: Sequence[float], b: Sequence[float], poles: Sequence[complex]) -> np.ndarray:
    """PIP gains placing the closed-loop poles, CAPTAIN's ``pip``.

    Parameters
    ----------
    a : sequence of float
        a_1 .. a_n (A(z^-1) = 1 + a_1 z^-1 + ...).
    b : sequence of float
        b_1 .. b_m (B(z^-1) = b_1 z^-1 + ... + b_m z^-m; leading zeros are delay).
    poles : sequence of complex
        n + m closed-loop poles, complex ones in conjugate pairs.

    Returns
    -------
    numpy.ndarray
        v = [f_0 .. f_{n-1}, g_1 .. g_{m-1}, -k_I].

    Raises
    ------
    ValueError
        On a wrong number of poles or when the poles cannot be assigned
        (A and B with a common factor, or B(1) = 0).
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    n, m = len(a), len(b)
    total = n + m
    if n < 1 or m < 1:
        raise ValueError(f"pip: expected at least one a and one b coefficient, got {n} and {m}")
    if len(poles) != total:
        raise ValueError(f"pip: expected n + m = {total} poles, got {len(poles)}")
    A = np.r_[1.0, a]
    B = np.r_[0.0, b]
    delta = np.array([1.0, -1.0])
    size = total + 1
    # The closed-loop denominator Delta (A G + B F) + k_I B is linear in the gains.
    constant = _pad(_polymul(delta, A), size)
    columns = []
    for j in range(n):  # f_j
        columns.append(_pad(_polymul(delta, B, np.r_[np.zeros(j), 1.0]), size))
    for i in range(1, m):  # g_i
        columns.append(_pad(_polymul(delta, A, np.r_[np.zeros(i), 1.0]), size))
    columns.append(_pad(B, size))  # k_I
    matrix = np.column_stack(columns)[1:]
    d = np.r_[1.0, characteristic_polynomial(poles)]
    try:
        x = np.linalg.solve(matrix, (d - constant)[1:])
    except np.linalg.LinAlgError:
        raise ValueError("pip: the poles cannot be assigned (A and B share a factor, or B(1) = 0)") from None
    return np.r_[x[:n], x[n : n + m - 1], -x[-1]]


def pipcl(a: Sequence[float], b: Sequence[float], v: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Closed-loop polynomials of a PIP design, CAPTAIN's ``pipcl``.

    Returns
    -------
    numerator, denominator : numpy.ndarray
        Coefficients in powers of z^-1 (denominator[0] = 1) of
        y_k = numerator / denominator r_k.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    v = np.asarray(v, dtype=float)
    n, m = len(a), len(b)
    f, g, k_i = v[:n], v[n : n + m - 1], -v[-1]
    A, B, G = np.r_[1.0, a], np.r_[0.0, b], np.r_[1.0, g]
    delta = np.array([1.0, -1.0])
    size = n + m + 1
    denominator = _pad(_polymul(delta, A, G), size) + _pad(_polymul(delta, B, f), size) + _pad(k_i * B, size)
    return _pad(k_i * B, size), denominator


def nmss(a: Sequence[float], b: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """The NMSS transition matrix F and input vector g (Young et al. 1987): x_{k+1} = F x_k + g u_k + d r_{k+1}."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    n, m = len(a), len(b)
    size = n + m
    F = np.zeros((size, size))
    g = np.zeros(size)
    output_row = np.r_[-a, b[1:], 0.0]
    F[0] = output_row
    g[0] = b[0]
    for i in range(1, n):
        F[i, i - 1] = 1.0
    if m > 1:
        g[n] = 1.0
        for i in range(n + 1, n + m - 1):
            F[i, i - 1] = 1.0
    F[-1] = -output_row
    F[-1, -1] = 1.0
    g[-1] = -b[0]
    return F, g
