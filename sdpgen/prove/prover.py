"""``prove``: generate a controller's C into a build directory, write its EVA driver, run EVA, read the result."""

from __future__ import annotations

import os
import resource
import shlex
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..codegen import GeneratedSources, Routine, fixed_routine, floating_routine, generate_fixed_sources, render_floating_routine
from ..compile import quoted_lines, run_tool
from ..errors import BuildError, ToolMissingError
from ..pipeline import design_spec, fixed_spec
from ..spec import Spec
from .driver import Driver, driver_source
from .eva import EVA_OPTIONS, Alarm, EvaOutcome, eva_command, parse_alarms, parse_statuses

__all__ = ["Proof", "PropertyResult", "prove", "prove_sources", "controller_sources", "FRAMA_C", "STEPS"]

FRAMA_C = "frama-c"
#: Samples of the driver's loop.
STEPS = 1000
# A run that takes longer than this is a failure of the tool, not a verdict.
_TIMEOUT_SECONDS = 900


@dataclass(frozen=True)
class PropertyResult:
    """One asserted property and the status EVA gave it."""

    name: str
    meaning: str
    status: str  # "valid", "unknown" or "invalid"


@dataclass(frozen=True)
class Proof:
    """What EVA proved about one generated controller."""

    model: str  # the model's name (C prefix)
    real: str  # "double", "float" or "fixed"
    steps: int  # samples of the driver's loop
    alarms: tuple[Alarm, ...]
    properties: tuple[PropertyResult, ...]
    completed: bool  # EVA analysed the whole driver and printed its summary
    seconds: float  # wall time of the EVA run
    cpu_seconds: float  # CPU time (user + system) of the frama-c process
    command: tuple[str, ...] = field(default=())  # the frama-c command (file names relative to its build directory)

    @property
    def proven(self) -> bool:
        """No alarm and every property valid, over a completed analysis."""
        return self.completed and not self.alarms and all(p.status == "valid" for p in self.properties)

    def count(self, status: str) -> int:
        """How many properties have ``status``."""
        return sum(1 for p in self.properties if p.status == status)

    def as_dict(self) -> dict[str, Any]:
        """The figures as plain data (the keys of ``sdpgen prove --json``)."""
        return {
            "model": self.model,
            "real": self.real,
            "proven": self.proven,
            "completed": self.completed,
            "steps": self.steps,
            "alarms": len(self.alarms),
            "alarm_list": [{"file": a.file, "line": a.line, "text": a.text} for a in self.alarms],
            "properties": [{"name": p.name, "meaning": p.meaning, "status": p.status} for p in self.properties],
            "valid": self.count("valid"),
            "unknown": self.count("unknown"),
            "invalid": self.count("invalid"),
            "seconds": round(self.seconds, 3),
            "cpu_seconds": round(self.cpu_seconds, 3),
            "command": " ".join(self.command),
        }


def controller_sources(spec: Spec) -> tuple[Routine, GeneratedSources]:
    """The routine of ``spec``'s controller and the C laid out from it (as ``sdpgen generate`` writes it)."""
    if spec.codegen.real == "fixed":
        program = fixed_spec(spec)
        return fixed_routine(program), generate_fixed_sources(program)
    routine = floating_routine(design_spec(spec))
    return routine, render_floating_routine(routine)


def prove(spec: Spec, *, steps: int = STEPS, workdir: str | Path | None = None) -> Proof:
    """Prove the absence of run-time errors, and the driver's properties, for ``spec``'s controller.

    Parameters
    ----------
    spec : Spec
        A validated model file; its ``[codegen] real`` is the arithmetic proven.
    steps : int
        Samples of the driver's loop (every entry point, every input, each sample).
    workdir : str or pathlib.Path, optional
        Build directory for the C, the driver and EVA's report (kept). Default:
        a temporary directory, removed afterwards.

    Returns
    -------
    Proof

    Raises
    ------
    ToolMissingError
        If frama-c is not installed.
    BuildError
        If frama-c fails (it cannot parse the C, or it does not finish).
    """
    _frama_c()  # before the design: a missing tool is said at once
    routine, sources = controller_sources(spec)
    return prove_sources(routine, sources, spec.codegen.real, steps=steps, workdir=workdir)


def prove_sources(
    routine: Routine, sources: GeneratedSources, real: str, *, steps: int = STEPS, workdir: str | Path | None = None,
) -> Proof:
    """:func:`prove` on given sources (e.g. edited ones): the driver comes from ``routine``."""
    frama_c = _frama_c()
    driver = driver_source(routine, real, steps)
    if workdir is not None:
        directory = Path(workdir)
        directory.mkdir(parents=True, exist_ok=True)
        return _run(frama_c, directory, routine, sources, driver, real, steps)
    with tempfile.TemporaryDirectory(prefix="sdpgen-prove-") as temporary:
        return _run(frama_c, Path(temporary), routine, sources, driver, real, steps)


def _frama_c() -> str:
    path = shutil.which(FRAMA_C)
    if path is None:
        raise ToolMissingError(f"{FRAMA_C}: not found (expected Frama-C with EVA on PATH: Debian package frama-c-base, or make toolchains)")
    return path


def _run(frama_c: str, directory: Path, routine: Routine, sources: GeneratedSources, driver: Driver, real: str, steps: int) -> Proof:
    (directory / sources.header_name).write_text(sources.header, encoding="utf-8")
    (directory / sources.source_name).write_text(sources.source, encoding="utf-8")
    driver_name = f"{routine.name}_eva_driver.c"
    (directory / driver_name).write_text(driver.source, encoding="utf-8")
    report = directory / f"{routine.name}_eva_report.csv"
    report.unlink(missing_ok=True)
    command = eva_command(frama_c, driver_name, sources.source_name, report.name)
    started, children = time.perf_counter(), _children_cpu()
    # frama-c resolves relative file names against $PWD, not the working directory
    environment = {**os.environ, "PWD": str(directory.resolve())}
    completed = run_tool(command, directory, tool=FRAMA_C, env=environment, timeout=_TIMEOUT_SECONDS, check=False)
    seconds, cpu_seconds = time.perf_counter() - started, _children_cpu() - children
    log = completed.stdout + completed.stderr
    if completed.returncode != 0 or not report.exists():  # its reason comes last
        raise BuildError(f"{shlex.join(command)}: frama-c failed (exit {completed.returncode}): {quoted_lines(log, last=True)}")
    outcome = _outcome(log, report.read_text(encoding="utf-8"), driver_name)
    results = tuple(PropertyResult(p.name, p.meaning, outcome.statuses.get(p.line, "unknown")) for p in driver.properties)
    shown = ("frama-c", *EVA_OPTIONS, driver_name, sources.source_name)
    return Proof(routine.name, real, steps, outcome.alarms, results, outcome.completed, seconds, cpu_seconds, shown)


def _children_cpu() -> float:
    """CPU seconds of this process's finished children (the frama-c run, when it is the only one)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _outcome(log: str, report: str, driver_name: str) -> EvaOutcome:
    alarms, counted = parse_alarms(log)
    # the summary's count and the messages must agree, or the log was not understood
    completed = counted is not None and counted == len(alarms) and "NON TERMINATING" not in log
    return EvaOutcome(alarms, parse_statuses(report, driver_name), completed)
