"""The fixed-point IR: the node kinds, the nodes, and the lowered design.

:class:`NodeKind` names every elementary operation; :class:`Node` is one
operation on earlier nodes; :class:`Lowered` is the design as a flat,
hash-consed list of nodes (made by :func:`~sdpgen.fixedpoint.lower_design`)
with the outputs each C function computes. What each kind means in every
consumer (double run, formats, plans, intervals, twin) is its rules object
in :mod:`sdpgen.fixedpoint.rules`.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from ..design import Design

__all__ = ["NodeKind", "Node", "Lowered", "slot_of"]


class NodeKind(StrEnum):
    """The kinds of IR node; each has one rules object in :data:`sdpgen.fixedpoint.rules.RULES`."""

    LOAD = "load"  # a stored or input value (Node.ref)
    CONST = "const"  # a constant (Node.value)
    SUM = "sum"
    PRODUCT = "product"  # two operands
    QUOTIENT = "quotient"  # numerator, divisor
    NEGATE = "negate"
    ABS = "abs"
    SIGN = "sign"
    MIN = "min"
    MAX = "max"
    FUNCTION = "function"  # a one-argument function, tabulated (Node.function; Node.value: a power's exponent)
    ATAN2 = "atan2"  # atan2(y, x): operands y, x


@dataclass(frozen=True)
class Node:
    """One elementary operation; operands are indices of earlier nodes.

    A load names a storage place (``ref``); a const holds ``value``; a
    function holds its name (``function``, e.g. "atan", "table0", "power")
    and a constant parameter in ``value`` (the exponent).
    """

    kind: NodeKind
    operands: tuple[int, ...] = ()
    ref: tuple = ()
    value: float = 0.0
    function: str = ""


@dataclass(frozen=True)
class Lowered:
    """The design as IR: nodes and the outputs each C function computes."""

    design: Design
    nodes: tuple[Node, ...]
    fresh: tuple[int, ...]  # per stored SDP row: its value at chi[k+f]
    yd_new: int | None  # design response y_d[k+tau-1] ("design" mode)
    fbar: tuple[int, ...]
    bg: tuple[int, ...]
    divisor: int
    numerator: int  # b_tau u_k by the incremental law (reads the applied gains)
    u: int  # numerator / applied divisor

    @property
    def gains_outputs(self) -> tuple[int, ...]:
        """What NAME_gains computes: the fresh SDP rows, the gains, and y_d in "design" mode."""
        return self.fresh + self.fbar + self.bg + (self.divisor,) + (() if self.yd_new is None else (self.yd_new,))

    @property
    def gains_order(self) -> list[int]:
        """The nodes NAME_gains evaluates, in order (the C and the twin alike)."""
        return _reachable(self.nodes, list(self.gains_outputs))

    @property
    def law_order(self) -> list[int]:
        """The nodes of the incremental law in NAME_step, in order, ending with u."""
        return _reachable(self.nodes, [self.u])


def slot_of(ref: tuple) -> str:
    """The storage class of a load's place: all places of one slot share a Q format.

    Parameters
    ----------
    ref : tuple
        A load's ``Node.ref``: ``("y",)``, ``("sdp", row, index)``, ``("gain", "fbar", i)``, ...

    Returns
    -------
    str
        ``"y"``, ``"u"``, ``"r"``, ``"signal0"``, ``"sdp1"``, ``"yd"``, ``"fbar0"``, ``"divisor0"``, ...
    """
    kind = ref[0]
    if kind in ("y", "y_hist"):
        return "y"
    if kind == "u_hist":
        return "u"
    if kind in ("r", "r_last"):
        return "r"
    if kind in ("signal", "sig_hist"):
        return f"signal{ref[1]}"
    if kind == "sdp":
        return f"sdp{ref[1]}"
    if kind == "yd":
        return "yd"
    return f"{ref[1]}{ref[2]}"  # gain / previous: fbar0, bg1, divisor0


def _reachable(nodes: tuple[Node, ...], outputs: list[int]) -> list[int]:
    """Indices of the nodes ``outputs`` need, in evaluation order."""
    needed: set[int] = set()
    stack = list(outputs)
    while stack:
        index = stack.pop()
        if index in needed:
            continue
        needed.add(index)
        stack.extend(nodes[index].operands)
    return sorted(needed)
