"""The fixed-point stage: a :class:`~sdpgen.design.Design` becomes an integer program.

``real = "fixed"`` adds one stage between design and codegen::

    design -> lower (IR) -> scale (ranges from a double run) -> plan (shifts) -> C / Python twin

Modules, in import order (each imports only those above it):

* :mod:`.formats` -- :func:`frac_bits`, :func:`to_integer`, :func:`to_real`:
  Q formats and the conversions of ``NAME_*_from_real``;
* :mod:`.ir` -- the IR: :class:`NodeKind` (every elementary operation),
  :class:`Node`, and :class:`~.ir.Lowered` (the design as a flat list of nodes
  with the outputs each C function computes);
* :mod:`.arithmetic` -- the integer semantics of the C helpers (shifts,
  saturation, division, table interpolation);
* :mod:`.tables` -- :class:`FunctionTable`: a one-argument function tabulated
  over its argument's widened range, with its interpolation error;
* :mod:`.rules` -- **one rules object per node kind** (:data:`~.rules.RULES`):
  its lowering, its value in double arithmetic, its format, its plan (one
  frozen dataclass per plan type: ``SumPlan``, ``LookupPlan``, ...), its
  interval and its integer in the twin; every module below dispatches on
  ``Node.kind`` through it;
* :mod:`.lowering` -- :func:`lower_design` turns the design's SymPy
  assignments into hash-consed nodes;
* :mod:`.machine` -- the controller's state machine (gains, hold, law,
  commit) shared by the scaling run and the twin;
* :mod:`.scaling` -- :func:`scaling_run`: a controller that runs the IR in
  double arithmetic and records every node's range while the pipeline drives
  it through closed loops against the model file's plant;
* :mod:`.plans` -- :func:`plan_program` gives each node its Q format (its
  range times the headroom, or an explicit range) and its plan: a
  :class:`FixedProgram`;
* :mod:`.intervals` -- :func:`interval_ranges`, :func:`interval_widening_bits`:
  naive interval propagation, a cross-check of the scaling run;
* :mod:`.twin` -- :class:`FixedTwin`, the integer controller in Python, and
  the headroom and saturation report (:func:`watching_twin`, :func:`headroom_report`).

The C of :mod:`sdpgen.codegen.fixed` (through
:mod:`sdpgen.codegen.fixed_printer`, one C rule per plan type) and the twin
(each kind's twin rule) both read the plans, so they compute the same
integers; that the two independent rules agree is the bit-exactness check.

In the import order this stage follows the design and precedes
:mod:`sdpgen.codegen.fixed`; it simulates nothing itself: the scaling run is
a controller (:class:`~sdpgen.contract.ControllerBase`) that the pipeline
drives through the closed loops of :mod:`sdpgen.sim`.

Arithmetic: a value of ``word`` bits with ``f`` fraction bits stands for
``integer * 2**-f``; results saturate to +-(2**(word-1) - 1) (symmetric, so
negation never overflows) and set ``STATUS_SATURATED``; intermediates use
``2*word`` bits and are bounded by construction.
"""

from ..contract import SATURATED
from .formats import frac_bits, to_integer, to_real
from .intervals import interval_ranges, interval_widening_bits
from .ir import Node, NodeKind
from .lowering import lower_design
from .plans import FixedProgram, plan_program
from .scaling import scaling_run
from .tables import FunctionTable
from .twin import FixedTwin, RangeReport, headroom_report, start_integers, value_name, watching_twin

__all__ = [
    "Node", "NodeKind", "FunctionTable", "FixedProgram", "FixedTwin",
    "lower_design", "scaling_run", "plan_program",
    "to_integer", "to_real", "frac_bits", "interval_ranges", "interval_widening_bits",
    "watching_twin", "headroom_report", "value_name", "RangeReport", "SATURATED",
    "start_integers",
]
