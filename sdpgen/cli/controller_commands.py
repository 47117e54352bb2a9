"""``generate``, ``verify`` and ``show``: the controller itself."""

from __future__ import annotations

import argparse
import sys
from decimal import Decimal
from pathlib import Path

from .. import contract
from ..errors import UsageError
from ..design import explain, symbolic_model
from ..errors import UsageError
from ..pipeline import generate
from ..spec import Spec, with_real
from ..spec.tables import table_files
from ..target import CORES
from ..verify import report_text, verify, verify_on_target
from ..writer import write_sources
from .codes import EXIT_OK
from .progress import Progress
from .shared import add_json_option, add_real_option, files_read, model_command, report_verdict

__all__ = ["add_generate", "add_verify", "add_show"]

TARGET_NAMES = tuple(CORES)


def add_generate(commands: argparse._SubParsersAction) -> None:
    parser = model_command(
        commands, "generate", help="write NAME.h and NAME.c", description="Write the controller's NAME.h and NAME.c (both or neither).", run=run_generate,
    )
    parser.add_argument("-o", "--output", metavar="DIR", default="generated", help="output directory (default: generated/)")
    add_real_option(parser)
    parser.add_argument(
        "--list-files", action="store_true",
        help="write nothing; print the header and source it would write, then the model file and the CSV table files it reads, one absolute path per line (for build systems)",
    )


def run_generate(arguments: argparse.Namespace, spec: Spec) -> int:
    if arguments.list_files:
        output = Path(arguments.output).resolve()
        # NAME.h and NAME.c: the generator's file names (docs/c-api.md)
        listed = (output / f"{spec.name}.h", output / f"{spec.name}.c", Path(spec.source).resolve(), *table_files(spec))
        for path in listed:  # one path per line: a line break inside one would read as two
            if "\n" in str(path) or "\r" in str(path):
                raise UsageError(f"{spec.source}: --list-files: a listed path holds a line break (expected one path per line, got {str(path)!r})")
        for path in listed:
            print(path)
        return EXIT_OK
    sources = generate(with_real(spec, arguments.real))
    header, source = write_sources(sources, arguments.output, inputs=files_read(spec))
    print(f"wrote {header} and {source}")
    return EXIT_OK


def _tolerance_text() -> str:
    """verify's pass criterion, with the tolerances of :mod:`sdpgen.contract` (read when the parser is made)."""

    def number(value: float) -> str:  # 1e-9, not 1e-09 or 0.000000001
        return f"{Decimal(repr(value)).normalize():e}"

    return (
        f"Passes when both are within {number(contract.DOUBLE_TOLERANCE)} (double) or {number(contract.FLOAT_TOLERANCE)} (float) "
        "of max(1, max|r|) and max(1, max|u|) (fixed point: |y - y_d| within [codegen.fixed] tolerance, "
        f"default {number(contract.FIXED_TOLERANCE)}, u the bit-exact twin's, no value saturated) and the loop does not diverge"
    )


def add_verify(commands: argparse._SubParsersAction) -> None:
    parser = model_command(
        commands,
        "verify",
        help="compile the C and check the closed loop against Theorem 2",
        description=(
            "Compile the generated C with cffi, run it in closed loop against the model as plant, "
            "and report max |y - y_d| (Theorem 2) and max |u_C - u_Py| (reference controller on the same history). "
            f"{_tolerance_text()}; a FAIL names the bound, its first and worst sample and the status flags then. "
            "Warns on stderr when the run does not excite the loop."
        ),
        run=run_verify,
    )
    add_real_option(parser)
    add_json_option(parser, "the figures")
    parser.add_argument(
        "--target", choices=TARGET_NAMES, metavar="CORE",
        help=f"processor in the loop: run the controller on an emulated {' | '.join(TARGET_NAMES)} "
        "(needs the extra sdpgen[target] and arm-none-eabi-gcc) and count the instructions of each step",
    )
    parser.add_argument("--target-opt", choices=("Os", "O2"), help="with --target: the cross compiler's optimisation (default: Os)")


def run_verify(arguments: argparse.Namespace, spec: Spec) -> int:
    if arguments.target_opt and not arguments.target:  # an option that would change nothing is a mistake, not a default
        raise UsageError(
            f"--target-opt {arguments.target_opt}: only with --target (the cross compiler's optimisation of the "
            f"processor-in-the-loop run; expected --target {'|'.join(TARGET_NAMES)} as well, got no --target)"
        )
    with Progress(sys.stderr) as progress:  # silent unless stderr is a terminal and the run takes over 2 s
        if arguments.target:
            verification, _ = verify_on_target(with_real(spec, arguments.real), arguments.target,
                                               f"-{arguments.target_opt or 'Os'}", progress=progress)
        else:
            verification, _ = verify(with_real(spec, arguments.real), progress=progress)
    for warning in verification.warnings:  # the run may test little; the exit code stays the verdict's
        print(f"sdpgen: warning: {warning}", file=sys.stderr)
    return report_verdict(verification, report_text, arguments.json, verification.passed)


def add_show(commands: argparse._SubParsersAction) -> None:
    model_command(
        commands, "show", help="print the algebraic solution as equations",
        description="Print the algebraic solution of the pole assignment, like the paper's eqs. (16)-(19).", run=run_show,
    )


def run_show(arguments: argparse.Namespace, spec: Spec) -> int:
    sys.stdout.write(explain(symbolic_model(spec), spec.design.poles))
    point = spec.operating_point
    if point is not None:
        held = "".join(f", {name} = {value!r}" for name, value in point.signals)
        how = "as written" if point.u_given else "the equilibrium input, solved from the model"
        sys.stdout.write(f"\nOperating point ({spec.name}_init starts at rest there): y = {point.y!r}, u = {point.u!r} ({how}){held}\n")
    return EXIT_OK
