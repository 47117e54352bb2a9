"""Plots: closed-loop responses, SDPs over a run, Monte Carlo envelopes (matplotlib, Agg backend).

Figures are rendered to bytes here and written through :mod:`sdpgen.writer`.
With the model file's ``sample_time`` the time axis is in seconds, and its
``[units]`` label the axes; otherwise the axis counts samples.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..expr import signals_in
from ..sim import Trace
from ..spec import Spec
from ..writer import FIGURE_FORMATS, figure_format, pyplot, write_figure
from .montecarlo import MonteCarlo

__all__ = ["plot_response", "plot_sdps", "plot_envelope", "figure_format", "FIGURE_FORMATS", "time_axis"]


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
    plt = pyplot()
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


def _state_of(trace: Trace, index: int) -> tuple[str, int, np.ndarray] | None:
    """The state an SDP is drawn against: of the signals it depends on, the one whose values over the run
    (zero history before k = L) follow it most closely (largest |correlation|; the first on a tie).

    Returns ``(name[k-L], how many signals it depends on, the values)``, None for a constant SDP.
    """
    spec = trace.spec
    values = trace.sdp_values[:, index]
    candidates = []
    for signal in dict.fromkeys(signals_in((spec.model.a + (spec.model.b,))[index])):
        series = {"y": trace.y, "u": trace.u}.get(signal.name, trace.signals.get(signal.name))
        if series is None:
            continue
        lag = min(max(signal.lag, 0), len(series))
        shifted = np.concatenate([np.zeros(lag), series[: len(series) - lag]])
        name = f"{signal.name}[k-{signal.lag}]" if signal.lag else f"{signal.name}[k]"
        candidates.append((_closeness(shifted, values), name, shifted))
    if not candidates:
        return None
    best = max(range(len(candidates)), key=lambda i: (candidates[i][0], -i))
    return candidates[best][1], len(candidates), candidates[best][2]


def _closeness(x: np.ndarray, y: np.ndarray) -> float:
    """|Pearson correlation| of two series, 0 where either is constant or not finite."""
    if len(x) < 2 or not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))) or np.ptp(x) == 0 or np.ptp(y) == 0:
        return 0.0
    with np.errstate(all="ignore"):
        value = float(np.corrcoef(x, y)[0, 1])
    return abs(value) if np.isfinite(value) else 0.0


def plot_sdps(trace: Trace, path: str, title: str | None = None) -> Any:
    """The paper's Fig. 6, as small multiples: each state dependent parameter on its own axes.

    One row per SDP: on the left over the run (sharing the time axis), on the
    right against its state, the first signal it depends on (a constant SDP
    has no state). Each row has its own value scale, so a parameter that
    moves little is not flattened by one that moves much.
    """
    figure_format(path)  # refuse an unknown suffix before drawing
    plt = pyplot()
    count = len(trace.sdp_names)
    figure, rows = plt.subplots(count, 2, figsize=(10, 1.2 + 1.8 * count), squeeze=False, gridspec_kw={"width_ratios": (3, 2)})
    x, x_label = time_axis(trace.spec, trace.k)
    for index, (name, (over_time, over_state)) in enumerate(zip(trace.sdp_names, rows)):
        symbol = f"a_{name[1:]}" if name.startswith("a") else "b_tau"
        values = trace.sdp_values[:, index]
        over_time.plot(x, values, color=f"C{index}", label=f"{symbol}{{chi_k}}")
        over_time.set_ylabel(f"{symbol}{{chi_k}}")
        if index > 0:
            over_time.sharex(rows[0, 0])
        state = _state_of(trace, index)
        if state is None:
            over_state.axhline(float(values[0]), color=f"C{index}")
            over_state.set_xlabel("(constant: no state)")
        else:
            label, count_signals, series = state
            over_state.plot(series, values, ".", color=f"C{index}", markersize=3)
            others = f" (of its {count_signals} signals, the closest)" if count_signals > 1 else ""
            over_state.set_xlabel(_label(label, trace.spec, label.split("[")[0]) + others)
        for axes in (over_time, over_state):
            axes.grid(alpha=0.3)
            axes.ticklabel_format(axis="y", useOffset=False)  # 0.033 .. 0.05 reads as such, not as an offset
        over_time.legend(fontsize=8, loc="upper right")
    rows[-1, 0].set_xlabel(x_label)
    rows[0, 0].set_title(title or "State dependent parameters")
    rows[0, 1].set_title("against its state")
    figure.tight_layout()
    write_figure(figure, path)
    plt.close(figure)
    return figure  # closed, but its axes and lines can still be inspected


def plot_envelope(result: MonteCarlo, path: str, title: str | None = None, spec: Spec | None = None) -> Any:
    """The spread of the outputs over the runs: a translucent 5-95 % band and its median, min-max, the design response, r.

    ``spec`` (the model file) sets the time axis and the units (:func:`time_axis`).
    """
    figure_format(path)  # refuse an unknown suffix before drawing
    plt = pyplot()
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
