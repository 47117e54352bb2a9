"""Assertions for closed-loop tests of sdpgen controllers."""

from __future__ import annotations

import numpy as np

from .sim import Trace

__all__ = ["assert_follows_design"]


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
        design response, and by how much. A non-finite output always fails.
    """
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
