"""The pipeline end to end: spec -> model -> design -> codegen -> build -> simulate.

With ``real = "fixed"`` a fixed-point stage sits between design and codegen
(:mod:`sdpgen.fixedpoint`: integer program, scaling run, plans). Each function
composes the stages; none reads or writes files except through
:func:`sdpgen.spec.load_spec` and the build stage's own directory.
"""

from __future__ import annotations

import atexit
import dataclasses
import math
import shutil
import tempfile
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .build import Controller, FixedController, compile_controller
from .codegen import GeneratedSources, generate_sources
from .codegen_fixed import generate_fixed_sources
from .design import Design, design_controller
from .fixedpoint import SATURATED, FixedProgram, FixedTwin, fixed_program, headroom_report, watching_twin
from .model import build_model
from .simulate import Plant, Trace, Verification, closed_loop, reference_controller, verify_trace
from .spec import Spec, with_real

__all__ = ["design_spec", "fixed_spec", "fixed_twin", "generate", "build", "verify"]

_session_directory: Path | None = None


def _session_cache() -> Path:
    """One temporary build directory per process, removed at exit."""
    global _session_directory
    if _session_directory is None:
        _session_directory = Path(tempfile.mkdtemp(prefix="sdpgen-build-"))
        atexit.register(shutil.rmtree, _session_directory, True)
    return _session_directory


def design_spec(spec: Spec) -> Design:
    """Model and design stages for a validated spec."""
    return design_controller(build_model(spec), spec.design.poles)


def fixed_spec(spec: Spec, runs: Sequence[tuple[Any, Any]] = ()) -> FixedProgram:
    """Model, design and fixed-point stages (``real = "fixed"``): the integer program.

    ``runs`` are extra (plant, reference) closed loops the Q formats must also
    cover, besides the model file's verification run (e.g. Monte Carlo plants).
    """
    return fixed_program(spec, design_spec(spec), runs)


def fixed_twin(controller: FixedController) -> FixedTwin:
    """The bit-exact Python twin of a compiled fixed-point controller (zero history).

    Parameters
    ----------
    controller : FixedController
        From :func:`build` of a ``real = "fixed"`` model.

    Returns
    -------
    FixedTwin
        ``step``/``track``/``init_at`` on reals, ``step_integer`` on integers,
        giving the C's integers and status flags exactly.
    """
    if not isinstance(controller, FixedController):
        raise TypeError(f"fixed_twin() needs a FixedController (real = \"fixed\"), got {type(controller).__name__}")
    return FixedTwin(controller.model, controller.program)


def generate(spec: Spec) -> GeneratedSources:
    """The generated C of ``spec``, in memory."""
    if spec.codegen.real == "fixed":
        return generate_fixed_sources(fixed_spec(spec))
    return generate_sources(design_spec(spec))


def build(
    model: Spec, *, real: str | None = None, workdir: str | Path | None = None, scaling_runs: Sequence[tuple[Any, Any]] = (),
) -> Controller | FixedController:
    """Generate the controller's C, compile it with cffi (API mode) and import it.

    Parameters
    ----------
    model : Model
        A validated model file, from :func:`sdpgen.load_model`.
    real : {"double", "float", "fixed"}, optional
        Override the model file's ``[codegen] real``.
    workdir : str or pathlib.Path, optional
        Build directory. Builds are cached by the hash of the generated
        source: a second build of the same model in this process, or in the
        same ``workdir`` from any process, compiles nothing. Default: a
        temporary directory for this process, removed at exit.
    scaling_runs : sequence of (plant, reference), optional
        Fixed point only: more closed loops whose ranges the Q formats must
        cover, besides the model file's verification run.

    Returns
    -------
    Controller, or FixedController for ``real = "fixed"``

    Raises
    ------
    BuildError
        If the C does not compile; the message quotes the compiler command
        and its first error lines.
    """
    spec = with_real(model, real)
    directory = _session_cache() if workdir is None else Path(workdir)
    if spec.codegen.real == "fixed":
        program = fixed_spec(spec, scaling_runs)
        return FixedController(spec, compile_controller(generate_fixed_sources(program), directory), program)
    return Controller(spec, compile_controller(generate(spec), directory))


def verify(spec: Spec, workdir: str | Path | None = None) -> tuple[Verification, Trace]:
    """Build the controller, run it in closed loop against the model as plant, judge the run.

    The reference controller is replayed on the C run's own history.
    """
    controller = build(spec, workdir=workdir)
    trace = closed_loop(controller, Plant.from_model(spec))
    if isinstance(controller, FixedController):
        return _verify_fixed(controller, trace), trace
    u_reference = reference_controller(spec).replay(trace.y, trace.r, trace.u, signals=trace.signals)
    return verify_trace(trace, u_reference), trace


def _verify_fixed(controller: FixedController, trace: Trace) -> Verification:
    """The integer C against its bit-exact Python twin on the C run's own history.

    Both replay the run from zero history; u and the status flags must agree
    exactly (u_bound is 0). The twin also measures each variable's headroom.
    """
    spec = controller.model
    u_c, flags_c = controller.replay(trace.y, trace.r, trace.u, signals=trace.signals, with_status=True)
    twin = watching_twin(spec, controller.program)
    u_twin, flags_twin = twin.replay(trace.y, trace.r, trace.u, signals=trace.signals, with_status=True)
    # the twin, and the C's own replay of its closed loop, must give the same u and flags exactly
    deviation = float(np.max(np.abs(np.concatenate([u_c - u_twin, u_c - trace.u])))) if len(u_c) else 0.0
    mismatch = math.inf if not np.array_equal(flags_c, flags_twin) else deviation
    report = headroom_report(twin)
    verification = verify_trace(trace, u_twin)
    return dataclasses.replace(
        verification,
        max_u_error=mismatch,
        u_bound=0.0,
        min_headroom_bits=report.min_headroom_bits,
        tightest=report.tightest,
        saturated=bool(np.any(flags_c & SATURATED)),
    )
