"""The ``sdpgen`` command line: generate, verify, show.

Exit codes: 0 success, 1 verification out of tolerance, 2 bad input
(SpecError, DesignError, usage, unwritable output), 3 BuildError.
Errors print one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Sequence

import numpy as np

from . import __version__
from .analysis import equilibrium_input, linearize, monte_carlo, plot_envelope, plot_response, plot_sdps, scan
from .design import explain, symbolic_model
from .errors import BuildError, SdpgenError, UsageError
from .pipeline import build, generate
from .sim import Plant, closed_loop
from .spec import REAL_TYPES, load_spec, model_file_text, with_real
from .verify import report_text, verify
from .writer import write_sources, write_text


__all__ = ["main"]

EXIT_OK = 0
EXIT_OUT_OF_TOLERANCE = 1
EXIT_BAD_INPUT = 2
EXIT_BUILD_FAILED = 3


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sdpgen",
        description="Nonlinear SDP/PIP pole assignment: model file -> verified C99 controller.",
        epilog="Exit codes: 0 success, 1 verification out of tolerance, 2 bad input, 3 build failure.",
    )
    parser.add_argument("--version", action="version", version=f"sdpgen {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    real_help = f"C real type, overriding [codegen] real ({' or '.join(REAL_TYPES)})"
    gen = commands.add_parser("generate", help="write NAME.h and NAME.c", description="Write the controller's NAME.h and NAME.c (both or neither).")
    gen.add_argument("spec", metavar="SPEC", help="model file (TOML)")
    gen.add_argument("-o", "--output", metavar="DIR", default="generated", help="output directory (default: generated/)")
    gen.add_argument("--real", choices=REAL_TYPES, help=real_help)

    ver = commands.add_parser(
        "verify",
        help="compile the C and check the closed loop against Theorem 2",
        description=(
            "Compile the generated C with cffi, run it in closed loop against the model as plant, "
            "and report max |y - y_d| (Theorem 2) and max |u_C - u_Py| (reference controller on the same history). "
            "Passes when both are within 1e-9 (double) or 1e-4 (float) of max(1, max|r|) and max(1, max|u|)."
        ),
    )
    ver.add_argument("spec", metavar="SPEC", help="model file (TOML)")
    ver.add_argument("--real", choices=REAL_TYPES, help=real_help)
    ver.add_argument("--json", action="store_true", help="print the figures as one JSON object")

    show = commands.add_parser("show", help="print the algebraic solution as equations", description="Print the algebraic solution of the pole assignment, like the paper's eqs. (16)-(19).")
    show.add_argument("spec", metavar="SPEC", help="model file (TOML)")

    sim = commands.add_parser(
        "simulate",
        help="closed loop through the generated C, with plots and CSV",
        description="Run the closed loop through the generated C against the model's plant; plot like the paper's Figs. 5 and 6.",
    )
    sim.add_argument("spec", metavar="SPEC", help="model file (TOML)")
    sim.add_argument("--plot", metavar="FILE.png", help="output, command and design response above, input below (Fig. 5)")
    sim.add_argument("--csv", metavar="FILE.csv", help="one row per sample: k, r, y, y_design, u, signals, every SDP")
    sim.add_argument("--compare", metavar="SPEC2", nargs="+", default=[], help="further designs overlaid in the plot (thin traces)")
    sim.add_argument("--sdp-plot", metavar="FILE.png", help="each SDP over time (Fig. 6)")
    sim.add_argument("--real", choices=REAL_TYPES, help=real_help)

    lin = commands.add_parser(
        "linearize",
        help="write a constant-parameter model at an operating point",
        description=(
            "Evaluate every SDP at y = Y, u = U and write a model file with those constant parameters; the original "
            "model becomes its [plant], so verify and simulate run the linear design against the nonlinear plant."
        ),
    )
    lin.add_argument("spec", metavar="SPEC", help="model file (TOML)")
    lin.add_argument("--at", required=True, metavar="y=Y[,u=U]", help="the operating point (without u: the input that holds the model at rest at y)")
    lin.add_argument("-o", "--output", metavar="FILE", help="model file to write (default: print it)")

    mc = commands.add_parser(
        "montecarlo",
        help="robustness: perturbed plants and measurement noise",
        description="Closed loops of the nominal controller against plants with every coefficient perturbed, plus measurement noise.",
    )
    mc.add_argument("spec", metavar="SPEC", help="model file (TOML)")
    mc.add_argument("--runs", type=int, required=True, help="number of runs")
    mc.add_argument("--param-spread", default="10%", help="uniform relative spread of each coefficient (default 10%%)")
    mc.add_argument("--noise", type=float, default=0.0, help="standard deviation of Gaussian measurement noise")
    mc.add_argument("--seed", type=int, default=0, help="random seed (same seed, same result)")
    mc.add_argument("--plot", metavar="FILE.png", help="envelope of the outputs")
    mc.add_argument("--json", action="store_true", help="print the statistics as one JSON object")

    sc = commands.add_parser(
        "scan",
        help="problem regions: where pole assignability nearly fails",
        description="Over the simulated trajectory (and optionally a grid of operating points) report min |b_tau|, where it nearly vanishes, and max |u|.",
    )
    sc.add_argument("spec", metavar="SPEC", help="model file (TOML)")
    sc.add_argument("--grid", metavar="y=A:B:N,u=C:D:M", help="also evaluate b at constant operating points")
    return parser


def _operating_point(text: str, option: str) -> dict[str, str]:
    values = {}
    for part in text.split(","):
        key, _, value = part.partition("=")
        if not value:
            raise UsageError(f"{option}: expected name=value pairs separated by commas, got {text!r}")
        values[key.strip()] = value.strip()
    return values


def _number(text: str, option: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"{option}: not a number (got {text!r})") from None
    if not math.isfinite(value):
        raise UsageError(f"{option}: not finite (got {text!r})")
    return value


def _spread(text: str) -> float:
    value = _number(text.rstrip("%"), "--param-spread") / (100.0 if text.endswith("%") else 1.0)
    if not 0.0 <= value < 1.0:
        raise UsageError(f"--param-spread: expected 0 <= spread < 100%, got {text!r}")
    return value


def _grid(text: str | None) -> tuple[list[float], list[float]]:
    if not text:
        return [], []
    values = _operating_point(text, "--grid")
    axes = []
    for key in ("y", "u"):
        if key not in values:
            raise UsageError(f"--grid: expected y=A:B:N,u=C:D:M, got {text!r}")
        parts = values[key].split(":")
        if len(parts) != 3:
            raise UsageError(f"--grid: {key} needs start:stop:count, got {values[key]!r}")
        start, stop = _number(parts[0], "--grid"), _number(parts[1], "--grid")
        try:
            count = int(parts[2])
        except ValueError:
            raise UsageError(f"--grid: count must be an integer, got {parts[2]!r}") from None
        if not 1 <= count <= 1000:
            raise UsageError(f"--grid: count must be 1 .. 1000, got {count}")
        axes.append(list(np.linspace(start, stop, count)))
    return axes[0], axes[1]


def _run(arguments: argparse.Namespace) -> int:
    spec = load_spec(arguments.spec)
    if arguments.command == "generate":
        sources = generate(with_real(spec, arguments.real))
        header, source = write_sources(sources, arguments.output)
        print(f"wrote {header} and {source}")
        return EXIT_OK
    if arguments.command == "verify":
        verification, _ = verify(with_real(spec, arguments.real))
        if arguments.json:
            print(json.dumps(verification.as_dict(), sort_keys=True, allow_nan=False))
        else:
            sys.stdout.write(report_text(verification))
        return EXIT_OK if verification.passed else EXIT_OUT_OF_TOLERANCE
    if arguments.command == "show":
        sys.stdout.write(explain(symbolic_model(spec), spec.design.poles))
        return EXIT_OK
    if arguments.command == "simulate":
        return _simulate(arguments, spec)
    if arguments.command == "linearize":
        point = _operating_point(arguments.at, "--at")
        if set(point) not in ({"y", "u"}, {"y"}):
            raise UsageError(f"--at: expected y=Y[,u=U], got {arguments.at!r}")
        y0 = _number(point["y"], "--at")
        u0 = _number(point["u"], "--at") if "u" in point else equilibrium_input(spec, y0)
        linear = linearize(spec, y0, u0)
        text = model_file_text(linear)
        if arguments.output:
            print(f"wrote {write_text(arguments.output, text)}")
        else:
            sys.stdout.write(text)
        return EXIT_OK
    if arguments.command == "montecarlo":
        if arguments.runs < 1:
            raise UsageError(f"--runs: expected an integer >= 1, got {arguments.runs}")
        if not (math.isfinite(arguments.noise) and arguments.noise >= 0):
            raise UsageError(f"--noise: expected a finite number >= 0, got {arguments.noise}")
        nominal = build(spec)
        result = monte_carlo(spec, nominal.clone, arguments.runs, _spread(arguments.param_spread), arguments.noise, arguments.seed)
        summary = result.summary()
        if arguments.plot:
            plot_envelope(result, arguments.plot, f"{spec.name}: Monte Carlo envelope")
        if arguments.json:
            print(json.dumps({key: (value if math.isfinite(value) else None) for key, value in summary.items()}, sort_keys=True))
        else:
            for key, value in summary.items():
                print(f"  {key:26s} {value:.6g}")
        return EXIT_OK
    grid_y, grid_u = _grid(arguments.grid)
    trace = closed_loop(build(spec), Plant.from_model(spec))
    report = scan(spec, trace, grid_y, grid_u)
    print(f"{spec.name}: {len(trace.k)} samples")
    print(f"  min |b_tau| = {report.min_abs_b:.6g} at k = {report.min_abs_b_sample} (margin {report.margin:.3g})")
    print(f"  max |u|     = {report.max_abs_u:.6g} at k = {report.max_abs_u_sample}")
    for y0, u0, value in report.grid:
        print(f"  b at y = {y0:g}, u = {u0:g}: {value:.6g}")
    for warning in report.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    return EXIT_OK


def _simulate(arguments: argparse.Namespace, spec) -> int:
    spec = with_real(spec, arguments.real)
    trace = closed_loop(build(spec), Plant.from_model(spec))
    traces = [(spec.name, trace)]
    for other in arguments.compare:
        compared = with_real(load_spec(other), arguments.real)
        traces.append((compared.name, closed_loop(build(compared), Plant.from_model(compared))))
    if arguments.plot:
        plot_response(traces, arguments.plot, f"{spec.name}: closed loop through the generated C")
    if arguments.sdp_plot:
        plot_sdps(trace, arguments.sdp_plot, f"{spec.name}: state dependent parameters")
    if arguments.csv:
        trace.to_csv(arguments.csv)
    deviation = float(np.max(np.abs(trace.y - trace.y_design)))
    print(f"{spec.name}: {len(trace.k)} samples, max |y - y_d| = {deviation:.3e}, max |u| = {float(np.max(np.abs(trace.u))):.6g}")
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sdpgen`` console script; returns the exit code."""
    arguments = _parser().parse_args(argv)
    try:
        return _run(arguments)
    except BuildError as exc:
        print(f"sdpgen: error: {exc}", file=sys.stderr)
        return EXIT_BUILD_FAILED
    except SdpgenError as exc:
        print(f"sdpgen: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


def console() -> None:
    """Console-script wrapper: exit with :func:`main`'s code."""
    sys.exit(main())


if __name__ == "__main__":  # pragma: no cover
    console()
