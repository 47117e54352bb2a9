"""The model being identified: its structure, its output limits and its regression.

The model is the model file's, y_k = -sum_m a_m{chi} y_{k-m} + b{chi} u_{k-delay}:
a :class:`Structure` says n, the delay and each SDP's scheduling variable,
:func:`regression` lays a record out as observations, regressors and states,
the form every estimator (:mod:`.estimators`) fits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .data import Log

__all__ = ["Var", "Structure", "OutputLimits", "NO_OUTPUT_LIMITS", "Regression", "regression"]

Var = tuple[str, int]  # a lagged scheduling variable: (signal name, lag), e.g. ("y", 1) for y[k-1]

OutputLimits = tuple[float | None, float | None]  # (y_min, y_max) of the model's output, None: no limit
NO_OUTPUT_LIMITS: OutputLimits = (None, None)


@dataclass(frozen=True)
class Structure:
    """n, the delay and each SDP's scheduling variable (None: a constant), a1..an then b."""

    n: int  # number of a-parameters (output lags), >= 1
    delay: int  # the delay tau, >= 1
    states: tuple[Var | None, ...]  # one per SDP, a1 .. an then b

    @property
    def names(self) -> tuple[str, ...]:
        """The SDPs' names, a1 .. an then b."""
        return tuple(f"a{m + 1}" for m in range(self.n)) + ("b",)

    @property
    def start(self) -> int:
        """L: the largest lag of y, u or a signal in the model, at least n and the delay."""
        lags = [self.n, self.delay] + [state[1] for state in self.states if state is not None]
        return max(lags)

    def label(self) -> str:
        """``n=1 delay=1 a1{y[k-1]} b``: the structure as the ranking and the header print it."""
        parts = []
        for name, state in zip(self.names, self.states):
            parts.append(name if state is None else f"{name}{{{state[0]}[k-{state[1]}]}}")
        return f"n={self.n} delay={self.delay} " + " ".join(parts)


@dataclass(frozen=True, eq=False)
class Regression:
    """A record laid out for one structure, samples L .. N-1: y_k = sum_i phi[k, i] p_i(states[k, i]) + e_k."""

    z: np.ndarray  # (N - L,): the observations y_L .. y_{N-1}
    phi: np.ndarray  # (N - L, n + 1): the regressors -y_{k-1} .. -y_{k-n}, u_{k-delay}
    states: np.ndarray  # (N - L, n + 1): each SDP's scheduling variable at each sample (zeros for a constant)


def regression(log: Log, structure: Structure, start: int | None = None) -> Regression:
    """The record from sample ``start`` (default: the structure's L) laid out as observations, regressors and states."""
    L = structure.start if start is None else start
    y, u = log.y, log.u
    N = len(y)
    n = structure.n
    phi = np.empty((N - L, n + 1))
    for m in range(n):
        phi[:, m] = -y[L - m - 1:N - m - 1]
    phi[:, n] = u[L - structure.delay:N - structure.delay]
    states = np.zeros((N - L, n + 1))
    for i, state in enumerate(structure.states):
        if state is not None:
            states[:, i] = log.series(state[0])[L - state[1]:N - state[1]]
    return Regression(y[L:], phi, states)
