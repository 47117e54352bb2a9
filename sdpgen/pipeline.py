"""The pipeline end to end: spec -> design -> (fixed point) -> codegen -> compile.

The fixed-point stage's scaling run is driven here through the closed loops
of :mod:`sdpgen.sim`, so that no stage imports one after it.

With ``real = "fixed"`` a fixed-point stage sits between design and codegen
(:mod:`sdpgen.fixedpoint`: integer program, scaling run, plans). Each function
composes the stages; none reads or writes files except through
:func:`sdpgen.spec.load_spec` and the build stage's own directory.
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
from pathlib import Path
from typing import Any, Sequence

from .codegen import GeneratedSources, generate_fixed_sources, generate_floating_sources
from .compile import Controller, FixedController, compile_controller
from .design import Design, design_controller, symbolic_model
from .fixedpoint import FixedProgram, FixedTwin, lower_design, plan_program, scaling_run
from .sim import Plant, closed_loop, diverged_runs, perturbed_closed_loops
from .spec import Spec, with_real

__all__ = ["design_spec", "fixed_spec", "fixed_twin", "generate", "build", "build_directory"]

_session_directory: Path | None = None


def build_directory(workdir: str | Path | None = None) -> Path:
    """``workdir``, or without one the process's temporary build directory (made once, removed at exit)."""
    global _session_directory
    if workdir is not None:
        return Path(workdir)
    if _session_directory is None:
        _session_directory = Path(tempfile.mkdtemp(prefix="sdpgen-build-"))
        atexit.register(shutil.rmtree, _session_directory, True)
    return _session_directory


def design_spec(spec: Spec) -> Design:
    """Model and design stages for a validated spec."""
    return design_controller(symbolic_model(spec), spec.design.poles)


def fixed_spec(spec: Spec, runs: Sequence[tuple[Any, Any]] = ()) -> FixedProgram:
    """Model, design and fixed-point stages (``real = "fixed"``): the integer program.

    ``runs`` are extra (plant, reference) closed loops the Q formats must also
    cover, besides the model file's verification run (e.g. Monte Carlo plants).
    """
    lowered = lower_design(design_spec(spec))
    return plan_program(spec, lowered, _scaled(spec, lowered, runs))


def _scaled(spec: Spec, lowered: Any, runs: Sequence[tuple[Any, Any]]) -> Any:
    """The scaling run driven through every closed loop its Q formats must cover: the model
    file's verification run, then ``runs``, then ``[codegen.fixed]``'s Monte Carlo plants
    (a perturbed run that diverged, or met a non-finite value, is left out)."""
    run = scaling_run(spec, lowered)
    closed_loop(run, Plant.from_model(spec))
    for plant, reference in runs:
        closed_loop(run, plant, reference)
    options = spec.codegen.fixed
    if options.montecarlo_runs:
        perturbed = [scaling_run(spec, lowered, strict=False) for _ in range(options.montecarlo_runs)]
        y, _ = perturbed_closed_loops(spec, perturbed, options.montecarlo_spread, options.montecarlo_noise, options.montecarlo_seed)
        for other, diverged in zip(perturbed, diverged_runs(spec, y)):
            if not (diverged or other.failed):
                run.absorb(other)
    return run


def fixed_twin(controller: FixedController) -> FixedTwin:
    """The bit-exact Python twin of a compiled fixed-point controller (in ``NAME_init``'s state).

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
    return FixedTwin(controller.spec, controller.program)


def generate(spec: Spec) -> GeneratedSources:
    """The generated C of ``spec``, in memory."""
    if spec.codegen.real == "fixed":
        return generate_fixed_sources(fixed_spec(spec))
    return generate_floating_sources(design_spec(spec))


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
    directory = build_directory(workdir)
    if spec.codegen.real == "fixed":
        program = fixed_spec(spec, scaling_runs)
        return FixedController(spec, compile_controller(generate_fixed_sources(program), directory), program)
    return Controller(spec, compile_controller(generate(spec), directory))
