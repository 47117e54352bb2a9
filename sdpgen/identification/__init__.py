"""Identification: from logged plant data to an SDP model file.

In the user's pipeline it comes before the spec (data -> identify -> spec);
in the import layers it sits above sim, since it writes, reads back and
simulates model files. A CSV
log is read (``data``), each SDP is estimated as a random walk or integrated
random walk along its sorted scheduling variable by backfitting with a
Kalman filter and fixed-interval smoother (``estimate``), a structure search
picks n, the delay and the scheduling variables by a stated criterion
(``search``), the SDPs become lookup tables refined by the simulation error
(``tables``), and the result is a complete model file (``model_text``).
``validate`` judges any model file against a log by free-run simulation.
"""

from .data import MIN_SAMPLES, Log, log_from_arrays, read_log
from .identify import Identification, identify, identify_log
from .plots import plot_validation
from .validate import Validation, initial_samples, predict_one_step, simulate_open_loop, validate

__all__ = [
    "Log", "read_log", "log_from_arrays", "MIN_SAMPLES", "Validation", "validate",
    "simulate_open_loop", "predict_one_step", "initial_samples", "plot_validation",
    "Identification", "identify", "identify_log",
]
