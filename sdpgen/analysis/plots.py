"""Plots: closed-loop responses, SDPs over a run, Monte Carlo envelopes (matplotlib, Agg backend).

Figures are rendered to bytes here and written through :mod:`sdpgen.writer`.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..sim import Trace
from ..writer import FIGURE_FORMATS, figure_format, write_figure
from .montecarlo import MonteCarlo

__all__ = ["plot_response", "plot_sdps", "plot_envelope", "figure_format", "FIGURE_FORMATS"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_response(traces: Sequence[tuple[str, Trace]], path: str, title: str | None = None) -> Any:
    """The paper's Fig. 5: output with command (dashed) and design response above, input below.

    The first trace is drawn thick, further (compared) traces thin.
    """
    figure_format(path)  # refuse an unknown suffix before drawing
    plt = _pyplot()
    figure, (upper, lower) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    for index, (label, trace) in enumerate(traces):
        width = 2.2 if index == 0 else 1.0
        upper.plot(trace.k, trace.y, linewidth=width, label=f"y_k, {label}")
        upper.plot(trace.k, trace.y_design, ":", linewidth=1.0, label=f"design response, {label}")
        lower.plot(trace.k, trace.u, linewidth=width, label=f"u_k, {label}")
    upper.plot(traces[0][1].k, traces[0][1].r, "k--", linewidth=1.0, label="command r_k")
    upper.set_ylabel("output y_k")
    lower.set_ylabel("control input u_k")
    lower.set_xlabel("sample k")
    upper.legend(fontsize=8)
    lower.legend(fontsize=8)
    upper.grid(alpha=0.3)
    lower.grid(alpha=0.3)
    upper.set_title(title or "SDP/PIP closed loop")
    figure.tight_layout()
    write_figure(figure, path)
    plt.close(figure)
    return figure  # closed, but its axes and lines can still be inspected


def plot_sdps(trace: Trace, path: str, title: str | None = None) -> Any:
    """The paper's Fig. 6: each state dependent parameter over time."""
    figure_format(path)  # refuse an unknown suffix before drawing
    plt = _pyplot()
    figure, axes = plt.subplots(figsize=(8, 4))
    for index, name in enumerate(trace.sdp_names):
        symbol = f"a_{name[1:]}" if name.startswith("a") else "b_tau"
        axes.plot(trace.k, trace.sdp_values[:, index], label=f"{symbol}{{chi_k}}")
    axes.set_xlabel("sample k")
    axes.set_ylabel("SDP value")
    axes.grid(alpha=0.3)
    axes.legend(fontsize=8)
    axes.set_title(title or "State dependent parameters")
    figure.tight_layout()
    write_figure(figure, path)
    plt.close(figure)
    return figure  # closed, but its axes and lines can still be inspected





def plot_envelope(result: MonteCarlo, path: str, title: str | None = None) -> Any:
    """The spread of the outputs over the runs: min-max and 5-95 % bands, the design response, r."""
    figure_format(path)  # refuse an unknown suffix before drawing
    plt = _pyplot()
    ok = result.y[~result.diverged] if np.any(~result.diverged) else result.y
    figure, axes = plt.subplots(figsize=(8, 4))
    with np.errstate(all="ignore"):
        axes.fill_between(result.k, np.nanmin(ok, axis=0), np.nanmax(ok, axis=0), alpha=0.2, label="min - max of the runs")
        axes.fill_between(result.k, np.nanpercentile(ok, 5, axis=0), np.nanpercentile(ok, 95, axis=0), alpha=0.4, label="5 - 95 % of the runs")
    axes.plot(result.k, result.y_design, linewidth=1.5, label="design response")
    axes.plot(result.k, result.r, "k--", linewidth=1.0, label="command r_k")
    axes.set_xlabel("sample k")
    axes.set_ylabel("output y_k")
    axes.grid(alpha=0.3)
    axes.legend(fontsize=8)
    axes.set_title(title or f"Monte Carlo: {result.runs} runs, spread {100 * result.spread:g} %, noise {result.noise:g}")
    figure.tight_layout()
    write_figure(figure, path)
    plt.close(figure)
    return figure  # closed, but its axes and lines can still be inspected
