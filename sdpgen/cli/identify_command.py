"""``identify``: a CSV log -> a complete SDP model file (sdpgen.identification)."""

from __future__ import annotations

import argparse
import json
import sys

from ..errors import UsageError
from ..identification.identify import identify, parse_poles, parse_sdp
from ..writer import figure_format, write_text
from .codes import EXIT_OK

__all__ = ["add_identify"]


def add_identify(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "identify",
        help="estimate an SDP model file from a CSV log",
        description=(
            "Estimate an SDP model from logged data: backfitting random walks along the sorted states (ML NVRs, "
            "+-2 sigma bands), a structure search by held-out simulation error, table() lookups refined by the "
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
    parser.add_argument("--kind", choices=("RW", "IRW"), default="RW", help="random walk (default) or integrated random walk")
    parser.add_argument("--y-min", type=float, metavar="V", help="the output's lower saturation (default: detected in the data)")
    parser.add_argument("--y-max", type=float, metavar="V", help="the output's upper saturation (default: detected in the data)")
    parser.add_argument("--no-output-limits", action="store_true",
                        help="do not detect an output saturation (only --y-min/--y-max are written)")
    parser.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    parser.add_argument("--plot", metavar="PNG", help="each SDP against its state with its +-2 sigma band")
    parser.set_defaults(run=run_identify, needs_spec=False)


def run_identify(arguments: argparse.Namespace, spec: object = None) -> int:
    from ..identification.data import read_log

    signal_names = [name.strip() for name in arguments.signals.split(",") if name.strip()]
    for name in signal_names:
        if name in ("u", "y"):
            raise UsageError(f"--signals: {name} is the input or the output, not a measured signal")
    sdp = dict(parse_sdp(text, signal_names) for text in arguments.sdp)
    poles = parse_poles(arguments.poles) if arguments.poles else None
    if arguments.plot:
        figure_format(arguments.plot)  # refused before any work
    log = read_log(arguments.data, signal_names)
    result = identify(log.u, log.y, signals=log.signals, n=arguments.n, delay=arguments.delay, sdp=sdp,
                      name=arguments.name, poles=poles, source=log.source, kind=arguments.kind,
                      detect_limits=not arguments.no_output_limits, y_min=arguments.y_min, y_max=arguments.y_max)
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
