"""The ``sdpgen`` command line: one registration per subcommand.

Exit codes (:mod:`sdpgen.cli.codes`): 0 success, 1 verification out of
tolerance, 2 bad input (SpecError, DesignError, usage, unwritable output),
3 BuildError. Errors print one line on stderr, never a traceback.

Each subcommand is an ``add_NAME(commands)`` that declares its options and
sets ``run``, a function of the parsed arguments and the loaded spec;
adding a subcommand is one entry in :data:`SUBCOMMANDS`.
"""

from __future__ import annotations

import argparse
import sys
from typing import Callable, Sequence

from .. import __version__
from ..errors import BuildError, SdpgenError
from ..spec import load_spec
from .analysis_commands import add_linearize, add_montecarlo, add_scan, add_simulate
from .codes import EXIT_BAD_INPUT, EXIT_BUILD_FAILED, EXIT_OK, EXIT_OUT_OF_TOLERANCE
from .controller_commands import add_generate, add_show, add_verify

__all__ = ["main", "console", "EXIT_OK", "EXIT_OUT_OF_TOLERANCE", "EXIT_BAD_INPUT", "EXIT_BUILD_FAILED"]

#: The subcommands, in the order ``sdpgen --help`` lists them.
SUBCOMMANDS: tuple[Callable[[argparse._SubParsersAction], None], ...] = (
    add_generate, add_verify, add_show, add_simulate, add_linearize, add_montecarlo, add_scan,
)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sdpgen",
        description="Nonlinear SDP/PIP pole assignment: model file -> verified C99 controller.",
        epilog="Exit codes: 0 success, 1 verification out of tolerance, 2 bad input, 3 build failure.",
    )
    parser.add_argument("--version", action="version", version=f"sdpgen {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in SUBCOMMANDS:
        add(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sdpgen`` console script; returns the exit code."""
    arguments = _parser().parse_args(argv)
    try:
        return arguments.run(arguments, load_spec(arguments.spec))
    except BuildError as exc:
        print(f"sdpgen: error: {exc}", file=sys.stderr)
        return EXIT_BUILD_FAILED
    except SdpgenError as exc:
        print(f"sdpgen: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


def console() -> None:
    """Console-script wrapper: exit with :func:`main`'s code."""
    sys.exit(main())
