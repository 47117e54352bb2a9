"""The compile stage: generated C built with cffi in its own directory, the Controller classes, and the runner of every external tool."""

from .cffi_build import STRICT_FLAGS, CompiledController, Controller, FixedController, compile_controller, compiler_command
from .tools import QUOTED_LINES, quoted_lines, run_tool

__all__ = [
    "STRICT_FLAGS", "CompiledController", "Controller", "FixedController", "compile_controller", "compiler_command",
    "QUOTED_LINES", "quoted_lines", "run_tool",
]
