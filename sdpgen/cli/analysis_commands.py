"""``simulate``, ``linearize``, ``montecarlo`` and ``scan``: studies on top of the closed loop."""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from ..analysis import equilibrium_input, figure_format, linearize, monte_carlo, plot_envelope, plot_response, plot_sdps, scan
from ..errors import UsageError
from ..pipeline import build
from ..sim import Plant, closed_loop
from ..spec import MAX_MONTECARLO_RUNS, Spec, load_spec, model_file_text, with_real
from ..writer import output_group, write_text
from .codes import EXIT_OK
from .options import grid, number, operating_point, spread
from .shared import add_json_option, add_real_option, files_read, model_command

__all__ = ["add_simulate", "add_linearize", "add_montecarlo", "add_scan", "MAX_SEED"]

MAX_SEED = 2**32 - 1  # the largest --seed (and [codegen.fixed] montecarlo_seed)


def add_simulate(commands: argparse._SubParsersAction) -> None:
    parser = model_command(
        commands,
        "simulate",
        help="closed loop through the generated C, with plots and CSV",
        description="Run the closed loop through the generated C against the model's plant; plot like the paper's Figs. 5 and 6.",
        run=run_simulate,
    )
    parser.add_argument("--plot", metavar="FILE.png", help="output, command and design response above, input below (Fig. 5)")
    parser.add_argument("--csv", metavar="FILE.csv", help="one row per sample: k, r, y, y_design, u, signals, every SDP")
    parser.add_argument("--compare", metavar="SPEC2", nargs="+", default=[], help="further designs overlaid in the plot (thin traces)")
    parser.add_argument("--sdp-plot", metavar="FILE.png", help="each SDP over time (Fig. 6)")
    add_real_option(parser)


def run_simulate(arguments: argparse.Namespace, spec: Spec) -> int:
    for path in (arguments.plot, arguments.sdp_plot):
        if path:
            figure_format(path)  # every output refused before any is written
    spec = with_real(spec, arguments.real)
    compared = [with_real(load_spec(other), arguments.real) for other in arguments.compare]
    written = []
    # the plots and the CSV: all of them or none, never over a model or table file of the run
    with output_group(files_read(spec, *compared), {"--plot": arguments.plot, "--sdp-plot": arguments.sdp_plot, "--csv": arguments.csv}):
        trace = closed_loop(build(spec), Plant.from_model(spec))
        traces = [(spec.name, trace)] + [(other.name, closed_loop(build(other), Plant.from_model(other))) for other in compared]
        if arguments.plot:
            plot_response(traces, arguments.plot, f"{spec.name}: closed loop through the generated C")
            written.append(arguments.plot)
        if arguments.sdp_plot:
            plot_sdps(trace, arguments.sdp_plot, f"{spec.name}: state dependent parameters")
            written.append(arguments.sdp_plot)
        if arguments.csv:
            written.append(str(trace.to_csv(arguments.csv)))
    deviation = float(np.max(np.abs(trace.y - trace.y_design)))
    duration = "" if spec.sample_time is None else f" ({len(trace.k) * spec.sample_time:.6g} s at {spec.sample_time!r} s)"
    print(f"{spec.name}: {len(trace.k)} samples{duration}, max |y - y_d| = {deviation:.3e}, max |u| = {float(np.max(np.abs(trace.u))):.6g}")
    for path in written:
        print(f"wrote {path}")
    return EXIT_OK


def add_linearize(commands: argparse._SubParsersAction) -> None:
    parser = model_command(
        commands,
        "linearize",
        help="write a constant-parameter model at an operating point",
        description=(
            "Evaluate every SDP at y = Y, u = U and write a model file with those constant parameters; the original "
            "model becomes its [plant], so verify and simulate run the linear design against the nonlinear plant."
        ),
        run=run_linearize,
    )
    parser.add_argument("--at", required=True, metavar="y=Y[,u=U]", help="the operating point (without u: the input that holds the model at rest at y)")
    parser.add_argument("-o", "--output", metavar="FILE", help="model file to write (default: print it)")


def run_linearize(arguments: argparse.Namespace, spec: Spec) -> int:
    point = operating_point(arguments.at, "--at")
    if set(point) not in ({"y", "u"}, {"y"}):
        raise UsageError(f"--at: expected y=Y[,u=U], got {arguments.at!r}")
    y0 = number(point["y"], "--at")
    u0 = number(point["u"], "--at") if "u" in point else equilibrium_input(spec, y0)
    text = model_file_text(linearize(spec, y0, u0))
    if arguments.output:
        with output_group(files_read(spec), {"-o": arguments.output}):
            written = write_text(arguments.output, text)
        print(f"wrote {written}")
    else:
        sys.stdout.write(text)
    return EXIT_OK


def add_montecarlo(commands: argparse._SubParsersAction) -> None:
    parser = model_command(
        commands,
        "montecarlo",
        help="robustness: perturbed plants and measurement noise",
        description="Closed loops of the nominal controller against plants with every coefficient perturbed, plus measurement noise.",
        run=run_montecarlo,
    )
    parser.add_argument("--runs", type=int, required=True, help="number of runs (1 .. 10000)")
    parser.add_argument("--param-spread", default="10%", help="uniform relative spread of each coefficient (default 10%%)")
    parser.add_argument("--noise", type=float, default=0.0, help="standard deviation of Gaussian measurement noise")
    parser.add_argument("--seed", type=int, default=0, help="random seed, 0 .. 2**32-1 (same seed, same result)")
    parser.add_argument("--plot", metavar="FILE.png", help="envelope of the outputs")
    add_json_option(parser, "the statistics")


def run_montecarlo(arguments: argparse.Namespace, spec: Spec) -> int:
    # the model file's own limits: runs as [codegen.fixed] montecarlo_runs, a seed numpy takes
    if not 1 <= arguments.runs <= MAX_MONTECARLO_RUNS:
        raise UsageError(f"--runs: expected an integer in 1..{MAX_MONTECARLO_RUNS}, got {arguments.runs}")
    if not 0 <= arguments.seed <= MAX_SEED:
        raise UsageError(f"--seed: expected an integer in 0..{MAX_SEED}, got {arguments.seed}")
    if not (math.isfinite(arguments.noise) and arguments.noise >= 0):
        raise UsageError(f"--noise: expected a finite number >= 0, got {arguments.noise}")
    if arguments.plot:
        figure_format(arguments.plot)
    with output_group(files_read(spec), {"--plot": arguments.plot}):  # the plot's target checked before the runs
        nominal = build(spec)
        result = monte_carlo(spec, nominal.clone, arguments.runs, spread(arguments.param_spread), arguments.noise, arguments.seed, progress=sys.stderr)
        if arguments.plot:
            plot_envelope(result, arguments.plot, f"{spec.name}: Monte Carlo envelope", spec=spec)
    summary = result.summary()
    if arguments.json:
        print(json.dumps({key: (value if math.isfinite(value) else None) for key, value in summary.items()}, sort_keys=True))
    else:
        for key, value in summary.items():
            print(f"  {key:26s} {value:.6g}")
    if arguments.plot:  # with --json on stderr, so that stdout stays one JSON object
        print(f"wrote {arguments.plot}", file=sys.stderr if arguments.json else sys.stdout)
    return EXIT_OK


def add_scan(commands: argparse._SubParsersAction) -> None:
    parser = model_command(
        commands,
        "scan",
        help="problem regions: where pole assignability nearly fails",
        description="Over the simulated trajectory (and optionally a grid of operating points) report min |b_tau|, where it nearly vanishes, and max |u|.",
        run=run_scan,
    )
    parser.add_argument("--grid", metavar="y=A:B:N,u=C:D:M", help="also evaluate b at constant operating points")


def run_scan(arguments: argparse.Namespace, spec: Spec) -> int:
    grid_y, grid_u = grid(arguments.grid)
    trace = closed_loop(build(spec), Plant.from_model(spec))
    report = scan(spec, trace, grid_y, grid_u)
    print(f"{spec.name}: {len(trace.k)} samples")
    print(f"  min |b_tau| = {report.min_abs_b:.6g} at k = {report.min_abs_b_sample} (margin {report.margin:.3g})")
    print(f"  max |u|     = {report.max_abs_u:.6g} at k = {report.max_abs_u_sample}")
    for y0, u0, value in report.grid:
        print(f"  b at y = {y0:g}, u = {u0:g}: {value:.6g}")
    for warning in report.warnings:
        print(f"sdpgen: warning: {warning}", file=sys.stderr)
    return EXIT_OK
