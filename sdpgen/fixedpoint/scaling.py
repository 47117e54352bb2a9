"""The scaling run: the IR in double arithmetic, in closed loop, recording every node's range.

:func:`scaling_run` makes the controller the pipeline drives through the model
file's verification loop (and any extra or Monte Carlo loops); the planner
takes each node's Q format from the range it records times the headroom.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import DesignError
from .ir import Lowered, Node
from .machine import StateMachine
from .rules import RULES

__all__ = ["ScalingRun", "scaling_run"]


class _Recorder:
    """Per-node (min, max) over everything evaluated."""

    def __init__(self, count: int):
        self.low = np.full(count, np.inf)
        self.high = np.full(count, -np.inf)

    def see(self, index: int, value: float) -> None:
        if value < self.low[index]:
            self.low[index] = value
        if value > self.high[index]:
            self.high[index] = value


class ScalingRun(StateMachine):
    """The IR in double arithmetic, recording every node's range (the scaling run).

    After the closed loops, :attr:`low` and :attr:`high` hold each node's
    observed range and :attr:`inputs` each input slot's (y, r, u, signals).
    """

    def __init__(self, model, lowered: Lowered, strict: bool = True):
        self._recorder = _Recorder(len(lowered.nodes))
        self.inputs = {"y": [math.inf, -math.inf], "r": [math.inf, -math.inf], "u": [math.inf, -math.inf]}
        self.strict = strict  # a non-finite value raises; else it marks the run failed
        self.failed = False
        self._setup(model, lowered)

    @property
    def low(self) -> np.ndarray:
        """Per node: the least value observed (inf if never evaluated)."""
        return self._recorder.low

    @property
    def high(self) -> np.ndarray:
        """Per node: the greatest value observed (-inf if never evaluated)."""
        return self._recorder.high

    def absorb(self, other: ScalingRun) -> None:
        """Take in another run's ranges."""
        self._recorder.low = np.minimum(self._recorder.low, other._recorder.low)
        self._recorder.high = np.maximum(self._recorder.high, other._recorder.high)
        for slot, (low, high) in other.inputs.items():
            self._see_input(slot, low)
            self._see_input(slot, high)

    def _see_input(self, slot: str, value: float) -> None:
        low_high = self.inputs.setdefault(slot, [math.inf, -math.inf])
        low_high[0] = min(low_high[0], value)
        low_high[1] = max(low_high[1], value)

    def _input(self, slot: str, value: float) -> float:
        self._see_input(slot, value)
        return value

    def _loaded(self, index: int, value: float) -> None:
        self._recorder.see(index, value)

    def _evaluate(self, index: int, node: Node, values: dict) -> float:
        operands = [values[i] for i in node.operands]
        kind = node.kind
        value = RULES[kind].double(self.lowered.design, node, operands)
        if not math.isfinite(value):
            if not self.strict:
                self.failed = True
                return value
            model = self.lowered.design.model
            raise DesignError(
                f"{model.source}: simulation: the double scaling run of the fixed-point controller is not finite "
                f"(expected finite values to scale from, got {value!r} in a {kind}); give [codegen.fixed] ranges or change the run"
            )
        self._recorder.see(index, value)
        return value

    def _assignable(self, divisor: float) -> bool:
        return abs(divisor) >= self.model.codegen.b_min

    def reset(self) -> None:
        y0, u0, signals = self.lowered.design.model.start
        self.init_at(y0, u0, *signals)

    def init_at(self, y0: float, u0: float, *signals: float) -> None:
        signals = tuple(self._input(f"signal{i}", value) for i, value in enumerate(signals))
        self._settle(self._input("y", y0), self._input("u", u0), signals, y0, y0, 0.0)
        self._status = 0

    def track(self, y: float, r: float, u_applied: float, *signals: float) -> None:
        signals = tuple(self._input(f"signal{i}", value) for i, value in enumerate(signals))
        y, r = self._input("y", y), self._input("r", r)
        fresh, yd, gains, self._status = self._prepare(y, signals)
        self._commit(fresh, yd, gains, y, r, self._input("u", u_applied), signals)

    def _step(self, y: float, r: float, signals: tuple[float, ...]) -> float:
        signals = tuple(self._input(f"signal{i}", value) for i, value in enumerate(signals))
        y, r = self._input("y", y), self._input("r", r)
        fresh, yd, gains, status = self._prepare(y, signals)
        u = self._law(y, r, signals, gains)
        options = self.model.codegen
        if options.du_max is not None:
            u = min(max(u, self.u[0] - options.du_max), self.u[0] + options.du_max)
        if options.u_max is not None:
            u = min(u, options.u_max)
        if options.u_min is not None:
            u = max(u, options.u_min)
        self._commit(fresh, yd, gains, y, r, u, signals)
        self._status = status
        return u


def scaling_run(spec, lowered: Lowered, strict: bool = True) -> ScalingRun:
    """A controller that runs the IR in double arithmetic and records every node's range.

    Drive it through closed loops (the pipeline does: the model file's
    verification run, extra runs, Monte Carlo plants; :meth:`absorb` merges
    another run's ranges), then hand it to :func:`~sdpgen.fixedpoint.plan_program`.
    With ``strict`` a non-finite value raises a DesignError; otherwise the run
    is marked ``failed`` (a perturbed plant that diverged).
    """
    return ScalingRun(spec, lowered, strict)
