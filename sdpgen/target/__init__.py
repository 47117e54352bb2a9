"""Processor in the loop: the generated controller as firmware on an emulated Cortex-M core.

:func:`build_firmware` cross-compiles a controller with a tiny driver into a
linked image (``arm-none-eabi-gcc --specs=nano.specs -Wl,--gc-sections``) for
Cortex-M0+ (soft float), Cortex-M4F (FPv4-SP-D16) or Cortex-M7 (FPv5-D16);
:class:`Emulator` runs it on Unicorn and counts the instructions of every
``NAME_step``, callees included, split into controller, libgcc, libm and libc.
:func:`target_controllers` gives the emulated controller and the same driver
built for the host, both drivable by :func:`sdpgen.sim.closed_loop`;
``sdpgen verify --target`` judges such a run.

Unicorn and pyelftools are the optional extra ``sdpgen[target]``; the cross
compiler comes from the system. :func:`missing_requirements` says what is
missing, and :func:`require_target` turns that into a one-line UsageError.
"""

from .controller import TargetController, missing_requirements, require_target, target_controllers
from .emulator import Emulator, StepCount, count_instructions, mean_per_step, non_v6m
from .firmware import CORES, LIBRARIES, OPTIMIZATIONS, Core, Firmware, build_firmware, flash_size
from .host import HOST_FLAGS, HostLibrary, build_host

__all__ = [
    "CORES", "LIBRARIES", "OPTIMIZATIONS", "HOST_FLAGS", "Core", "Firmware", "Emulator", "StepCount", "HostLibrary",
    "TargetController", "build_firmware", "build_host", "count_instructions", "flash_size", "mean_per_step", "missing_requirements",
    "non_v6m", "require_target", "target_controllers",
]
