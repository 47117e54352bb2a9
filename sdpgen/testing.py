"""Assertions for closed-loop tests of sdpgen controllers."""

from __future__ import annotations

import numpy as np

from .contract import DIVERGENCE_FACTOR
from .sim import Trace, run_divergence

__all__ = ["assert_follows_design"]


def _diverged(trace: Trace) -> str:
    """Why the trace diverged by the one divergence rule (verify's, :func:`sdpgen.contract.divergence`); "" if not."""
    divergence = run_divergence(trace.spec, trace.y, trace.u, trace.y_design, trace.r)
    first = divergence.first()
    if first is None:
        return ""
    finite = np.isfinite(trace.y) & np.isfinite(trace.u)
    if not finite[first]:
        return f"y or u is not finite, first at sample {first} (y = {trace.y[first]:.6g}, u = {trace.u[first]:.6g})"
    worst = int(np.argmax(divergence.measure))
    if divergence.by_growth():
        limit = f"{divergence.limit():.3g} ({DIVERGENCE_FACTOR:g} x the run's scale), and still growing at the end"
    else:
        limit = f"{divergence.limit():.3g} ({DIVERGENCE_FACTOR:g} x max(1, max|r|))"
    return (f"first at sample {first}, |y - y_d| = {divergence.measure[first]:.3g} > {limit}; "
            f"worst at sample {worst}, |y - y_d| = {divergence.measure[worst]:.3g}")


def assert_follows_design(trace: Trace, atol: float = 1e-9) -> None:
    """Assert that the closed loop followed the design response, |y - y_d| <= atol.

    Parameters
    ----------
    trace : Trace
        A run from :func:`sdpgen.closed_loop`.
    atol : float
        Largest allowed |y_k - y_d,k| at any sample.

    Raises
    ------
    AssertionError
        Naming the first and the worst sample where the trace left the
        design response, and by how much. A trace that diverged by the rule
        ``sdpgen verify`` applies (:func:`sdpgen.contract.divergence`: y or u
        not finite, or |y - y_d| far beyond the reference or growing without
        bound) always fails, whatever ``atol`` (``math.inf`` included).
    """
    why = _diverged(trace)
    if why:
        raise AssertionError(f"{trace.spec.name}: the loop diverged (whatever atol = {atol:.3g}): {why}")
    error = np.abs(trace.y - trace.y_design)
    bad = ~(error <= atol)  # NaN compares false, so it counts as bad
    if not np.any(bad):
        return
    first = int(np.argmax(bad))
    worst = int(np.argmax(np.where(np.isfinite(error), error, np.inf)))
    raise AssertionError(
        f"{trace.spec.name}: the output left the design response (atol = {atol:.3g}): "
        f"first at sample {first}, |y - y_d| = {error[first]:.3g} (y = {trace.y[first]:.6g}, y_d = {trace.y_design[first]:.6g}); "
        f"worst at sample {worst}, |y - y_d| = {error[worst]:.3g} (y = {trace.y[worst]:.6g}, y_d = {trace.y_design[worst]:.6g}); "
        f"{int(np.sum(bad))} of {len(error)} samples out of tolerance"
    )
