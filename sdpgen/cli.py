"""The ``sdpgen`` command line: generate, verify, show.

Exit codes: 0 success, 1 verification out of tolerance, 2 bad input
(SpecError, DesignError, usage, unwritable output), 3 BuildError.
Errors print one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Sequence

from . import __version__
from .errors import BuildError, SdpgenError
from .explain import explain
from .model import build_model
from .pipeline import generate, verify
from .simulate import Verification
from .spec import REAL_TYPES, load_spec, with_real
from .writer import write_sources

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
    return parser


def _format_report(verification: Verification) -> str:
    verdict = "PASS" if verification.passed else "FAIL (out of tolerance)"
    if verification.theorem2:
        deviation = f"  max |y - y_d|    = {verification.max_y_error:.3e}   (bound {verification.y_bound:.3e})\n"
    else:
        deviation = (
            f"  max |y - y_d|    = {verification.max_y_error:.3e}   "
            "(deviation from the design: the [plant] differs from the model, Theorem 2 is not claimed)\n"
        )
    return (
        f"{verification.name} ({verification.real}, {verification.steps} samples): {verdict}\n"
        + deviation
        + f"  max |u_C - u_Py| = {verification.max_u_error:.3e}   (bound {verification.u_bound:.3e})\n"
        f"  min |b_tau|      = {verification.min_abs_b:.6g}\n"
        f"  max |u|          = {verification.max_abs_u:.6g}\n"
    )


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
            sys.stdout.write(_format_report(verification))
        return EXIT_OK if verification.passed else EXIT_OUT_OF_TOLERANCE
    sys.stdout.write(explain(build_model(spec), spec.design.poles))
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
