"""Analysis on top of the closed loop: plots, Monte Carlo robustness, problem regions, linearisation.

Every run goes through :func:`sdpgen.closed_loop` and the generated C (no
second simulator). Plots use matplotlib's non-interactive Agg backend.
"""

from __future__ import annotations

import io
import json
import math
import sys
from dataclasses import dataclass, replace
from typing import Any, Callable, Sequence, TextIO

import numpy as np

from . import expr as ex
from .design import characteristic_polynomial
from .errors import DesignError
from .simulate import Trace, design_response, diverged_runs, perturbed_closed_loops, reference_signal, sdp_series
from .writer import write_bytes
from .spec import ModelSection, Spec

__all__ = [
    "plot_response",
    "plot_sdps",
    "plot_envelope",
    "MonteCarlo",
    "monte_carlo",
    "Scan",
    "scan",
    "linearize",
    "equilibrium_input",
    "model_file_text",
    "perturbable_constants",
]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(figure: Any, path: str) -> None:
    """Render to PNG in memory; the writer puts it on disk."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110)
    write_bytes(path, buffer.getvalue())


def plot_response(traces: Sequence[tuple[str, Trace]], path: str, title: str | None = None) -> Any:
    """The paper's Fig. 5: output with command (dashed) and design response above, input below.

    The first trace is drawn thick, further (compared) traces thin.
    """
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
    _save(figure, path)
    plt.close(figure)
    return figure  # closed, but its axes and lines can still be inspected


def plot_sdps(trace: Trace, path: str, title: str | None = None) -> Any:
    """The paper's Fig. 6: each state dependent parameter over time."""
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
    _save(figure, path)
    plt.close(figure)
    return figure  # closed, but its axes and lines can still be inspected


# ---------------------------------------------------------------- Monte Carlo


def perturbable_constants(tree: ex.Expr) -> list[ex.Number]:
    """The floating-point coefficients of an expression, in traversal order.

    Integer literals and exponents are not coefficients; lags and table
    breakpoints are not numbers here at all. Table values are (see
    :func:`sdpgen.simulate.perturbed_closed_loops`)."""
    found: list[ex.Number] = []

    def visit(node: ex.Expr, exponent: bool = False) -> None:
        if isinstance(node, ex.Number):
            if not node.integer and not exponent:
                found.append(node)
        elif isinstance(node, ex.Unary):
            visit(node.operand, exponent)
        elif isinstance(node, ex.Binary):
            visit(node.left, exponent)
            visit(node.right, exponent or node.op == "**")
        elif isinstance(node, ex.Call):
            for arg in node.args:
                visit(arg, exponent)
        elif isinstance(node, ex.Table):
            visit(node.arg, exponent)

    visit(tree)
    return found




@dataclass(frozen=True)
class MonteCarlo:
    """Results of :func:`monte_carlo`; per-run figures over the runs that did not diverge."""

    runs: int
    spread: float
    noise: float
    seed: int
    k: np.ndarray
    r: np.ndarray
    y_design: np.ndarray
    y: np.ndarray  # (runs, steps): true plant outputs
    diverged: np.ndarray  # (runs,) bool
    rms_error: np.ndarray  # (runs,) RMS of r - y
    max_error: np.ndarray  # (runs,) max |r - y|
    rms_design_deviation: np.ndarray  # (runs,) RMS of y - y_d

    @property
    def diverged_fraction(self) -> float:
        return float(np.mean(self.diverged))

    def summary(self) -> dict[str, float]:
        ok = ~self.diverged
        rms, worst = self.rms_error[ok], self.max_error[ok]

        def pick(values: np.ndarray, function) -> float:
            return float(function(values)) if len(values) else math.nan

        return {
            "runs": self.runs,
            "diverged_fraction": self.diverged_fraction,
            "rms_error_mean": pick(rms, np.mean),
            "rms_error_p5": pick(rms, lambda v: np.percentile(v, 5)),
            "rms_error_p50": pick(rms, np.median),
            "rms_error_p95": pick(rms, lambda v: np.percentile(v, 95)),
            "max_error_max": pick(worst, np.max),
            "rms_design_deviation_p95": pick(self.rms_design_deviation[ok], lambda v: np.percentile(v, 95)),
        }


def monte_carlo(
    model: Spec,
    controller_factory: Callable[[], Any],
    runs: int,
    spread: float = 0.1,
    noise: float = 0.0,
    seed: int = 0,
    progress: TextIO | None = sys.stderr,
) -> MonteCarlo:
    """Closed loops of the nominal controller against perturbed plants, batched over runs.

    Each run scales every floating-point coefficient of the plant's a and b
    (and every table value) by an independent factor uniform in
    [1 - spread, 1 + spread], and adds Gaussian measurement noise of standard
    deviation ``noise``. The plant is simulated for all runs at once (numpy);
    each run has its own controller (``controller_factory()``, e.g. the
    generated C). The same seed gives the same result.
    """
    steps = model.simulation.steps
    r = reference_signal(model.simulation.reference, steps)
    controllers = [controller_factory() for _ in range(runs)]
    y, _ = perturbed_closed_loops(model, controllers, spread, noise, seed, progress)
    y_design = design_response(characteristic_polynomial(model.design.poles), model.model.delay, r)
    with np.errstate(all="ignore"):
        error = r[None, :] - y
        diverged = diverged_runs(model, y)
        rms = np.sqrt(np.mean(error**2, axis=1))
        worst = np.max(np.abs(error), axis=1)
        deviation = np.sqrt(np.mean((y - y_design[None, :]) ** 2, axis=1))
    return MonteCarlo(runs, spread, noise, seed, np.arange(steps), r, y_design, y, diverged, rms, worst, deviation)


def plot_envelope(result: MonteCarlo, path: str, title: str | None = None) -> Any:
    """The spread of the outputs over the runs: min-max and 5-95 % bands, the design response, r."""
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
    _save(figure, path)
    plt.close(figure)
    return figure  # closed, but its axes and lines can still be inspected


# ---------------------------------------------------------------- problem regions


@dataclass(frozen=True)
class Scan:
    """Where pole assignability nearly fails, and how large u gets (section 3.1)."""

    min_abs_b: float  # over the trajectory, b_tau{chi_{k+tau}}
    min_abs_b_sample: int
    near_samples: tuple[int, ...]  # samples with |b_tau| below the margin
    margin: float
    max_abs_u: float
    max_abs_u_sample: int
    grid: tuple[tuple[float, float, float], ...]  # (y0, u0, b) at constant operating points
    warnings: tuple[str, ...]


def scan(model: Spec, trace: Trace, grid_y: Sequence[float] = (), grid_u: Sequence[float] = ()) -> Scan:
    """Off-line investigation of problem regions over a closed-loop trajectory (and a grid)."""
    tau = model.model.delay
    b_tau = sdp_series(model, trace.y, trace.u, shift=tau, signals=trace.signals)[:, -1]
    b_zero = ex.compile_numeric(model.model.b)(lambda name, lag: 0.0)
    margin = max(10.0 * model.codegen.b_min, 0.1 * abs(b_zero))
    magnitude = np.abs(b_tau)
    finite = np.where(np.isfinite(magnitude), magnitude, np.inf)
    weakest = int(np.argmin(finite))
    near = tuple(int(k) for k in np.nonzero(finite < margin)[0])
    u_abs = np.where(np.isfinite(trace.u), np.abs(trace.u), np.inf)
    largest = int(np.argmax(u_abs))
    warnings = []
    if near:
        warnings.append(
            f"|b_tau| below {margin:.3g} (10 b_min or 10 % of |b| at zero) at {len(near)} samples, first at k = {near[0]}: "
            "pole assignability nearly fails; gains are held below b_min"
        )
    if not np.all(np.isfinite(trace.u)):
        warnings.append("u is not finite somewhere on the trajectory")
    b_function = ex.compile_numeric(model.model.b)
    grid = []
    for y0 in grid_y:
        for u0 in grid_u:
            value = b_function(_at_rest(y0, u0))
            grid.append((float(y0), float(u0), float(value)))
            if not math.isfinite(value) or abs(value) < margin:
                warnings.append(f"operating point y = {y0:g}, u = {u0:g}: |b| = {abs(value):.3g} below {margin:.3g}")
    return Scan(
        min_abs_b=float(finite[weakest]),
        min_abs_b_sample=weakest,
        near_samples=near,
        margin=margin,
        max_abs_u=float(u_abs[largest]),
        max_abs_u_sample=largest,
        grid=tuple(grid),
        warnings=tuple(warnings),
    )


# ---------------------------------------------------------------- linearisation


def _at_rest(y0: float, u0: float) -> Callable[[str, int], float]:
    """Signal lookup of a constant operating point: every y is y0, every u is u0, measured signals 0."""
    return lambda name, lag: y0 if name == "y" else (u0 if name == "u" else 0.0)


def equilibrium_input(model: Spec, y0: float, low: float = -100.0, high: float = 100.0) -> float:
    """The input u0 that holds the model at rest at y = y0 (all signals constant, measured signals 0).

    Solves y0 = -sum a_m(y0, u0) y0 + b(y0, u0) u0 for u0 in [low, high]: a
    scan for a sign change, then bisection to full precision.

    Raises
    ------
    DesignError
        If no equilibrium input lies in the interval.
    """
    a = [ex.compile_numeric(tree) for tree in model.model.a]
    b = ex.compile_numeric(model.model.b)

    def residual(u0: float) -> float:
        lookup = _at_rest(y0, u0)
        return -sum(f(lookup) for f in a) * y0 + b(lookup) * u0 - y0

    grid = np.linspace(low, high, 2001)
    values = [residual(float(u)) for u in grid]
    for left, right, f_left, f_right in zip(grid[:-1], grid[1:], values[:-1], values[1:]):
        if f_left == 0.0:
            return float(left)
        if math.isfinite(f_left) and math.isfinite(f_right) and (f_left < 0) != (f_right < 0):
            left, right = float(left), float(right)
            for _ in range(200):
                middle = 0.5 * (left + right)
                if (residual(middle) < 0) == (f_left < 0):
                    left = middle
                else:
                    right = middle
            return 0.5 * (left + right)
    raise DesignError(f"{model.source}: model: no input in [{low}, {high}] holds the model at y = {y0}")


def linearize(model: Spec, y0: float, u0: float) -> Spec:
    """A model with constant parameters: every SDP evaluated at y = y0, u = u0 (signals 0).

    The nonlinear model becomes the ``[plant]`` of the result (unless the file
    already had one), so the linear design is verified and simulated against
    the nonlinear plant.
    """

    def at(tree: ex.Expr) -> ex.Number:
        value = ex.compile_numeric(tree)(_at_rest(y0, u0))
        if not math.isfinite(value):
            raise DesignError(f"{model.source}: model: an SDP is not finite at y = {y0}, u = {u0} (got {value})")
        return ex.Number(value)

    section = model.model
    linear = ModelSection(
        n=section.n,
        delay=section.delay,
        a=tuple(at(tree) for tree in section.a),
        b=at(section.b),
        a_text=tuple(repr(at(tree).value) for tree in section.a),
        b_text=repr(at(section.b).value),
        signals=section.signals,
    )
    return replace(model, name=f"{model.name}_linear", model=linear, plant=model.plant or section)


def _toml_string(text: str) -> str:
    return json.dumps(text)  # a JSON string is a valid TOML basic string


def _pole_text(pole: complex) -> str:
    return repr(pole.real) if pole.imag == 0 else _toml_string(f"{pole.real!r}{pole.imag:+}j")


def model_file_text(model: Spec) -> str:
    """The model file of ``model`` as TOML text (what ``sdpgen linearize`` writes)."""

    def section(label: str, part: ModelSection) -> list[str]:
        lines = [f"[{label}]", f"n = {part.n}", f"delay = {part.delay}"]
        lines.append("a = [" + ", ".join(_toml_string(text) for text in part.a_text) + "]")
        lines.append(f"b = {_toml_string(part.b_text)}")
        if label == "model" and part.signals:
            lines.append("signals = [" + ", ".join(_toml_string(name) for name in part.signals) + "]")
        return lines + [""]

    options = model.codegen
    lines = [f"# written by sdpgen linearize from {model.source}", "format = 1", f"name = {_toml_string(model.name)}", ""]
    lines += section("model", model.model)
    lines += ["[design]", "poles = [" + ", ".join(_pole_text(pole) for pole in model.design.poles) + "]"]
    if model.design.future_outputs != "error":
        lines.append(f"future_outputs = {_toml_string(model.design.future_outputs)}")
    lines += ["", "[codegen]", f"real = {_toml_string(options.real)}", f"b_min = {options.b_min!r}"]
    for key in ("u_min", "u_max", "du_max"):
        if getattr(options, key) is not None:
            lines.append(f"{key} = {getattr(options, key)!r}")
    if options.real == "fixed":
        fixed = options.fixed
        lines += ["", "[codegen.fixed]", f"word = {fixed.word}", f"rounding = {_toml_string(fixed.rounding)}"]
        lines += [f"headroom = {fixed.headroom!r}", f"table_size = {fixed.table_size}", f"tolerance = {fixed.tolerance!r}"]
        lines += [f"montecarlo_runs = {fixed.montecarlo_runs}", f"montecarlo_spread = {fixed.montecarlo_spread!r}"]
        lines += [f"montecarlo_noise = {fixed.montecarlo_noise!r}", f"montecarlo_seed = {fixed.montecarlo_seed}"]
        lines += [f"range_{name} = [{low!r}, {high!r}]" for name, (low, high) in fixed.ranges]
    simulation = model.simulation
    lines += ["", "[simulation]", f"steps = {simulation.steps}"]
    lines.append("reference = [" + ", ".join(f"[{sample}, {value!r}]" for sample, value in simulation.reference) + "]")
    if simulation.signals:
        profiles = ", ".join(f"{name} = [" + ", ".join(f"[{k}, {v!r}]" for k, v in profile) + "]" for name, profile in simulation.signals)
        lines.append(f"signals = {{ {profiles} }}")
    lines.append("")
    if model.plant is not None:
        lines += section("plant", model.plant)
    return "\n".join(lines)
