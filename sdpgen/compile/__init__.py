"""The compile stage: generated C built with cffi in its own directory, and the Controller classes."""

from .cffi_build import STRICT_FLAGS, CompiledController, Controller, FixedController, compile_controller, compiler_command

__all__ = ["STRICT_FLAGS", "CompiledController", "Controller", "FixedController", "compile_controller", "compiler_command"]
