"""Analysis on top of the closed loop: plots, Monte Carlo robustness, problem regions, linearisation.

Every run goes through :func:`sdpgen.closed_loop` and the generated C (no
second simulator).
"""

from ..spec import model_file_text
from .montecarlo import MonteCarlo, monte_carlo, perturbable_constants
from .operating_points import Scan, equilibrium_input, linearize, scan
from .plots import figure_format, plot_envelope, plot_response, plot_sdps

__all__ = [
    "plot_response", "plot_sdps", "plot_envelope", "MonteCarlo", "monte_carlo", "Scan", "scan",
    "linearize", "equilibrium_input", "model_file_text", "perturbable_constants", "figure_format",
]
