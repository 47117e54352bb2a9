"""Identification figures (matplotlib, Agg backend), written through :mod:`sdpgen.writer`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..writer import figure_format, pyplot, write_figure
from .validate import Validation

__all__ = ["plot_validation"]


def plot_validation(validation: Validation, path: str | Path, title: str | None = None) -> Any:
    """Measured y, the free-run simulation and the one-step prediction against the sample; u below.

    The first L samples (measured, where the free run starts) are shaded.
    When the simulation leaves the measured range by more than that range
    (it diverges), the view is kept on the measured range and the title says so.
    """
    figure_format(path)  # refuse an unknown suffix before drawing
    plt = pyplot()
    samples = np.arange(len(validation.measured))
    measured = validation.measured
    with np.errstate(all="ignore"):
        simulated = np.where(np.isfinite(validation.simulated), validation.simulated, np.nan)
    figure, (upper, lower) = plt.subplots(2, 1, sharex=True, figsize=(9, 6), height_ratios=(2, 1))
    upper.plot(samples, measured, color="black", linewidth=1.0, label="measured y")
    upper.plot(samples, simulated, color="tab:red", linewidth=1.4, label=f"simulated (free run), RMSE {validation.simulation_rmse:.4g}")
    upper.plot(samples, validation.predicted, color="tab:blue", linewidth=0.8, linestyle="--",
               label=f"one-step prediction, RMSE {validation.prediction_rmse:.4g}")
    upper.axvspan(-0.5, validation.initial - 0.5, color="0.85", label=f"first L = {validation.initial} samples (measured)")
    low, high = float(np.min(measured)), float(np.max(measured))
    span = max(high - low, 1e-12)
    shown = simulated[np.isfinite(simulated)]
    clipped = validation.diverged or (shown.size > 0 and (shown.min() < low - span or shown.max() > high + span))
    if clipped:
        upper.set_ylim(low - 0.5 * span, high + 0.5 * span)
    heading = title or f"{validation.model} against {Path(validation.data).name}: R_T^2 = {validation.rt2:.4g}"
    upper.set_title(heading + (" (the simulation leaves the view)" if clipped else ""), fontsize=10)
    upper.set_ylabel("output y")
    upper.legend(fontsize=8)
    upper.grid(alpha=0.3)
    lower.plot(samples, validation.u, color="tab:green", linewidth=0.8)
    lower.set_ylabel("input u")
    lower.set_xlabel("sample")
    lower.grid(alpha=0.3)
    figure.tight_layout()
    write_figure(figure, path)
    plt.close(figure)
    return figure
