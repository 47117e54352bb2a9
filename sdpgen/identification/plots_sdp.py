"""``--plot``: each SDP of stage (a) against its state with its +-2 sigma band, and the
refined table of stage (b) over it (matplotlib, Agg backend; bytes through the writer)."""

from __future__ import annotations

from typing import Any

from ..writer import figure_format, pyplot, write_figure

__all__ = ["plot_identified_sdps"]


def plot_identified_sdps(identification: Any, path: str) -> None:
    """One panel per SDP: the smoothed curve, its band and the table (a constant as a line)."""
    figure_format(path)  # refuse an unknown suffix before drawing
    plt = pyplot()
    curves = identification.curves
    figure, axes = plt.subplots(len(curves), 1, figsize=(7, 2.6 * len(curves)), squeeze=False)
    for axis, curve, table in zip(axes[:, 0], curves, identification.sdps):
        if curve.state is None:
            axis.axhline(float(table.v[0]), color="C1", label=f"{curve.name} (constant)")
            axis.axhspan(float(curve.value[0] - 2 * curve.se[0]), float(curve.value[0] + 2 * curve.se[0]), color="C0", alpha=0.2)
            axis.set_xlabel("(no state)")
        else:
            state = f"{curve.state[0]}[k-{curve.state[1]}]"
            axis.fill_between(curve.x, curve.value - 2 * curve.se, curve.value + 2 * curve.se, color="C0", alpha=0.25,
                              label="stage (a) +-2 sigma")
            axis.plot(curve.x, curve.value, color="C0", label="stage (a)" + ("" if curve.nvr is None else f", NVR {curve.nvr:.2g}"))
            if table.x is not None:
                axis.plot(table.x, table.v, "o-", color="C1", label="table, stage (b)")
            else:
                axis.axhline(float(table.v[0]), color="C1", label="constant, stage (b)")
            axis.set_xlabel(state)
        axis.set_ylabel(curve.name)
        axis.grid(alpha=0.3)
        axis.legend(fontsize=7)
    figure.tight_layout()
    try:
        write_figure(figure, path)
    finally:
        plt.close(figure)
