"""The ``sdpgen`` command line: one registration per subcommand.

Exit codes (:mod:`sdpgen.cli.codes`): 0 success, 1 verification out of
tolerance, 2 bad input (SpecError, DesignError, usage, unwritable output),
3 BuildError, 4 an internal error (a bug in sdpgen). Errors print one line
on stderr, never a traceback; ``--debug`` adds the traceback of an internal
error. Python warnings of the libraries (numpy's floating-point warnings, scipy's)
never reach stderr, except with ``--debug``: sdpgen's own warnings are lines of their own.

Each subcommand is an ``add_NAME(commands)`` that declares its options and
sets ``run``, a function of the parsed arguments and the loaded spec (a
subcommand that reads no model file sets ``needs_spec=False`` and gets
None); adding a subcommand is one entry in :data:`SUBCOMMANDS`. A subcommand
that reads a model file starts from :func:`~sdpgen.cli.shared.model_command`
and takes ``--real`` and ``--json`` from there too.
"""

from __future__ import annotations

import argparse
import sys
import traceback
import warnings
from typing import Callable, Sequence

from .. import __version__
from ..errors import BuildError, SdpgenError
from ..spec import load_spec
from .analysis_commands import add_linearize, add_montecarlo, add_scan, add_simulate
from .codes import EXIT_BAD_INPUT, EXIT_BUILD_FAILED, EXIT_INTERNAL_ERROR, EXIT_OK, EXIT_OUT_OF_TOLERANCE
from .controller_commands import add_generate, add_show, add_verify
from .identification_commands import add_identify, add_validate
from .project_commands import add_cmake_dir, add_examples, add_init
from .prove_command import add_prove

__all__ = ["main", "console", "EXIT_OK", "EXIT_OUT_OF_TOLERANCE", "EXIT_BAD_INPUT", "EXIT_BUILD_FAILED", "EXIT_INTERNAL_ERROR"]

#: The subcommands, in the order ``sdpgen --help`` lists them.
SUBCOMMANDS: tuple[Callable[[argparse._SubParsersAction], None], ...] = (
    add_generate, add_verify, add_show, add_simulate, add_linearize, add_montecarlo, add_scan, add_identify, add_validate,
    add_prove, add_init, add_examples, add_cmake_dir,
)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sdpgen",
        description="Nonlinear SDP/PIP pole assignment: model file -> verified C99 controller.",
        epilog=(
            f"Exit codes: {EXIT_OK} success, {EXIT_OUT_OF_TOLERANCE} verification out of tolerance (prove: not proven), "
            f"{EXIT_BAD_INPUT} bad input, {EXIT_BUILD_FAILED} build failure, {EXIT_INTERNAL_ERROR} internal error."
        ),
    )
    parser.add_argument("--version", action="version", version=f"sdpgen {__version__}")
    parser.add_argument("--debug", action="store_true", help="show the traceback of an internal error")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in SUBCOMMANDS:
        add(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sdpgen`` console script; returns the exit code."""
    arguments = _parser().parse_args(argv)
    try:
        with warnings.catch_warnings():
            if not arguments.debug:  # a library's warning (numpy, scipy) is no message for a user: sdpgen says its own
                warnings.simplefilter("ignore")
            spec = load_spec(arguments.spec) if getattr(arguments, "needs_spec", True) else None
            return arguments.run(arguments, spec)
    except BuildError as exc:
        print(f"sdpgen: error: {exc}", file=sys.stderr)
        return EXIT_BUILD_FAILED
    except SdpgenError as exc:
        print(f"sdpgen: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:  # noqa: BLE001 - anything else is a bug: say so in one line, never as a tolerance failure
        if arguments.debug:
            traceback.print_exc()
        reason = " ".join(str(exc).split())[:300]
        print(f"sdpgen: internal error: {type(exc).__name__}: {reason}", file=sys.stderr)
        return EXIT_INTERNAL_ERROR


def console() -> None:
    """Console-script wrapper: exit with :func:`main`'s code."""
    sys.exit(main())
