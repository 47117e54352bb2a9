"""The controller's state machine, shared by the double scaling run and the integer twin.

One step in :data:`sdpgen.contract.STEP_ORDER`: gains, hold, law, commit;
subclasses supply the arithmetic (node evaluation, input conversion, the
assignability test and the limits).
"""

from __future__ import annotations

from typing import Any

from ..contract import GAINS_HELD, ControllerBase
from .ir import Lowered

__all__ = ["StateMachine"]


class StateMachine(ControllerBase):
    """The controller's state machine, shared by the double scaling run and the integer twin.

    Subclasses supply the arithmetic: node evaluation, input conversion,
    the assignability test and the limits.
    """

    lowered: Lowered

    def _setup(self, model, lowered: Lowered) -> None:
        self.model = model
        self.lowered = lowered
        design = lowered.design
        self._gains_order = lowered.gains_order
        self._law_order = lowered.law_order
        self._tau = design.model.delay
        self.reset()

    # state ------------------------------------------------------------
    def _blank(self, y0, u0, signals, r0, yd0, zero) -> None:
        design = self.lowered.design
        self.y = [y0] * design.y_history
        self.u = [u0] * design.u_history
        self.sig = [[signals[index]] * size for index, (_, size) in enumerate(design.signal_history)]
        self.sdp = [[zero] * self._tau for _ in design.sdps]
        self.yd = [yd0] * design.total_order
        self.r_last = r0
        self.previous = {"fbar": [zero] * design.model.n, "bg": [zero] * (self._tau - 1), "divisor": [zero]}

    def _load(self, ref: tuple, inputs: dict, gains: dict | None) -> Any:
        kind = ref[0]
        if kind in ("y", "r"):
            return inputs[kind]
        if kind == "signal":
            return inputs["signals"][ref[1]]
        if kind == "y_hist":
            return self.y[ref[1]]
        if kind == "u_hist":
            return self.u[ref[1]]
        if kind == "sig_hist":
            return self.sig[ref[1]][ref[2]]
        if kind == "sdp":
            return self.sdp[ref[1]][ref[2]]
        if kind == "yd":
            return self.yd[ref[1]]
        if kind == "r_last":
            return self.r_last
        if kind == "previous":
            return self.previous[ref[1]][ref[2]]
        return gains[ref[1]][ref[2]]  # "gain": this sample's applied gains

    def _run(self, order: list[int], inputs: dict, gains: dict | None) -> dict[int, Any]:
        values: dict[int, Any] = {}
        nodes = self.lowered.nodes
        for index in order:
            node = nodes[index]
            if node.kind == "load":
                values[index] = self._load(node.ref, inputs, gains)
                self._loaded(index, values[index])
            else:
                values[index] = self._evaluate(index, node, values)
        return values

    def _gains(self, y, signals) -> tuple[list, Any, dict]:
        lowered = self.lowered
        values = self._run(self._gains_order, {"y": y, "signals": signals}, None)
        gains = {
            "fbar": [values[i] for i in lowered.fbar],
            "bg": [values[i] for i in lowered.bg],
            "divisor": [values[lowered.divisor]],
        }
        fresh = [values[i] for i in lowered.fresh]
        yd = None if lowered.yd_new is None else values[lowered.yd_new]
        return fresh, yd, gains

    def _prepare(self, y, signals):
        fresh, yd, gains = self._gains(y, signals)
        status = 0
        if not self._assignable(gains["divisor"][0]):
            gains = {key: list(value) for key, value in self.previous.items()}
            status |= GAINS_HELD
        return fresh, yd, gains, status

    def _commit(self, fresh, yd, gains, y, r, u, signals) -> None:
        for row, value in enumerate(fresh):
            self.sdp[row] = [value] + self.sdp[row][:-1]
        self.previous = {key: list(value) for key, value in gains.items()}
        if self.y:
            self.y = [y] + self.y[:-1]
        self.u = [u] + self.u[:-1]
        for index, value in enumerate(signals):
            self.sig[index] = [value] + self.sig[index][:-1]
        if yd is not None:
            self.yd = [yd] + self.yd[:-1]
        self.r_last = r

    def _settle(self, y0, u0, signals, r0, yd0, zero) -> None:
        self._blank(y0, u0, signals, r0, yd0, zero)
        fresh, _, _ = self._gains(y0, signals)
        for row, value in enumerate(fresh):
            self.sdp[row] = [value] * self._tau
        _, _, gains = self._gains(y0, signals)
        self.previous = gains

    def _law(self, y, r, signals, gains):
        values = self._run(self._law_order, {"y": y, "r": r, "signals": signals}, gains)
        return values[self.lowered.u]

    def _loaded(self, index: int, value: Any) -> None:
        """Hook: a load's value (the scaling run records it)."""

    # ControllerBase plumbing ---------------------------------------------
    @property
    def status(self) -> int:
        return self._status

    def _overwrite_input(self, u_applied: float) -> None:
        self.u[0] = self._input("u", u_applied)
