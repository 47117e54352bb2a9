"""The PIL driver built for the host, the comparison the target run is judged against.

The same driver and controller C as the firmware image, compiled with
``gcc -O2 -ffp-contract=off`` (no fused multiply-add, as on a core whose
compiler does not contract either) into a shared library that ctypes loads;
it answers the same calls as :class:`~sdpgen.target.emulator.Emulator`.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

from ..compile import compiler_command, run_tool
from .firmware import write_build_sources

__all__ = ["HOST_FLAGS", "HostLibrary", "build_host"]

HOST_FLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared")


class HostLibrary:
    """The host build of the PIL driver, called through ctypes."""

    def __init__(self, library: Path, real: str, inputs: int, word: int = 32):
        self._lib = ctypes.CDLL(str(library))
        integer = ctypes.c_int16 if word == 16 else ctypes.c_int32
        value = {"double": ctypes.c_double, "float": ctypes.c_float, "fixed": integer}[real]
        self._inputs = (value * inputs).in_dll(self._lib, "pil_in")
        self._output = value.in_dll(self._lib, "pil_out")
        self._status = ctypes.c_uint.in_dll(self._lib, "pil_status")

    def write_inputs(self, values) -> None:
        """Store y, r, the signals (and a track's u) into ``pil_in``."""
        for index, value in enumerate(values):
            self._inputs[index] = value

    def call(self, function: str) -> None:
        """Call the driver function ``function``."""
        getattr(self._lib, function)()

    def reset(self) -> None:
        self._lib.pil_init()

    def step(self, values) -> tuple[object, None]:
        """One ``NAME_step`` on ``values``: u, and no instruction count."""
        self.write_inputs(values)
        self._lib.pil_step()
        return self._output.value, None

    def read_status(self) -> int:
        self._lib.pil_read_status()
        return int(self._status.value)

    def overwrite_input(self, value) -> None:
        self.write_inputs([value])
        self._lib.pil_overwrite()


def build_host(header: str, source: str, name: str, real: str, signals: int, workdir: Path, word: int = 32) -> HostLibrary:
    """Compile the driver and the controller for the host in ``workdir`` and load them.

    ``word`` is a fixed-point controller's bits per value (``NAME_int``).

    Raises
    ------
    BuildError
        If the host compiler fails.
    """
    write_build_sources(workdir, name, header, source, real, signals)
    library = workdir / f"pil_host_{name}.so"
    run_tool([*compiler_command(), *HOST_FLAGS, f"{name}.c", "pil_driver.c", "-lm", "-o", library.name], workdir)
    return HostLibrary(library, real, 3 + signals, word)
