"""The design stage: the symbolic SDP model and the algebraic pole assignment.

``symbolic`` turns a validated spec into SymPy expressions in lagged
signals, ``assignment`` solves Sigma_k v_k = beta_k by the general
recursion (no matrix inversion) and forms the incremental law, ``explain``
prints the solution for ``sdpgen show``.
"""

from .assignment import (
    DESIGN_NEW,
    DIVISOR,
    R_LAST,
    R_SYMBOL,
    Assignment,
    Design,
    Solution,
    StoredSdp,
    characteristic_polynomial,
    design_controller,
    design_history,
    pole_assignment,
    predicted_output,
    sigma_system,
)
from .explain import explain
from .symbolic import Sdp, SymbolicModel, shift, signal_of, signal_symbol, symbolic_model, table_function, to_sympy

__all__ = [
    "Assignment", "Solution", "StoredSdp", "Design", "characteristic_polynomial", "pole_assignment", "sigma_system",
    "design_controller", "design_history", "predicted_output", "R_SYMBOL", "R_LAST", "DESIGN_NEW", "DIVISOR",
    "Sdp", "SymbolicModel", "signal_symbol", "signal_of", "shift", "table_function", "to_sympy", "symbolic_model",
    "explain",
]
