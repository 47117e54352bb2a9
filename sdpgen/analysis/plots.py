"""Plots: closed-loop responses, SDPs over a run, Monte Carlo envelopes (matplotlib, Agg backend).

Figures are rendered to bytes here and written through :mod:`sdpgen.writer`.
With the model file's ``sample_time`` the time axis is in seconds, and its
``[units]`` label the axes; otherwise the axis counts samples.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..sim import Trace
from ..spec import Spec
from ..writer import FIGURE_FORMATS, figure_format, write_figure
from .montecarlo import MonteCarlo

__all__ = ["plot_response", "plot_sdps", "plot_envelope", "figure_format", "FIGURE_FORMATS", "time_axis"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def time_axis(spec: Spec | None, k: np.ndarray) -> tuple[np.ndarray, str]:
    """The x values and label of a plot over samples ``k``: seconds with a sample time, else samples.

    Parameters
    ----------
    spec : Spec or None
        The model file (its ``sample_time``); None counts samples.
    k : numpy.ndarray
        Sample indices.

    Returns
    -------
    (x, label) : (numpy.ndarray, str)
    """
    if spec is None or spec.sample_time is None:
        return k, "sample k"
    return k * spec.sample_time, f"time t [s] (sample time {spec.sample_time!r} s)"


def _label(text: str, spec: Spec | None, signal: str) -> str:
    unit = "" if spec is None else spec.unit_of(signal)
    return f"{text} [{unit}]" if unit else text


def _input_limits(axes: Any, spec: Spec) -> None:
    """u_min and u_max as horizontal lines on the input axis (none without limits)."""
    for key in ("u_max", "u_min"):
        value = getattr(spec.codegen, key)
        if value is not None:
            axes.axhline(value, color="tab:red", linestyle="-.", linewidth=1.0, label=f"{key} = {value!r}")


def plot_response(traces: Sequence[tuple[str, Trace]], path: str, title: str | None = None) -> Any:
    """The paper's Fig. 5: output with command (dashed) and design response above, input below.

    The first trace is drawn thick, further (compared) traces thin; the first
    trace's input limits are drawn on the input axis. The time axis and the
    units follow the first trace's model file (:func:`time_axis`).
    """
    figure_format(path)  # refuse an unknown suffix before drawing
    plt = _pyplot()
    spec = traces[0][1].spec
    figure, (upper, lower) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    for index, (label, trace) in enumerate(traces):
        width = 2.2 if index == 0 else 1.0
        x, _ = time_axis(trace.spec, trace.k)
        upper.plot(x, trace.y, linewidth=width, label=f"y_k, {label}")
        upper.plot(x, trace.y_design, ":", linewidth=1.0, label=f"design response, {label}")
        lower.plot(x, trace.u, linewidth=width, label=f"u_k, {label}")
    x, x_label = time_axis(spec, traces[0][1].k)
    upper.plot(x, traces[0][1].r, "k--", linewidth=1.0, label="command r_k")
    _input_limits(lower, spec)
    upper.set_ylabel(_label("output y_k", spec, "y"))
    lower.set_ylabel(_label("control input u_k", spec, "u"))
    lower.set_xlabel(x_label)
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
    """The paper's Fig. 6, as small multiples: each state dependent parameter on its own axis.

    One row per SDP over the run, sharing the time axis, each with its own
    value scale, so a parameter that moves little is not flattened by one
    that moves much.
    """
    figure_format(path)  # refuse an unknown suffix before drawing
    plt = _pyplot()
    count = len(trace.sdp_names)
    figure, rows = plt.subplots(count, 1, sharex=True, figsize=(8, 1.2 + 1.6 * count), squeeze=False)
    x, x_label = time_axis(trace.spec, trace.k)
    for index, (name, axes) in enumerate(zip(trace.sdp_names, rows[:, 0])):
        symbol = f"a_{name[1:]}" if name.startswith("a") else "b_tau"
        axes.plot(x, trace.sdp_values[:, index], color=f"C{index}", label=f"{symbol}{{chi_k}}")
        axes.set_ylabel(f"{symbol}{{chi_k}}")
        axes.grid(alpha=0.3)
        axes.legend(fontsize=8, loc="upper right")
        axes.ticklabel_format(axis="y", useOffset=False)  # 0.033 .. 0.05 reads as such, not as an offset
    rows[-1, 0].set_xlabel(x_label)
    rows[0, 0].set_title(title or "State dependent parameters")
    figure.tight_layout()
    write_figure(figure, path)
    plt.close(figure)
    return figure  # closed, but its axes and lines can still be inspected


def plot_envelope(result: MonteCarlo, path: str, title: str | None = None, spec: Spec | None = None) -> Any:
    """The spread of the outputs over the runs: a translucent 5-95 % band and its median, min-max, the design response, r.

    ``spec`` (the model file) sets the time axis and the units (:func:`time_axis`).
    """
    figure_format(path)  # refuse an unknown suffix before drawing
    plt = _pyplot()
    ok = result.y[~result.diverged] if np.any(~result.diverged) else result.y
    x, x_label = time_axis(spec, result.k)
    figure, axes = plt.subplots(figsize=(8, 4))
    with np.errstate(all="ignore"):
        low, high = np.nanmin(ok, axis=0), np.nanmax(ok, axis=0)
        p5, median, p95 = np.nanpercentile(ok, [5, 50, 95], axis=0)
    axes.fill_between(x, low, high, color="tab:blue", alpha=0.12, linewidth=0, label="min - max of the runs")
    axes.fill_between(x, p5, p95, color="tab:blue", alpha=0.35, linewidth=0, label="5 - 95 % of the runs")
    axes.plot(x, median, color="tab:blue", linewidth=1.8, label="median of the runs")
    axes.plot(x, result.y_design, color="tab:orange", linestyle=":", linewidth=1.5, label="design response")
    axes.plot(x, result.r, "k--", linewidth=1.0, label="command r_k")
    axes.set_xlabel(x_label)
    axes.set_ylabel(_label("output y_k", spec, "y"))
    axes.grid(alpha=0.3)
    axes.legend(fontsize=8)
    axes.set_title(title or f"Monte Carlo: {result.runs} runs, spread {100 * result.spread:g} %, noise {result.noise:g}")
    figure.tight_layout()
    write_figure(figure, path)
    plt.close(figure)
    return figure  # closed, but its axes and lines can still be inspected
