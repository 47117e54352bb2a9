"""The sim stage: controllers' common interface, plants, the reference controller, closed loops.

``controller`` is the interface every controller offers (the compiled C,
the reference controller, the fixed-point twin), ``profiles`` the signals
a run is driven by and the design response it is judged against,
``plants`` the simulated plants, ``reference`` the independent pure-Python
controller, ``loop`` one closed loop recorded as a :class:`Trace`, and
``batch`` many perturbed closed loops at once.
"""

from .batch import diverged_runs, perturbed_closed_loops
from ..contract import ControllerBase
from .loop import Trace, closed_loop
from .plants import FunctionPlant, ModelPlant, PastValues, Plant, PlantProtocol
from .profiles import (
    as_reference, design_response, diverged_samples, profile_value, reference_signal, run_divergence, sdp_series,
    settling_samples, signal_profiles, spec_tolerance,
)
from .reference import ReferenceController, reference_controller

__all__ = [
    "ControllerBase", "Trace", "closed_loop", "PlantProtocol", "Plant", "ModelPlant", "FunctionPlant", "PastValues",
    "reference_signal", "as_reference", "profile_value", "signal_profiles", "design_response", "sdp_series",
    "ReferenceController", "reference_controller", "perturbed_closed_loops", "diverged_runs",
    "spec_tolerance", "run_divergence", "diverged_samples", "settling_samples",
]
