"""What every node kind's rules object provides, the plans all kinds share, and what the rules read.

:class:`KindRules` is the one interface of a node kind: its double value (the
scaling run), its format, its plan, its interval (the cross-check) and its
integer (the twin), plus the SymPy calls the lowering turns into it. The
planner hands the format rules a :class:`FormatContext` and the plan rules a
:class:`PlanContext`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from ..formats import frac_bits, magnitude
from ..ir import Lowered, Node, NodeKind

if TYPE_CHECKING:
    from ...design import Design
    from ..plans import FixedProgram
    from ..tables import FunctionTable

__all__ = [
    "Interval", "Plan", "LoadPlan", "ConstPlan", "FusedPlan", "KindRules", "FormatContext", "PlanContext",
]

#: A node's range in real units: (low, high).
Interval = tuple[float, float]


# ---------------------------------------------------------------- the plans every kind shares
# A shift s > 0 divides by 2**s (rounded as [codegen.fixed] rounding says);
# s < 0 multiplies by 2**-s. Operands are node indices.


@dataclass(frozen=True)
class Plan:
    """One node's shifts, rounding and saturation, fixed once: the base of every plan type."""


@dataclass(frozen=True)
class LoadPlan(Plan):
    """A stored or input value, read in place (no statement of its own)."""

    ref: tuple  # the storage place, as Node.ref: ("y",), ("sdp", row, index), ("gain", "fbar", i), ...


@dataclass(frozen=True)
class ConstPlan(Plan):
    """A constant, written as a literal where it is used."""

    value: int  # the constant in the node's format


@dataclass(frozen=True)
class FusedPlan(Plan):
    """A product or negation accumulated inside the one sum that uses it (never evaluated alone)."""


# ---------------------------------------------------------------- the rules of one kind


class KindRules(ABC):
    """Every rule of one node kind, in one object: what adding a kind implements.

    The consumers dispatch on ``Node.kind`` through
    :data:`sdpgen.fixedpoint.rules.RULES`: the lowering (:meth:`lower_call`),
    the double scaling run (:meth:`double`), the formats (:meth:`format`), the
    planner (:meth:`plan`), the interval cross-check (:meth:`interval`) and
    the twin (:meth:`twin`). The C of each plan type is the one rule that
    lives elsewhere, in :mod:`sdpgen.codegen.fixed_printer` (codegen sits
    above this stage), keyed by the plan types listed in :attr:`plan_types`.
    """

    kinds: ClassVar[tuple[NodeKind, ...]]  # the kinds these rules serve (min and max share one object)
    plan_types: ClassVar[tuple[type[Plan], ...]]  # what plan() makes: the twin and the C read these
    calls: ClassVar[dict[str, NodeKind]] = {}  # SymPy class names the lowering turns into a kind directly
    commutative: ClassVar[bool] = False  # operands sorted when lowered: a*b and b*a are one node

    def lower_call(self, name: str, operands: tuple[int, ...]) -> Node | None:
        """The node of a call of SymPy class ``name`` on lowered ``operands``; None if not a call of these rules."""
        kind = self.calls.get(name)
        return None if kind is None else Node(kind, operands)

    @abstractmethod
    def double(self, design: Design, node: Node, operands: list[float]) -> float:
        """The node's value in double arithmetic, from its operands' (the scaling run)."""

    @abstractmethod
    def format(self, formats: FormatContext, index: int, node: Node) -> int | None:
        """The node's fraction bits, or None while a format it follows is not known yet."""

    @abstractmethod
    def plan(self, planning: PlanContext, index: int, node: Node) -> Plan:
        """Every shift, rounding and saturation of the node, fixed once for the C and the twin."""

    @abstractmethod
    def interval(self, program: FixedProgram, index: int, node: Node, operands: list[Interval]) -> Interval:
        """The node's interval from its operands' intervals (naive propagation, the cross-check)."""

    @abstractmethod
    def twin(self, program: FixedProgram, plan: Plan, values: dict[int, int], flags: list[int]) -> int:
        """The node's integer from its plan and its operands' integers, bit for bit the C of the same plan.

        ``flags`` is the one-element list the twin ORs SATURATED into.
        """


# ---------------------------------------------------------------- what the rules read


class FormatContext:
    """What the format rules read and fill: the run's ranges, the formats known so far, the tables made.

    The planner resolves the formats in passes (a node whose format follows
    another's waits for it); slots written by nodes (SDP rows, gains, y_d)
    take the writing node's format.
    """

    def __init__(self, lowered: Lowered, options, low: np.ndarray, high: np.ndarray, external: dict[str, int]):
        self.lowered = lowered
        self.options = options  # the model file's [codegen.fixed]
        self.word, self.headroom = options.word, options.headroom
        self.low, self.high = low, high  # per node: the range observed in the scaling run
        self.slot_fracs: dict[str, int] = dict(external)
        self.known: dict[int, int] = {}  # node -> fraction bits
        self.tables: dict[int, FunctionTable] = {}  # node -> its table (function nodes)
        self.writers = {f"sdp{row}": index for row, index in enumerate(lowered.fresh)}
        for kind, outputs in (("fbar", lowered.fbar), ("bg", lowered.bg), ("divisor", (lowered.divisor,))):
            self.writers.update({f"{kind}{position}": index for position, index in enumerate(outputs)})
        if lowered.yd_new is not None:
            self.writers["yd"] = lowered.yd_new

    def magnitude(self, index: int) -> float:
        """The largest |value| node ``index`` took in the run (0 if never evaluated)."""
        return magnitude(self.low[index], self.high[index])

    def observed(self, index: int) -> int:
        """The format covering the node's observed range times the headroom."""
        return frac_bits(self.headroom * self.magnitude(index), self.word)


class PlanContext:
    """What every planning rule reads: the formats, the plans made so far, the fused terms."""

    def __init__(self, fracs: list[int], word: int, fused: dict[int, tuple[int, int, int | None]]):
        self.fracs = fracs  # per node
        self.word = word
        self.fused = fused  # sum operand -> (sign, a, b): accumulated inside its sum (b None for a plain term)
        self.plans: list[Plan] = []  # of the nodes before the one being planned
        self.most = 2 * word - 2  # the largest shift (beyond it a wide value is at most one unit)
        self.limit = (1 << (word - 1)) - 1

    def clamp(self, shift: int) -> int:
        return max(-self.most, min(self.most, shift))

    def bound(self, operand: int) -> float:
        """The largest magnitude ``operand`` can have: its constant, or its format's limit."""
        plan = self.plans[operand]
        if isinstance(plan, ConstPlan):
            return abs(plan.value) * 2.0 ** -self.fracs[operand]
        return self.limit * 2.0 ** -self.fracs[operand]

    def may_overflow(self, index: int, magnitude: float, roundings: int) -> bool:
        # each rounding may add one unit of the result; margin for the float estimate itself
        return magnitude * 2.0 ** self.fracs[index] * (1 + 2.0**-40) + roundings >= self.limit

