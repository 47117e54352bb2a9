"""The controller on an emulated Cortex-M core, driven sample by sample like any other controller.

:func:`target_controllers` builds a model's firmware image for one core and
the same driver for the host; both come back as :class:`TargetController`,
which :func:`sdpgen.sim.closed_loop` runs against the Python plant. The
emulated one keeps the instruction count of every step.
"""

from __future__ import annotations

import shutil
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from ..codegen import generate_fixed_sources
from ..contract import ControllerBase
from ..errors import UsageError
from ..fixedpoint import to_integer, to_real
from ..pipeline import build_directory, fixed_spec, generate
from ..spec import Spec
from .firmware import CORES, CROSS_COMPILER, OPTIMIZATIONS, Core, build_firmware

__all__ = ["TargetController", "target_controllers", "missing_requirements", "require_target"]

def missing_requirements() -> list[str]:
    """What the processor-in-the-loop run needs and this installation lacks: the optional extra's
    modules (``unicorn``, ``pyelftools``) and the cross compiler; [] when everything is there."""
    missing = []
    for module, package in (("unicorn", "unicorn"), ("elftools", "pyelftools")):
        try:
            __import__(module)
        except ImportError:
            missing.append(package)
    if shutil.which(CROSS_COMPILER) is None:
        missing.append(CROSS_COMPILER)
    return missing


def require_target(target: str) -> Core:
    """The :class:`Core` called ``target``, or a one-line :class:`UsageError` saying what is missing.

    Raises
    ------
    UsageError
        If ``target`` is not one of :data:`CORES`, or the extra or the cross compiler is missing.
    """
    if target not in CORES:
        raise UsageError(f"--target: unknown core (expected one of {', '.join(CORES)}, got {target!r})")
    missing = missing_requirements()
    if missing:
        raise UsageError(
            f"--target {target}: needs {', '.join(missing)} (expected the optional extra: pip install 'sdpgen[target]' "
            f"for unicorn and pyelftools; apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi for {CROSS_COMPILER})"
        )
    return CORES[target]


class TargetController(ControllerBase):
    """A generated controller running in a PIL driver: on an emulated core, or the host build of it.

    Takes and returns reals like :class:`sdpgen.Controller`; a fixed-point controller's
    values are converted exactly as ``NAME_*_from_real`` and ``NAME_u_to_real`` do.
    :attr:`counts` holds the :class:`~sdpgen.target.emulator.StepCount` of every step
    since the last reset (empty for the host build).
    """

    def __init__(self, model: Spec, backend: Any, program: Any = None, where: str = ""):
        self.spec = model
        self.program = program
        self.backend = backend
        self.where = where  # "cortex-m4f -Os" or "host"
        self.counts: list = []
        self._status_value = 0
        real = model.codegen.real
        self._dtype = {"double": "<f8", "float": "<f4"}.get(real) or ("<i2" if program is not None and program.word == 16 else "<i4")
        self.reset()

    @property
    def firmware(self) -> Any:
        """The linked image (None for the host build)."""
        return getattr(self.backend, "firmware", None)

    def _value(self, slot: str, value: float) -> Any:
        if self.program is None:
            return float(value)
        return to_integer(float(value), self.program.slot_frac(slot), self.program.word)

    def _inputs(self, first: tuple[str, float], second: tuple[str, float], signals: tuple[float, ...], *extra) -> list:
        values = [self._value(*first), self._value(*second)]
        values += [self._value(f"signal{index}", value) for index, value in enumerate(signals)]
        values += [self._value(*item) for item in extra]
        if self.program is None:
            with np.errstate(all="ignore"):  # a float past its range becomes an infinity, as in C
                values = [float(item) for item in np.array(values, dtype=self._dtype)]
        return values

    def reset(self) -> None:
        """``NAME_init``: zero history; forgets the step counts."""
        self.backend.reset()
        self.counts = []
        self._status_value = self.backend.read_status()

    def init_at(self, y0: float, u0: float, *signals: float) -> None:
        """``NAME_init_at``: the state after an infinite run at y = y0, u = u0, r = y0."""
        self._check_signals(signals)
        self.backend.write_inputs(self._inputs(("y", y0), ("u", u0), tuple(signals)))
        self.backend.call("pil_init_at")
        self._status_value = self.backend.read_status()

    def track(self, y: float, r: float, u_applied: float, *signals: float) -> None:
        """``NAME_track``: one sample recording the input actually applied."""
        self._check_signals(signals)
        self.backend.write_inputs(self._inputs(("y", y), ("r", r), tuple(signals), ("u", u_applied)))
        self.backend.call("pil_track")
        self._status_value = self.backend.read_status()

    @property
    def status(self) -> int:
        """``NAME_status`` after the last step."""
        return self._status_value

    def _step(self, y: float, r: float, signals: tuple[float, ...]) -> float:
        u, count = self.backend.step(self._inputs(("y", y), ("r", r), signals))
        if count is not None:
            self.counts.append(count)
        self._status_value = self.backend.read_status()
        return float(u) if self.program is None else to_real(int(u), self.program.slot_frac("u"))

    def _overwrite_input(self, u_applied: float) -> None:
        self.backend.overwrite_input(self._value("u", u_applied))

    def __repr__(self) -> str:
        return f"<sdpgen.target.TargetController {self.spec.name} ({self.spec.codegen.real}) on {self.where}>"


def target_controllers(spec: Spec, target: str, optimization: str = "-Os", workdir: str | Path | None = None,
                       per_instruction: bool = False) -> tuple[TargetController, TargetController]:
    """The model's controller on the emulated ``target`` core and the same driver built for the host.

    Parameters
    ----------
    spec : Spec
        A validated model file (its ``codegen.real`` is the build's).
    target : str
        The core: a name in :data:`~sdpgen.target.CORES` (``--target``).
    optimization : str
        The cross compiler's optimisation, one of :data:`~sdpgen.target.OPTIMIZATIONS` (the host
        build is always ``-O2 -ffp-contract=off``).
    workdir : str or pathlib.Path, optional
        Build directory; default: a temporary one for this process.
    per_instruction : bool
        Count with a hook per instruction (and report the IT-skipped ones) instead of
        per translated block (faster, the same totals); see :class:`Emulator`.

    Returns
    -------
    (TargetController, TargetController)
        The emulated controller (with step counts) and the host one.

    Raises
    ------
    UsageError
        If the target is unknown or its tools are missing (see :func:`require_target`).
    BuildError
        If a compiler fails.
    """
    from .emulator import Emulator
    from .host import build_host

    core = require_target(target)
    if optimization not in OPTIMIZATIONS:
        raise UsageError(f"--target-opt: expected one of {', '.join(item[1:] for item in OPTIMIZATIONS)}, got {optimization!r}")
    fixed = spec.codegen.real == "fixed"
    program = fixed_spec(spec) if fixed else None
    sources = generate_fixed_sources(program) if fixed else generate(spec)
    directory = build_directory(workdir) / f"{spec.name}-{spec.codegen.real}-{target}{optimization}"
    signals = len(spec.model.signals)
    # the cross build and the host build are independent compilers in directories of their own: run them at once
    with ThreadPoolExecutor(max_workers=2) as pool:
        cross = pool.submit(build_firmware, sources.header, sources.source, sources.name, spec.codegen.real, signals, core,
                            optimization, directory / "target")
        native = pool.submit(build_host, sources.header, sources.source, sources.name, spec.codegen.real, signals,
                             directory / "host", program.word if fixed else 32)
        firmware, host = cross.result(), native.result()
    return (
        TargetController(spec, Emulator(firmware, per_instruction), program, f"{target} {optimization}"),
        TargetController(spec, host, program, "host"),
    )
