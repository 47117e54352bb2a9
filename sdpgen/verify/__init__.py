"""Verification: a closed loop through the generated C, judged by Theorem 2 and the reference controller.

A floating-point build is compared with the independent reference
controller replayed on the C run's own history; a fixed-point build with its
bit-exact twin. Either way the output must follow the design transfer
function (13) within the tolerance of :mod:`sdpgen.contract`, and the loop
must not diverge (the rule Monte Carlo uses, whatever the plant). Each
violated bound is reported with its first and worst sample and the status
flags active then; a run that does not excite the loop is warned about. The
report text ``sdpgen verify`` prints is made here too.

:func:`verify_on_target` is the processor-in-the-loop mode (``sdpgen verify
--target``): the same closed loop with the controller running on an emulated
Cortex-M core (:mod:`sdpgen.target`), judged the same way, and also against
the same C built for the host (``gcc -O2 -ffp-contract=off``) in its own
closed loop: fixed point bit for bit, floating point within
:data:`HOST_TOLERANCE` relative; the instructions of every step are counted.
"""

from .judge import excitation_warnings, verify, verify_trace
from .target import HOST_TOLERANCE, target_verification, verify_on_target, verify_target_controllers
from .verdict import Failure, Verification, report_text

__all__ = [
    "Verification", "Failure", "verify", "verify_trace", "verify_on_target", "verify_target_controllers", "target_verification",
    "report_text", "excitation_warnings", "HOST_TOLERANCE",
]
