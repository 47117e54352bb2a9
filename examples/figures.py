"""Regenerates docs/figures/ (``make figures``): the paper's Figs. 5 and 6, the
linear-PIP claim, the error of each arithmetic (double, float, fixed point), a
Monte Carlo envelope, and a response figure per example.

Every figure comes from closed loops through the generated C. The linear-PIP
findings are written to docs/figures/linear_pip.md from the runs themselves.
"""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

import sdpgen
import sdpgen.spec
from sdpgen.analysis import equilibrium_input, linearize, monte_carlo, plot_envelope, plot_response, plot_sdps
from sdpgen.linear import pip
from sdpgen.sim import Plant, closed_loop
from sdpgen.writer import pyplot

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
FIGURES = ROOT / "docs" / "figures"
LIBRARY = ["identified_tables", "short_lag_prediction", "scheduled_fan", "hydraulic_manipulator", "ventilation_fan", "higher_order"]


def run(model):
    return closed_loop(sdpgen.build(model), Plant.from_model(model))


def linear_pip_study(paper) -> list[str]:
    """The paper's claim: a linear PIP design at y = 1 is not stable for this command and these poles."""
    lines = [
        "# Linear PIP against the nonlinear paper example",
        "",
        "Written by `make figures` (`examples/figures.py`). Each linear design freezes the SDPs at an",
        "operating point (y0, u0), with u0 the equilibrium input there, and places the same six poles;",
        "it then runs against the nonlinear model with the paper's command (`sdpgen linearize` + `[plant]`).",
        "",
        "| operating point | u0 | linear gains v (CAPTAIN order) | outcome | max \\|y\\| |",
        "| --- | --- | --- | --- | --- |",
    ]
    traces = []
    for y0 in (1.0, 0.0, 2.0):
        u0 = equilibrium_input(paper, y0)
        linear = linearize(paper, y0, u0)
        a = [number.value for number in linear.model.a]
        b = [0.0] * (paper.model.delay - 1) + [linear.model.b.value]
        v = pip(a, b, paper.design.poles)
        trace = run(linear)
        with np.errstate(all="ignore"):
            peak = float(np.nanmax(np.abs(trace.y))) if np.any(np.isfinite(trace.y)) else math.inf
        finite = bool(np.all(np.isfinite(trace.y)))
        tail = np.abs(trace.y[-20:] - trace.r[-20:])
        settled = finite and float(np.max(tail)) < 1e-3
        outcome = "settles on the command" if settled else ("diverges" if not finite or peak > 1e3 else "does not settle")
        lines.append(f"| y0 = {y0:g} | {u0:.6g} | {', '.join(f'{value:.4g}' for value in v)} | {outcome} | {peak:.3g} |")
        traces.append((f"linear PIP at y0 = {y0:g}", trace, outcome))
    lines += ["", "Figure: `linear_pip.png` (the first 100 samples, |y| > 10 not drawn, against the nonlinear design)."]
    return lines, traces


def precision_study(paper, plt) -> None:
    """|y - y_d| of the paper example built as double, float and fixed point (32 and 16 bits)."""
    builds = [("double", paper), ("float", sdpgen.spec.with_real(paper, "float"))]
    fixed = sdpgen.spec.with_real(paper, "fixed")
    builds.append(("fixed, 32-bit", fixed))
    builds.append(("fixed, 32-bit, 4097-entry table", replace(fixed, codegen=replace(fixed.codegen, fixed=replace(fixed.codegen.fixed, table_size=4097)))))
    builds.append(("fixed, 16-bit", replace(fixed, codegen=replace(fixed.codegen, fixed=replace(fixed.codegen.fixed, word=16)))))
    figure, axes = plt.subplots(figsize=(8, 4))
    for label, model in builds:
        trace = run(model)
        error = np.abs(trace.y - trace.y_design)
        axes.semilogy(trace.k, np.maximum(error, 1e-17), linewidth=1.0, label=f"{label}: max {np.max(error):.1e}")
    axes.axhline(1e-3 * max(1.0, float(np.max(np.abs(trace.r)))), color="k", linestyle="--", linewidth=0.8, label="fixed-point target 1e-3 max(1, max|r|)")
    axes.set_xlabel("sample k")
    axes.set_ylabel("|y_k - y_d,k| (Theorem 2 error)")
    axes.grid(alpha=0.3, which="both")
    axes.legend(fontsize=8)
    axes.set_title("Paper example: distance from the design response by arithmetic")
    figure.tight_layout()
    figure.savefig(FIGURES / "fixed_point.png", dpi=110)
    plt.close(figure)


def main() -> int:
    FIGURES.mkdir(parents=True, exist_ok=True)
    paper = sdpgen.load_model(EXAMPLES / "paper_example.toml")
    deadbeat = sdpgen.load_model(EXAMPLES / "paper_deadbeat.toml")
    slow, fast = run(paper), run(deadbeat)
    plot_response([("slower design", slow), ("deadbeat", fast)], FIGURES / "fig5_paper.png", "Fig. 5: slower design (thick) and deadbeat (thin)")
    plot_sdps(slow, FIGURES / "fig6_paper_sdps.png", "Fig. 6: state dependent parameters of the slower design")

    lines, traces = linear_pip_study(paper)
    plt = pyplot()

    figure, axes = plt.subplots(figsize=(8, 4))
    axes.plot(slow.k[:100], slow.y[:100], linewidth=2.2, label="nonlinear SDP/PIP design")
    for label, trace, outcome in traces:
        shown = np.where(np.abs(trace.y[:100]) < 10, trace.y[:100], np.nan)
        axes.plot(trace.k[:100], shown, linewidth=1.0, label=f"{label}: {outcome}")
    axes.plot(slow.k[:100], slow.r[:100], "k--", linewidth=1.0, label="command r_k")
    axes.set_ylim(-3, 5)
    axes.set_xlabel("sample k")
    axes.set_ylabel("output y_k (|y| > 10 not drawn)")
    axes.grid(alpha=0.3)
    axes.legend(fontsize=8)
    axes.set_title("Linear PIP designs against the nonlinear plant")
    figure.tight_layout()
    figure.savefig(FIGURES / "linear_pip.png", dpi=110)
    plt.close(figure)
    (FIGURES / "linear_pip.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    precision_study(paper, plt)

    studies = [
        ("paper_example", 1000, 0.002, 0.0005, "montecarlo_paper"),
        ("paper_example", 1000, 0.01, 0.0, "montecarlo_paper_1pct"),
        ("ventilation_fan", 1000, 0.10, 0.01, "montecarlo_fan"),
    ]
    report = ["# Monte Carlo studies", "", "Written by `make figures` (`examples/figures.py`) from the runs themselves.", ""]
    for name, runs, spread, noise, stem in studies:
        model = sdpgen.load_model(EXAMPLES / f"{name}.toml")
        mc = monte_carlo(model, sdpgen.build(model).clone, runs=runs, spread=spread, noise=noise, seed=1, progress=None)
        plot_envelope(mc, FIGURES / f"{stem}.png", f"{name}: {runs} runs, {100 * spread:g} % parameter spread, noise {noise:g}")
        report += [
            f"## {name}: {100 * spread:g} % spread, noise {noise:g} (`{stem}.png`)",
            "",
            f"`sdpgen montecarlo examples/{name}.toml --runs {runs} --param-spread {100 * spread:g}% --noise {noise:g} --seed 1`",
            "",
        ]
        report += [f"- {key}: {value:.6g}" for key, value in mc.summary().items()] + [""]
    (FIGURES / "montecarlo.md").write_text("\n".join(report), encoding="utf-8")

    for name in LIBRARY:
        model = sdpgen.load_model(EXAMPLES / f"{name}.toml")
        trace = run(model)
        plot_response([(name, trace)], FIGURES / f"{name}.png", f"{name}: closed loop through the generated C")
        plot_sdps(trace, FIGURES / f"{name}_sdps.png", f"{name}: state dependent parameters")
    print(f"wrote {FIGURES}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
