"""Information before a model: does the record's y carry information about u at all?

A record whose y does not depend on u (a constant y, a single impulse, a y
driven by something else) still gives a least-squares b, about zero, and a
model file that looks complete. identify refuses such a record before the
search (exit 2 on the command line), by a test on the record, not on a model:

**Granger's test with the SDP model's terms.** For each delay d the search may
take, two least-squares regressions of y_k over the samples k = L0 .. N-1 are
compared:

- *without u*: a constant, y's own past y_{k-1} .. y_{k-p} (p the largest
  order searched), and the scheduling candidates the model could give b
  that are not u (y_{k-d}, y_{k-d-1}, each declared signal w_{k-d}, w_{k-d-1});
- *with u*: the same plus u_{k-d} and u_{k-d} times each scheduling candidate
  of b (u_{k-d}, u_{k-d-1}, u_{k-d-2}, y_{k-d}, y_{k-d-1}, w_{k-d}, w_{k-d-1}),
  all centred: the first-order Taylor expansion of the model's b{chi} u_{k-d},
  so that an input acting through a nonlinearity (y ~ u^2 with u symmetric about
  zero, a b that changes with a signal) is seen as well as a linear one.

Under "y carries no information about u at delay d" the statistic
F = ((S0 - S1) / q) / (S1 / (M - r1)) (S0, S1 the residual sums of squares,
q the rank the u terms add, M the samples, r1 the rank with u) follows
Fisher's F(q, M - r1). The smallest p-value over the delays, times their number
(Bonferroni), must be below INFORMATION_LEVEL = 1e-4; otherwise the record is
refused, naming the p-value and the share of y's unexplained variance the
input explains. A y that its own past predicts to rounding (a sinusoid, a
settled output) has nothing left for u to explain and is refused too; a y
that the terms with u predict to rounding (a noise-free record) is informative.

Before the test: y must change (y_k != y_{k-1}) at as many samples as the
regression with u has coefficients (13 without signals): a y that changes at
fewer samples (a single impulse changes at 2, a single step at 1) is fitted by
those coefficients whatever u is, and the F-test's distribution, which assumes
the residual spread over the record, does not hold for it. The record must have
more samples after L0 than that regression has coefficients.

Measured (seeded records; the tests in tests/unit/test_identification_hardening.py):
the plant y_k = (0.5 + 0.3 tanh y_{k-1}) y_{k-1} + (0.5 + 0.2 sin u_{k-2}) u_{k-1}
gives p = 3e-5 at 30 samples and 40 dB, 2e-12 at 300 samples and 0 dB, 1e-5 at
300 and 1e-15 at 1000 samples and -10 dB (at 30 samples and 0 dB it is refused,
p = 0.5); the cascaded tanks' estimation record 3e-24, its first two thirds 5e-18;
1 to 5 impulses on zero were all refused; the output of the same plant driven by
another input passed in 3 of 300 records (1 %: above the nominal level, since y's
own nonlinear dynamics are not all in the regression without u).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SpecError, located
from .data import Log
from .search import delays_text

__all__ = ["Information", "information", "require_information", "terms", "INFORMATION_LEVEL"]

INFORMATION_LEVEL = 1e-4
_ROUNDING = 64 * float(np.finfo(float).eps)  # a residual below this times |y| is rounding, not signal


@dataclass(frozen=True)
class Information:
    """The test's outcome at the delay that shows the most information."""

    delay: int  # the delay d of the smallest p-value
    statistic: float  # F there (inf: the terms with u predict y to rounding)
    p_value: float  # the smallest p-value times the number of delays tested (at most 1)
    explained: float  # 1 - S1 / S0 there: the share of what y's own past leaves that u explains

    @property
    def informative(self) -> bool:
        """Whether y carries information about u (p-value below INFORMATION_LEVEL)."""
        return self.p_value < INFORMATION_LEVEL


def _centred(column: np.ndarray) -> np.ndarray:
    return column - float(np.mean(column))


def _fit(columns: list[np.ndarray], z: np.ndarray) -> tuple[np.ndarray, int]:
    """(residuals, rank) of the least-squares fit of z on the columns (each scaled to unit norm)."""
    matrix = np.column_stack([c / (float(np.linalg.norm(c)) or 1.0) for c in columns])
    theta, _, rank, _ = np.linalg.lstsq(matrix, z, rcond=None)
    return z - matrix @ theta, int(rank)


def _terms(log: Log, delay: int, order: int, start: int) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """(the regressors without u, the centred terms with u) for one delay, samples start .. N-1."""
    N = len(log.y)

    def lagged(name: str, lag: int) -> np.ndarray:
        return log.series(name)[start - lag:N - lag]

    own = [np.ones(N - start)] + [lagged("y", m) for m in range(1, order + 1)]
    others = [lagged(name, delay + shift) for name in ("y", *log.signals) for shift in (0, 1)]
    states = [lagged("u", delay + shift) for shift in (0, 1, 2)] + others
    drive = _centred(lagged("u", delay))
    with_u = [drive] + [drive * _centred(state) for state in states]
    return own + others, with_u


def terms(order: int, signals: int) -> int:
    """The coefficients of the regression with u at one delay (the fewest changes of y the test accepts)."""
    without = 1 + order + 2 * (1 + signals)
    return without + 1 + 3 + 2 * (1 + signals)


def _p_value(statistic: float, q: int, dof: int) -> float:
    """P(F(q, dof) > statistic)."""
    from scipy.special import betainc  # scipy loads when identifying, not with sdpgen
    if statistic == np.inf:
        return 0.0
    return float(betainc(dof / 2.0, q / 2.0, dof / (dof + q * statistic)))


def _at_delay(log: Log, delay: int, order: int, start: int) -> Information:
    z = log.y[start:]
    without, with_u = _terms(log, delay, order, start)
    residual, r0 = _fit(without, z)
    s0 = float(residual @ residual)
    residual, r1 = _fit(without + with_u, z)
    s1 = float(residual @ residual)
    floor = len(z) * (_ROUNDING * float(np.max(np.abs(log.y)))) ** 2
    q, dof = r1 - r0, len(z) - r1
    if s0 <= floor or q <= 0 or dof <= 0:  # y's own past predicts it to rounding, or u adds no direction
        return Information(delay, 0.0, 1.0, 0.0)
    explained = max(0.0, 1.0 - s1 / s0)
    statistic = np.inf if s1 <= floor else max(0.0, (s0 - s1) / q) / (s1 / dof)
    return Information(delay, float(statistic), _p_value(statistic, q, dof), explained)


def _changes(y: np.ndarray) -> int:
    """The samples k where y_k differs from y_{k-1}."""
    return int(np.count_nonzero(y[1:] != y[:-1]))


def information(log: Log, order: int, delays: tuple[int, ...], start: int) -> Information:
    """The test of the module docstring on ``log`` for the given delays; ``start`` >= order, max(delays) + 2."""
    if _changes(log.y) < terms(order, len(log.signals)):
        return Information(delays[0], 0.0, 1.0, 0.0)
    results = [_at_delay(log, delay, order, start) for delay in delays]
    best = min(results, key=lambda result: (result.p_value, -result.statistic))
    return Information(best.delay, best.statistic, min(1.0, best.p_value * len(delays)), best.explained)


def require_information(log: Log, order: int, delays: tuple[int, ...], start: int) -> Information:
    """:func:`information`, raising a ``SpecError`` when y carries no information about u."""
    changes = _changes(log.y)
    needed = terms(order, len(log.signals))
    if log.samples - start <= needed:
        raise SpecError(located(log.source, "samples", (
            f"too few samples to judge whether y carries information about u (expected more than {start + needed}: "
            f"the first {start} start the regressions, which have {needed} coefficients; got {log.samples})"
        )))
    if changes < needed:
        raise SpecError(located(log.source, "y", (
            f"changes at only {changes} samples: too few to carry information about u (expected y_k != y_k-1 at "
            f"{needed} samples or more, as many as the input's regression has coefficients, which could fit fewer "
            f"changes whatever u is: a single impulse, a single step)"
        )))
    found = information(log, order, delays, start)
    if not found.informative:
        raise SpecError(located(log.source, "y", (
            f"carries no information about u (expected the input's terms to explain y beyond its own past at "
            f"{delays_text(delays)}: p-value below {INFORMATION_LEVEL:g} in Granger's F-test; got p = {found.p_value:.3g}, "
            f"best at delay {found.delay}, where u explains {100 * found.explained:.2g} % of what y's own past leaves)"
        )))
    return found
