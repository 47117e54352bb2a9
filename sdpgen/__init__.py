"""sdpgen: nonlinear SDP/PIP pole assignment compiled to C99 controllers.

The pipeline, one module per stage: :mod:`~sdpgen.spec` (model file) ->
:mod:`~sdpgen.model` (SymPy) -> :mod:`~sdpgen.design` (algebraic pole
assignment) -> :mod:`~sdpgen.codegen` (C text) -> :mod:`~sdpgen.build`
(cffi) -> :mod:`~sdpgen.simulate` (closed loop, verification).
"""

__version__ = "0.1.0"

from .errors import BuildError, DesignError, OutputError, SdpgenError, SpecError  # noqa: E402

__all__ = ["__version__", "SdpgenError", "SpecError", "DesignError", "BuildError", "OutputError"]
