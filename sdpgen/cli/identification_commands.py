"""``validate`` (and ``identify``): from logged plant data to a model file, and back."""

from __future__ import annotations

import argparse
import json
import sys

from ..identification.data import read_log
from ..identification.plots import plot_validation
from ..identification.validate import report_text, validate
from ..spec import Spec
from ..writer import figure_format
from .codes import EXIT_OK

__all__ = ["add_validate", "run_validate"]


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
    result = validate(spec, read_log(arguments.data, spec.model.signals))
    if result.diverged:  # reported, not an error: the figures say how badly the model simulates
        print(
            f"sdpgen: warning: {result.data}: the free run of {result.model} is not finite at {result.nonfinite} "
            f"of {result.samples} samples, first at sample {result.first_nonfinite} (the model diverges on this record)",
            file=sys.stderr,
        )
    if arguments.plot:
        plot_validation(result, arguments.plot)
    if arguments.json:
        print(json.dumps(result.as_dict(), sort_keys=True, allow_nan=False))
    else:
        sys.stdout.write(report_text(result))
        if arguments.plot:
            print(f"wrote {arguments.plot}")
    return EXIT_OK
