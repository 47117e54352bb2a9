"""The build stage: compile generated C with cffi (API mode) and import it.

The controller source is first compiled on its own, with strict flags
(``-std=c99 -Wall -Wextra -Wpedantic -Werror``), into an object file; cffi's
wrapper, which need not be pedantic-clean, is then compiled and linked against
that object. Everything happens inside one build directory per source hash,
so a second build of the same source compiles nothing.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import io
import os
import re
import shlex
import shutil
import sys
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

from ..codegen import GeneratedSources
from ..contract import ControllerBase
from ..errors import BuildError
from ..spec import Spec
from .tools import quoted_lines, run_tool

__all__ = ["STRICT_FLAGS", "CompiledController", "Controller", "FixedController", "compile_controller", "compiler_command"]

STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror")

_LOADED: dict[str, ModuleType] = {}
# The file descriptors 1 and 2 are the process's: one capture at a time.
_CAPTURE_LOCK = threading.Lock()
# "file:line[:column]: warning: ..." (gcc, clang) or "file(line): warning ..." (MSVC).
_WARNING = re.compile(r"^(?P<file>.+?)(?::\d+(?::\d+)?:|\(\d+(?:,\d+)?\)\s*:)\s*warning\b", re.IGNORECASE)


@dataclass(frozen=True)
class CompiledController:
    """A generated controller compiled into an importable cffi module."""

    name: str  # model name (C prefix)
    real: str  # "double", "float" or "fixed"
    module: ModuleType  # the cffi extension module (has .ffi and .lib)
    directory: Path  # the build directory

    @property
    def ffi(self) -> Any:
        return self.module.ffi

    @property
    def lib(self) -> Any:
        return self.module.lib


class Controller(ControllerBase):
    """The generated C controller, compiled and ready to drive from Python.

    Made by :func:`sdpgen.build`. Each instance owns one ``NAME_state``; several
    controllers of one model share the compiled code.

    Parameters
    ----------
    model : Spec
        The validated model file (its ``codegen.real`` is the C type used).
    compiled : CompiledController
        The cffi module built from the model's generated C.
    """

    def __init__(self, model: Spec, compiled: CompiledController):
        self.spec = model
        self.compiled = compiled
        self._state = compiled.ffi.new(f"{compiled.name}_state *")
        self._init = getattr(compiled.lib, f"{compiled.name}_init")
        self._init_at = getattr(compiled.lib, f"{compiled.name}_init_at")
        self._c_step = getattr(compiled.lib, f"{compiled.name}_step")
        self._track = getattr(compiled.lib, f"{compiled.name}_track")
        self._status = getattr(compiled.lib, f"{compiled.name}_status")
        self.reset()

    def clone(self) -> "Controller":
        """Another controller of the same compiled model, with its own state (``NAME_init``'s)."""
        return Controller(self.spec, self.compiled)

    @property
    def real(self) -> str:
        """The C real type: "double", "float", or "fixed" for the integer controller."""
        return self.compiled.real

    def reset(self) -> None:
        """``NAME_init``: zero history, or at rest at the model file's ``[operating_point]``."""
        self._init(self._state)

    def init_at(self, y0: float, u0: float, *signals: float) -> None:
        """``NAME_init_at``: the state after an infinite run at y = y0, u = u0, r = y0."""
        self._check_signals(signals)
        self._init_at(self._state, y0, u0, *signals)

    def track(self, y: float, r: float, u_applied: float, *signals: float) -> None:
        """``NAME_track``: one sample recording the input actually applied."""
        self._check_signals(signals)
        self._track(self._state, y, r, *signals, u_applied)

    @property
    def status(self) -> int:
        """``NAME_status``: the flags of the last step."""
        return int(self._status(self._state))

    def _step(self, y: float, r: float, signals: tuple[float, ...]) -> float:
        return float(self._c_step(self._state, y, r, *signals))

    def _overwrite_input(self, u_applied: float) -> None:
        # The newest stored input is the only place u_k enters the state.
        self._state.u[0] = u_applied

    def __repr__(self) -> str:
        return f"<sdpgen.Controller {self.spec.name} ({self.real}) from {self.spec.source}>"


class FixedController(Controller):
    """The generated integer controller (``real = "fixed"``), compiled and ready to drive.

    ``step`` takes and returns reals, converted by the generated
    ``NAME_*_from_real`` and ``NAME_u_to_real``; :meth:`step_integer` calls
    ``NAME_step`` on the integers themselves. ``program`` is the fixed-point
    program both the C and :class:`sdpgen.fixedpoint.FixedTwin` were made from.
    """

    def __init__(self, model: Spec, compiled: CompiledController, program: Any):
        self.program = program
        lib, name = compiled.lib, compiled.name
        self._from_real = {signal: getattr(lib, f"{name}_{signal}_from_real") for signal in ("y", "r", "u") + model.model.signals}
        self._u_to_real = getattr(lib, f"{name}_u_to_real")
        super().__init__(model, compiled)

    def clone(self) -> "FixedController":
        """Another controller of the same compiled model, with its own state (``NAME_init``'s)."""
        return FixedController(self.spec, self.compiled, self.program)

    def _integers(self, signals: tuple[float, ...]) -> list[int]:
        return [self._from_real[name](value) for name, value in zip(self.signals, signals)]

    def init_at(self, y0: float, u0: float, *signals: float) -> None:
        """``NAME_init_at`` at reals converted to their formats."""
        self._check_signals(signals)
        self.init_at_integer(self._from_real["y"](y0), self._from_real["u"](u0), *self._integers(signals))

    def track(self, y: float, r: float, u_applied: float, *signals: float) -> None:
        """``NAME_track`` at reals converted to their formats."""
        self._check_signals(signals)
        self.track_integer(self._from_real["y"](y), self._from_real["r"](r), self._from_real["u"](u_applied), *self._integers(signals))

    def step_integer(self, y: int, r: int, *signals: int) -> int:
        """``NAME_step`` on integers in their Q formats; returns u_k's integer."""
        self._check_signals(signals)
        return int(self._c_step(self._state, y, r, *signals))

    def track_integer(self, y: int, r: int, u_applied: int, *signals: int) -> None:
        """``NAME_track`` on integers in their Q formats."""
        self._check_signals(signals)
        self._track(self._state, y, r, *signals, u_applied)

    def init_at_integer(self, y0: int, u0: int, *signals: int) -> None:
        """``NAME_init_at`` on integers in their Q formats."""
        self._check_signals(signals)
        self._init_at(self._state, y0, u0, *signals)

    def _step(self, y: float, r: float, signals: tuple[float, ...]) -> float:
        u = self._c_step(self._state, self._from_real["y"](y), self._from_real["r"](r), *self._integers(signals))
        return float(self._u_to_real(u))

    def _overwrite_input(self, u_applied: float) -> None:
        self._state.u[0] = self._from_real["u"](u_applied)

    def __repr__(self) -> str:
        return f"<sdpgen.FixedController {self.spec.name} (Q, {self.program.word}-bit) from {self.spec.source}>"


def compiler_command() -> list[str]:
    """The C compiler to use: ``$CC`` (split like a shell would) or ``cc``."""
    return shlex.split(os.environ.get("CC", "cc")) or ["cc"]


def compile_controller(sources: GeneratedSources, workdir: str | Path) -> CompiledController:
    """Compile ``sources`` inside ``workdir`` and import the cffi module.

    Parameters
    ----------
    sources : GeneratedSources
        Output of :func:`sdpgen.codegen.generate_floating_sources` or :func:`~sdpgen.codegen.generate_fixed_sources`.
    workdir : str or pathlib.Path
        Directory for build products; a subdirectory per source hash is used,
        and an existing build there is reused without compiling.

    Returns
    -------
    CompiledController

    Raises
    ------
    BuildError
        If the strict compile or cffi's build fails; the message quotes the
        command and the compiler's first error lines.
    """
    digest = hashlib.sha256(
        "\0".join((sources.header, sources.source, sources.cdef, sys.version)).encode()
    ).hexdigest()[:16]
    module_name = f"_sdpgen_{sources.name}_{digest}"
    real = "float" if f"typedef float {sources.name}_real;" in sources.cdef else "double"
    if f" {sources.name}_int;" in sources.cdef:
        real = "fixed"
    directory = Path(workdir) / module_name
    if module_name in _LOADED:
        return CompiledController(sources.name, real, _LOADED[module_name], directory)

    existing = sorted(directory.glob(f"{module_name}*.so")) + sorted(directory.glob(f"{module_name}*.pyd"))
    if not existing:
        existing = [_build(sources, module_name, directory)]
    spec = importlib.util.spec_from_file_location(module_name, existing[0])
    if spec is None or spec.loader is None:
        raise BuildError(f"{existing[0]}: cannot import the compiled controller")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    _LOADED[module_name] = module
    return CompiledController(sources.name, real, module, directory)


def _build(sources: GeneratedSources, module_name: str, directory: Path) -> Path:
    # Build in a scratch directory and move it into place, so an interrupted
    # build never leaves a half-made directory that looks finished.
    scratch = directory.with_name(directory.name + f".tmp{os.getpid()}")
    shutil.rmtree(scratch, ignore_errors=True)
    scratch.mkdir(parents=True)
    try:
        (scratch / sources.header_name).write_text(sources.header, encoding="utf-8")
        (scratch / sources.source_name).write_text(sources.source, encoding="utf-8")
        object_name = f"{sources.name}.o"
        run_tool(
            compiler_command() + list(STRICT_FLAGS) + ["-O2", "-fPIC", "-c", sources.source_name, "-o", object_name],
            scratch, tool="the compiler",
        )
        library = _cffi_build(sources, module_name, scratch, scratch / object_name)
        if directory.exists():
            shutil.rmtree(directory)
        scratch.rename(directory)
        return directory / library.name
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


@contextlib.contextmanager
def _captured_output():
    """Everything written to stdout and stderr meanwhile, by Python or by the compiler
    processes setuptools starts (they inherit file descriptors 1 and 2); the text is
    appended to the yielded list on exit. Nothing reaches the terminal."""
    text: list[str] = []
    with _CAPTURE_LOCK, tempfile.TemporaryFile() as sink:
        python_output = io.StringIO()
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
        saved = (os.dup(1), os.dup(2))
        try:
            os.dup2(sink.fileno(), 1)
            os.dup2(sink.fileno(), 2)
            with contextlib.redirect_stdout(python_output), contextlib.redirect_stderr(python_output):
                yield text
        finally:
            for stream in (sys.stdout, sys.stderr):
                stream.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            sink.seek(0)
            text.append(sink.read().decode("utf-8", errors="replace") + python_output.getvalue())


def _generated_file_warnings(output: str, names: tuple[str, ...]) -> str | None:
    """The compiler output from the first warning located in one of the generated files ``names``."""
    lines = output.splitlines()
    for index, line in enumerate(lines):
        match = _WARNING.match(line.strip())
        if match and Path(match.group("file").strip()).name in names:
            return quoted_lines("\n".join(lines[index:]))
    return None


def _cffi_build(sources: GeneratedSources, module_name: str, directory: Path, object_file: Path) -> Path:
    import cffi

    ffi = cffi.FFI()
    try:
        ffi.cdef(sources.cdef)
    except cffi.CDefError as exc:  # a generator bug, but report it as a build failure
        raise BuildError(f"cffi cdef of {sources.name}: {exc}") from None
    ffi.set_source(
        module_name,
        f'#include "{sources.header_name}"\n',
        include_dirs=[str(directory)],
        extra_objects=[str(object_file)],
        libraries=["m"],
    )
    failure = None
    with _captured_output() as captured:
        try:
            library = ffi.compile(tmpdir=str(directory), verbose=False)
        except (cffi.VerificationError, OSError, SystemExit) as exc:  # cffi wraps compiler failures
            failure = exc
    output = captured[0]
    if failure is not None:
        raise BuildError(f"cffi build of {module_name} in {directory}: {quoted_lines(str(failure))}: {quoted_lines(output)}") from None
    # The wrapper compiles the generated header again, after Python.h: a warning there is a defect too.
    warnings = _generated_file_warnings(output, (sources.header_name, sources.source_name))
    if warnings is not None:
        raise BuildError(f"cffi build of {module_name} in {directory}: the compiler warned in the generated code: {warnings}")
    return Path(library)
