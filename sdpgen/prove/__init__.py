"""The prove stage: Frama-C's EVA over every entry point of a generated controller.

``prove(spec)`` generates the controller's C (as ``sdpgen generate`` writes
it) into its own build directory, writes a driver for the model's own API
(:mod:`sdpgen.prove.driver`: every entry point, every input of its type, a
loop of 1000 samples, the properties as ACSL assertions), runs
``frama-c -eva -eva-precision 2 -warn-special-float none`` and reads the
alarms and the status of each property back (:mod:`sdpgen.prove.eva`).
A :class:`Proof` is proven when EVA raised no alarm and proved every property.
"""

from .driver import Driver, Property, driver_source, state_values
from .eva import EVA_OPTIONS, Alarm, parse_alarms, parse_statuses, status_of
from .prover import FRAMA_C, STEPS, Proof, PropertyResult, controller_sources, prove, prove_sources

__all__ = [
    "Proof", "PropertyResult", "Alarm", "Driver", "Property", "prove", "prove_sources", "controller_sources", "driver_source",
    "state_values", "parse_alarms", "parse_statuses", "status_of", "EVA_OPTIONS", "FRAMA_C", "STEPS",
]
