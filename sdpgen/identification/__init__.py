"""Identification: from logged plant data to an SDP model file.

In the user's pipeline it comes before the spec (data -> identify -> spec);
in the import layers it sits above sim, since it writes, reads back and
simulates model files. A CSV
log is read (``data``); for a structure (``structure``: n, the delay, each
SDP's scheduling variable) an estimator (the seam: ``fit``; the registry by
name: ``estimators``) estimates each SDP along its sorted scheduling
variable: by default as a random walk or integrated random walk by
backfitting with a Kalman filter and fixed-interval smoother
(``backfitting``), or by plain least squares on fixed-breakpoint tables
(``least_squares``); a structure search picks n, the delay and the
scheduling variables by a stated criterion (``search``), the SDPs become
lookup tables refined by the simulation error (``tables``), and the result
is a complete model file (``model_file``, written by the model file's own
writer; the options: ``options``). ``validate`` judges any model file
against a log by free-run simulation.
"""

from .data import MIN_SAMPLES, Log, log_from_arrays, read_log
from .estimators import ESTIMATORS
from .identify import Identification, identify, identify_log
from .options import IdentifyOptions
from .plots import plot_validation
from .validate import Validation, initial_samples, predict_one_step, simulate_open_loop, validate

__all__ = [
    "Log", "read_log", "log_from_arrays", "MIN_SAMPLES", "Validation", "validate",
    "simulate_open_loop", "predict_one_step", "initial_samples", "plot_validation",
    "Identification", "IdentifyOptions", "identify", "identify_log", "ESTIMATORS",
]
