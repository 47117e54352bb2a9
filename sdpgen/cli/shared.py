"""What the subcommands that read a model file share: the SPEC argument, ``--real``, ``--json`` and a verdict's report."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Callable, TypeVar

from ..spec import REAL_TYPES, Spec
from ..spec.tables import table_files
from .codes import EXIT_OK, EXIT_OUT_OF_TOLERANCE

__all__ = ["REAL_HELP", "model_command", "add_real_option", "add_json_option", "report_verdict", "files_read"]

REAL_HELP = f"C real type, overriding [codegen] real ({' or '.join(REAL_TYPES)})"

Result = TypeVar("Result")


def model_command(
    commands: argparse._SubParsersAction, name: str, *, help: str, description: str, run: Callable[[argparse.Namespace, object], int],
) -> argparse.ArgumentParser:
    """The parser of a subcommand that reads a model file: SPEC first, then what the caller adds.

    :func:`sdpgen.cli.main` loads ``arguments.spec`` and hands the spec to ``run``.
    """
    parser = commands.add_parser(name, help=help, description=description)
    parser.add_argument("spec", metavar="SPEC", help="model file (TOML)")
    parser.set_defaults(run=run)
    return parser


def files_read(*specs: Spec) -> list[Path]:
    """The files a run read for these specs (each model file and its table files): no output may be one of them."""
    return [path for spec in specs for path in (Path(spec.source), *table_files(spec))]


def add_real_option(parser: argparse.ArgumentParser) -> None:
    """``--real``: the build's real type instead of the model file's ``[codegen] real`` (:func:`sdpgen.spec.with_real`)."""
    parser.add_argument("--real", choices=REAL_TYPES, help=REAL_HELP)


def add_json_option(parser: argparse.ArgumentParser, what: str) -> None:
    """``--json``: print ``what`` (e.g. "the figures") as one JSON object instead of the text report."""
    parser.add_argument("--json", action="store_true", help=f"print {what} as one JSON object")


def report_verdict(result: Result, text: Callable[[Result], str], as_json: bool, passed: bool) -> int:
    """Print ``result`` (its ``as_dict()`` as one JSON object, or ``text(result)``) and return the exit code of its verdict."""
    if as_json:
        print(json.dumps(result.as_dict(), sort_keys=True, allow_nan=False))
    else:
        sys.stdout.write(text(result))
    return EXIT_OK if passed else EXIT_OUT_OF_TOLERANCE
