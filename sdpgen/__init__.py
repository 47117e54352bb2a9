"""sdpgen: nonlinear SDP/PIP pole assignment compiled to C99 controllers.

The pipeline, one subpackage per stage: (:mod:`~sdpgen.identification`:
logged data ->) :mod:`~sdpgen.expr` (expressions) -> :mod:`~sdpgen.spec`
(model file) -> :mod:`~sdpgen.design` (symbolic model, algebraic pole
assignment) -> :mod:`~sdpgen.fixedpoint` (integer program) ->
:mod:`~sdpgen.codegen` (C text) -> :mod:`~sdpgen.compile` (cffi) ->
:mod:`~sdpgen.sim` (plants, reference controller, closed loops) ->
:mod:`~sdpgen.verify` (Theorem 2); :mod:`~sdpgen.analysis` on top.
:mod:`~sdpgen.contract` is the firmware contract every stage reads, with
``ControllerBase``, the interface every controller offers.

The public API for closed-loop testing in Python::

    model = sdpgen.load_model("models/fan.toml")
    controller = sdpgen.build(model)
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(model))
    sdpgen.testing.assert_follows_design(trace, atol=1e-9)
"""

__version__ = "0.1.0"

from . import linear, testing  # noqa: E402
from .compile import Controller, FixedController  # noqa: E402
from .errors import BuildError, DesignError, OutputError, SdpgenError, SpecError  # noqa: E402
from .fixedpoint import FixedTwin  # noqa: E402
from .identification import Identification, Log, Validation, identify, read_log, simulate_open_loop, validate  # noqa: E402
from .pipeline import build, fixed_twin  # noqa: E402
from .sim import PastValues, Plant, Trace, closed_loop, reference_controller  # noqa: E402
from .spec import Spec as Model  # noqa: E402
from .spec import load_spec as load_model  # noqa: E402

__all__ = [
    "__version__",
    "load_model",
    "Model",
    "build",
    "Controller",
    "FixedController",
    "FixedTwin",
    "fixed_twin",
    "reference_controller",
    "Plant",
    "PastValues",
    "closed_loop",
    "Trace",
    "testing",
    "linear",
    "SdpgenError",
    "SpecError",
    "DesignError",
    "BuildError",
    "OutputError",
    "identify",
    "Identification",
    "read_log",
    "Log",
    "simulate_open_loop",
    "validate",
    "Validation",
]
