"""``identify`` and ``validate``: from logged plant data to a model file, and back (sdpgen.identification)."""

from __future__ import annotations

import argparse
import json
import sys

from ..errors import UsageError
from ..identification.data import read_log
from ..identification.estimators import DEFAULT_ESTIMATOR, ESTIMATORS, estimators_help
from ..identification.identify import fixed_states, identify_log, parse_poles
from ..identification.plots import plot_validation
from ..identification.validate import report_text, validate
from ..spec import Spec
from ..writer import figure_format, output_group, write_text
from .codes import EXIT_OK
from .progress import Progress
from .shared import files_read

__all__ = ["add_identify", "run_identify", "add_validate", "run_validate"]


def add_identify(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "identify",
        help="estimate an SDP model file from a CSV log",
        description=(
            "Estimate an SDP model from logged data: each SDP along its sorted state (by default backfitting random walks "
            "with ML NVRs and +-2 sigma bands; --kind), a structure search by held-out simulation error, table() lookups refined by the "
            "simulation error, and a complete model file with a default design that `sdpgen verify` passes."
        ),
    )
    parser.add_argument("data", metavar="DATA.csv", help="log with a header row; columns u and y required")
    parser.add_argument("-o", "--output", metavar="MODEL.toml", required=True, help="model file to write")
    parser.add_argument("--n", type=int, metavar="N", help="number of a-parameters (default: searched over 1..4)")
    parser.add_argument("--delay", type=int, metavar="T", help="delay tau (default: searched over 1..6)")
    parser.add_argument("--signals", metavar="w,v", default="", help="measured-signal columns, comma-separated")
    parser.add_argument("--sdp", action="append", default=[], metavar="NAME=SIG[k-L]",
                        help="scheduling variable of one SDP, e.g. a1=y[k-1] or b=u[k-2] (repeatable)")
    parser.add_argument("--name", default="identified", help="model name (C prefix), default 'identified'")
    parser.add_argument("--poles", metavar="P,P,...", help="closed-loop poles instead of the default design")
    parser.add_argument("--kind", choices=tuple(ESTIMATORS), default=DEFAULT_ESTIMATOR, help=estimators_help())
    parser.add_argument("--y-min", type=float, metavar="V", help="the output's lower saturation (default: detected in the data)")
    parser.add_argument("--y-max", type=float, metavar="V", help="the output's upper saturation (default: detected in the data)")
    parser.add_argument("--no-output-limits", action="store_true",
                        help="do not detect an output saturation (only --y-min/--y-max are written)")
    parser.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    parser.add_argument("--plot", metavar="PNG", help="each SDP against its state with its +-2 sigma band")
    parser.set_defaults(run=run_identify, needs_spec=False)


def run_identify(arguments: argparse.Namespace, spec: object = None) -> int:
    signal_names = [name.strip() for name in arguments.signals.split(",") if name.strip()]
    for name in signal_names:
        if name in ("u", "y"):
            raise UsageError(f"--signals: {name} is the input or the output, not a measured signal")
    fixed_states(arguments.sdp, signal_names)  # a bad or repeated --sdp is refused before the data are read
    sdp = list(arguments.sdp)
    poles = parse_poles(arguments.poles) if arguments.poles else None
    if arguments.plot:
        figure_format(arguments.plot)  # refused before any work
    # the model file and its plot: both or neither, checked before any work, never over the log
    with output_group([arguments.data], {"-o": arguments.output, "--plot": arguments.plot}):
        log = read_log(arguments.data, signal_names)
        progress = Progress(command="identify", unit="")  # on a terminal, after about two seconds
        try:
            result = identify_log(log, n=arguments.n, delay=arguments.delay, sdp=sdp, name=arguments.name, poles=poles,
                                  kind=arguments.kind, detect_limits=not arguments.no_output_limits,
                                  y_min=arguments.y_min, y_max=arguments.y_max, progress=progress)
        finally:
            progress.close()
        written = write_text(arguments.output, result.text)
        if arguments.plot:
            from ..identification.plots_sdp import plot_identified_sdps
            plot_identified_sdps(result, arguments.plot)
    if arguments.json:
        print(json.dumps({**result.as_dict(), "output": str(written)}, sort_keys=True, allow_nan=False))
    else:
        sys.stdout.write(result.ranking_text())
        figures = result.figures
        print(f"chosen: {result.structure.label()}")
        for key, value in zip(("y_min", "y_max"), result.limits):
            if value is not None:
                print(f"output saturation: {key} = {value!r} ({figures[f'samples_at_{key}']} samples at it)")
        print(f"one-step RMSE {figures['prediction_rmse']:.4g}, simulation RMSE {figures['simulation_rmse']:.4g}, "
              f"R_T^2 {figures['rt2']:.4f}, {figures['samples']} samples, {figures['seconds']:.1f} s")
        print(f"wrote {written}")
    return EXIT_OK


def add_validate(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "validate",
        help="judge a model file against a logged record (free-run simulation)",
        description=(
            "Simulate the model file's [model] free-running on the logged input (and measured signals), "
            "started from the first L measured outputs (L: the largest lag of y, u or a signal in the model, "
            "at least n and the delay), and report over samples L..N-1 the simulation RMSE, the one-step "
            "prediction RMSE and R_T^2 = 1 - var(simulation error)/var(y)."
        ),
    )
    parser.add_argument("spec", metavar="MODEL", help="model file (TOML)")
    parser.add_argument("data", metavar="DATA", help="CSV log: a header row naming u, y and the model's measured signals")
    parser.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    parser.add_argument("--plot", metavar="FILE.png", help="measured y, the simulation and the one-step prediction (.png, .pdf or .svg)")
    parser.set_defaults(run=run_validate)


def run_validate(arguments: argparse.Namespace, spec: Spec) -> int:
    if arguments.plot:
        figure_format(arguments.plot)  # an unknown suffix is refused before any work
    with output_group([*files_read(spec), arguments.data], {"--plot": arguments.plot}):
        progress = Progress(command="validate")  # on a terminal, after about two seconds
        try:
            result = validate(spec, read_log(arguments.data, spec.model.signals), progress=progress)
        finally:
            progress.close()
        if arguments.plot:
            plot_validation(result, arguments.plot)
    if result.diverged:  # reported, not an error: the figures say how badly the model simulates
        print(
            f"sdpgen: warning: {result.data}: the free run of {result.model} is not finite at {result.nonfinite} "
            f"of {result.samples} samples, first at sample {result.first_nonfinite} (the model diverges on this record)",
            file=sys.stderr,
        )
    if arguments.json:
        print(json.dumps(result.as_dict(), sort_keys=True, allow_nan=False))
    else:
        sys.stdout.write(report_text(result))
        if arguments.plot:
            print(f"wrote {arguments.plot}")
    return EXIT_OK
