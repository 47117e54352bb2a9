"""The twin: the integer controller in Python, bit for bit the generated C, and its headroom report."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from ..contract import RATE_LIMIT, SATURATED, U_LIMIT
from ..errors import DesignError
from .arithmetic import narrow, scale
from .formats import to_integer, to_real
from .ir import Node, NodeKind, slot_of
from .machine import StateMachine
from .plans import FixedProgram
from .rules import RULES, FusedPlan

__all__ = ["FixedTwin", "RangeReport", "watching_twin", "headroom_report", "value_name", "start_integers"]


def start_integers(program: FixedProgram) -> tuple[int, int, tuple[int, ...]]:
    """NAME_init's y0, u0 and signal values as the integers of their Q formats (zeros without an operating point).

    Raises
    ------
    DesignError
        If an operating-point value does not fit its format (explicit ``[codegen.fixed]`` ranges that exclude it).
    """
    model = program.design.model
    y0, u0, values = model.start
    slots = [("y", "y", y0), ("u", "u", u0)] + [(f"signal{i}", name, value) for i, ((name, _), value) in
                                                enumerate(zip(program.design.signal_history, values))]
    integers = []
    for slot, name, value in slots:
        integer = to_integer(value, program.slot_frac(slot), program.word)
        if abs(integer) >= program.limit and value != 0.0:
            reach = math.ldexp(program.limit, -program.slot_frac(slot))
            raise DesignError(
                f"{model.source}: operating_point.{name}: the operating point does not fit {name}'s {program.word}-bit "
                f"fixed-point format (expected |{name}| < {reach:g}, got {value!r}); widen [codegen.fixed] range_{name}"
            )
        integers.append(integer)
    return integers[0], integers[1], tuple(integers[2:])


class FixedTwin(StateMachine):
    """The integer controller in Python, bit for bit the generated C.

    Reads the same :class:`FixedProgram` plans as the C, each through its
    kind's twin rule (:mod:`sdpgen.fixedpoint.rules`). ``step`` and friends
    take and return reals, converted exactly as ``NAME_*_from_real`` and
    ``NAME_u_to_real`` do; ``step_integer`` works on the integers.
    """

    def __init__(self, model, program: FixedProgram):
        self.program = program
        self._flags = [0]
        self._sample = 0  # steps and tracks since the last init
        self._setup(model, program.lowered)

    # conversions ---------------------------------------------------------
    def frac(self, slot: str) -> int:
        """Fraction bits of ``slot`` ("y", "r", "u", "signal0", ...)."""
        return self.program.slot_frac(slot)

    def _input(self, slot: str, value: float) -> int:
        return to_integer(value, self.frac(slot), self.program.word)

    def _clip(self, value: int, what: str) -> int:
        """An input saturated to the word (``what`` names it for the saturation report)."""
        return narrow(int(value), self.program.limit, self._flags)

    # arithmetic ----------------------------------------------------------
    def _evaluate(self, index: int, node: Node, values: dict) -> int:
        plan = self.program.plans[index]
        if isinstance(plan, FusedPlan):
            return 0  # accumulated inside its sum; never read
        return RULES[node.kind].twin(self.program, plan, values, self._flags)

    def _assignable(self, divisor: int) -> bool:
        return abs(divisor) >= self.program.b_min

    def _convert(self, value: int, source: str, target: str) -> int:
        """A stored value re-expressed in another slot's format (settle: y0 as r and as y_d)."""
        shift = self.frac(source) - self.frac(target)
        return narrow(scale(value, shift, self.program.rounding, self.program.wide_limit, self._flags), self.program.limit, self._flags)

    # the C functions -----------------------------------------------------
    def reset(self) -> None:
        y0, u0, signals = start_integers(self.program)
        self.init_at_integer(y0, u0, *signals)

    def init_at_integer(self, y0: int, u0: int, *signals: int) -> None:
        """``NAME_init_at`` on integers."""
        self._flags = [0]
        self._sample = 0
        y0, u0 = self._clip(y0, "y0 (init_at)"), self._clip(u0, "u0 (init_at)")
        signals = tuple(self._clip(value, f"{name} (init_at)") for value, name in zip(signals, self._signal_names()))
        yd0 = self._convert(y0, "y", "yd") if self.lowered.yd_new is not None else 0
        self._settle(y0, u0, signals, self._convert(y0, "y", "r"), yd0, 0)
        self._status = self._flags[0]

    def init_at(self, y0: float, u0: float, *signals: float) -> None:
        self._check_signals(signals)
        self.init_at_integer(self._input("y", y0), self._input("u", u0), *self._signal_inputs(signals))

    def _signal_names(self) -> list[str]:
        return [name for name, _ in self.lowered.design.signal_history]

    def _signal_inputs(self, signals) -> tuple[int, ...]:
        return tuple(self._input(f"signal{i}", value) for i, value in enumerate(signals))

    def step_integer(self, y: int, r: int, *signals: int) -> int:
        """``NAME_step`` on integers: y and r in their formats, u in its format."""
        self._flags = [0]
        program = self.program
        y, r = self._clip(y, "y"), self._clip(r, "r")
        signals = tuple(self._clip(value, name) for value, name in zip(signals, self._signal_names()))
        fresh, yd, gains, status = self._prepare(y, signals)
        u = self._law(y, r, signals, gains)
        if program.du_max is not None:
            if u > self.u[0] + program.du_max:
                u = narrow(self.u[0] + program.du_max, program.limit, self._flags)
                status |= RATE_LIMIT
            if u < self.u[0] - program.du_max:
                u = narrow(self.u[0] - program.du_max, program.limit, self._flags)
                status |= RATE_LIMIT
        if program.u_max is not None and u > program.u_max:
            u = program.u_max
            status |= U_LIMIT
        if program.u_min is not None and u < program.u_min:
            u = program.u_min
            status |= U_LIMIT
        self._commit(fresh, yd, gains, y, r, u, signals)
        self._status = status | self._flags[0]
        self._sample += 1
        return u

    def track_integer(self, y: int, r: int, u_applied: int, *signals: int) -> None:
        """``NAME_track`` on integers."""
        self._flags = [0]
        y, r, u_applied = self._clip(y, "y"), self._clip(r, "r"), self._clip(u_applied, "applied u")
        signals = tuple(self._clip(value, name) for value, name in zip(signals, self._signal_names()))
        fresh, yd, gains, status = self._prepare(y, signals)
        self._commit(fresh, yd, gains, y, r, u_applied, signals)
        self._status = status | self._flags[0]
        self._sample += 1

    def _step(self, y: float, r: float, signals: tuple[float, ...]) -> float:
        u = self.step_integer(self._input("y", y), self._input("r", r), *self._signal_inputs(signals))
        return to_real(u, self.frac("u"))

    def track(self, y: float, r: float, u_applied: float, *signals: float) -> None:
        self._check_signals(signals)
        self.track_integer(self._input("y", y), self._input("r", r), self._input("u", u_applied), *self._signal_inputs(signals))

    def __repr__(self) -> str:
        return f"<sdpgen.FixedTwin {self.model.name} (Q, {self.program.word}-bit) from {self.model.source}>"


@dataclass(frozen=True)
class RangeReport:
    """How close a run came to each format's limit, and the first value that saturated."""

    min_headroom_bits: float  # smallest log2(format limit / largest |integer| seen) over all variables
    tightest: str  # which variable: vN as in the generated C, or a stored signal
    per_node: dict[int, float]  # headroom in bits of every node that was ever non-zero
    saturated_value: str = ""  # the first value that saturated (see value_name; an input: "y", "r", ...), "" if none
    saturated_sample: int | None = None  # its sample: steps and tracks since the last init (0-based), None if none


def value_name(program: FixedProgram, index: int) -> str:
    """A readable name of node ``index``: the SDP, gain or output it computes, else ``intermediate vN (...)``.

    Parameters
    ----------
    program : FixedProgram
    index : int

    Returns
    -------
    str
        e.g. ``"SDP b at chi[k+3]"``, ``"gain fbar[0]"``, ``"u"``, ``"intermediate v17 (atan table)"``.
    """
    lowered = program.lowered
    if index == lowered.u:
        return "u"
    for row, fresh in enumerate(lowered.fresh):
        if index == fresh:
            stored = lowered.design.sdps[row]
            return f"SDP {stored.sdp.label} at chi[k+{stored.shift}]"
    for kind, outputs in (("fbar", lowered.fbar), ("bg", lowered.bg)):
        if index in outputs:
            return f"gain {kind}[{list(outputs).index(index)}]"
    if index == lowered.divisor:
        return "gain divisor b_tau"
    if index == lowered.yd_new:
        return "design response y_d"
    if index == lowered.numerator:
        return f"intermediate v{index} (the law's numerator)"
    table = program.tables[index]
    what = f"{table.function} table" if table is not None else program.nodes[index].kind
    return f"intermediate v{index} ({what})"


class _Watching(FixedTwin):
    """A twin that also records each node's largest |integer| and the first value that saturated."""

    def __init__(self, model, program: FixedProgram):
        self.largest = [0] * len(program.nodes)
        self.first_saturated: tuple[str, int] | None = None  # (value, sample)
        super().__init__(model, program)

    def _watched(self, what: Callable[[], str], compute: Callable[[], int]) -> int:
        before = self._flags[0] & SATURATED
        value = compute()
        if self.first_saturated is None and not before and self._flags[0] & SATURATED:
            self.first_saturated = (what(), self._sample)
        return value

    def _evaluate(self, index: int, node: Node, values: dict) -> int:
        value = self._watched(lambda: value_name(self.program, index), lambda: super(_Watching, self)._evaluate(index, node, values))
        self._loaded(index, value)
        return value

    def _clip(self, value: int, what: str) -> int:
        return self._watched(lambda: what, lambda: super(_Watching, self)._clip(value, what))

    def _convert(self, value: int, source: str, target: str) -> int:
        return self._watched(lambda: f"{target} (y0 converted in init_at)", lambda: super(_Watching, self)._convert(value, source, target))

    def _loaded(self, index: int, value: int) -> None:
        if abs(value) > self.largest[index]:
            self.largest[index] = abs(value)


def watching_twin(model, program: FixedProgram) -> _Watching:
    """A :class:`FixedTwin` that records every node's largest |integer| (for headroom reports).

    Parameters
    ----------
    model : Spec
    program : FixedProgram

    Returns
    -------
    FixedTwin
        Run it like any twin, then pass it to :func:`headroom_report`.
    """
    return _Watching(model, program)


def headroom_report(twin: _Watching) -> RangeReport:
    """Smallest headroom, in bits, between the values a run produced and their formats.

    Parameters
    ----------
    twin : FixedTwin
        From :func:`watching_twin`, after the run.

    Returns
    -------
    RangeReport
        With ``saturated_value`` (a readable name, :func:`value_name`; ``""``
        when nothing saturated) and ``saturated_sample`` (``None`` then) of
        the first saturation the twin saw since it was made.
    """
    program = twin.program
    best = math.inf
    tightest = "none"
    per_node = {}
    for index, node in enumerate(program.nodes):
        if node.kind == NodeKind.CONST or twin.largest[index] == 0:
            continue
        bits = math.log2(program.limit / twin.largest[index])
        per_node[index] = bits
        if bits < best:
            frac = program.fracs[index]
            what = f"stored {slot_of(node.ref)}" if node.kind == NodeKind.LOAD else f"v{index}, {node.kind}"
            best, tightest = bits, f"{what}, Q{program.word - 1 - frac}.{frac}"
    value, sample = twin.first_saturated or ("", None)
    return RangeReport(best, tightest, per_node=per_node, saturated_value=value, saturated_sample=sample)
