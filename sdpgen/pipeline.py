"""The pipeline end to end: spec -> model -> design -> codegen -> build -> simulate.

Each function composes the stages; none reads or writes files except
through :func:`sdpgen.spec.load_spec` and the build stage's own directory.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from .build import compile_controller
from .codegen import GeneratedSources, generate_sources
from .design import Design, design_controller
from .model import build_model
from .simulate import LoopResult, Verification, run_closed_loop, verify_run
from .spec import Spec

__all__ = ["design_spec", "generate", "verify"]


def design_spec(spec: Spec) -> Design:
    """Model and design stages for a validated spec."""
    return design_controller(build_model(spec), spec.design.poles)


def generate(spec: Spec) -> GeneratedSources:
    """The generated C of ``spec``, in memory."""
    return generate_sources(design_spec(spec))


def verify(spec: Spec, workdir: str | Path | None = None) -> tuple[Verification, LoopResult]:
    """Generate, compile and run the controller in closed loop; judge the run.

    Parameters
    ----------
    spec : Spec
        Validated model file (its ``codegen.real`` selects the C type).
    workdir : str or pathlib.Path, optional
        Build directory; a temporary one (removed afterwards) by default.
    """
    sources = generate(spec)
    if workdir is None:
        with tempfile.TemporaryDirectory(prefix="sdpgen-build-") as scratch:
            return _verify_built(spec, sources, Path(scratch))
    return _verify_built(spec, sources, Path(workdir))


def _verify_built(spec: Spec, sources: GeneratedSources, workdir: Path) -> tuple[Verification, LoopResult]:
    controller = compile_controller(sources, workdir)
    state = controller.new_state()
    c_step = controller.step_function()
    result = run_closed_loop(spec, lambda y, r: c_step(state, y, r))
    return verify_run(spec, result), result
