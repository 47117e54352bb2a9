"""The interface every sdpgen controller offers: the generated C and its Python twin."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, Sequence

import numpy as np

from ..contract import FIXED_STATUS_FLAGS
from ..spec import Spec

__all__ = ["ControllerBase"]


class ControllerBase(ABC):
    """Common interface of :class:`sdpgen.Controller` and the reference controller.

    Subclasses implement :meth:`reset`, :meth:`_step` (compute u_k and record
    it as applied) and :meth:`_overwrite_input` (replace the newest recorded
    input by the one actually applied).
    """

    #: The validated model file (the spec) the controller was designed from.
    spec: Spec

    @property
    def model(self) -> Spec:
        """The spec under its public name (``sdpgen.Model``); the same object as :attr:`spec`."""
        return self.spec

    @model.setter
    def model(self, spec: Spec) -> None:
        self.spec = spec

    @property
    def signals(self) -> tuple[str, ...]:
        """Names of the measured signals ``step`` takes after r, in order."""
        return self.spec.model.signals

    @abstractmethod
    def reset(self) -> None:
        """Return to zero history (the state after an infinite run at y = u = r = 0)."""

    @abstractmethod
    def init_at(self, y0: float, u0: float, *signals: float) -> None:
        """Bumpless start: the state after an infinite run at y = y0, u = u0, r = y0
        (and the measured signals held at ``signals``)."""

    @abstractmethod
    def track(self, y: float, r: float, u_applied: float, *signals: float) -> None:
        """One sample in manual mode: record ``u_applied``, the input actually applied
        (the C function takes the signals before ``u_applied``)."""

    @property
    @abstractmethod
    def status(self) -> int:
        """``NAME_STATUS_*`` flags of the last step (U_LIMIT 1, RATE_LIMIT 2, GAINS_HELD 4,
        INPUT_FAULT 8, NUMERIC_FAULT 16; SATURATED 32 in fixed point); not sticky."""

    @property
    def status_names(self) -> tuple[str, ...]:
        """The flags of :attr:`status` by name (``"U_LIMIT"`` ...), in the contract's order
        (:data:`sdpgen.contract.FIXED_STATUS_FLAGS`)."""
        status = self.status
        return tuple(flag.name for flag in FIXED_STATUS_FLAGS if status & flag.value)

    @abstractmethod
    def _step(self, y: float, r: float, signals: tuple[float, ...]) -> float:
        """Compute u_k and record it as the applied input."""

    @abstractmethod
    def _overwrite_input(self, u_applied: float) -> None:
        """Record ``u_applied`` instead of the u_k the last step computed."""

    def _check_signals(self, signals: Sequence[float]) -> None:
        if len(signals) != len(self.signals):
            expected = ", ".join(("y", "r") + self.signals)
            declared = f"signals {', '.join(self.signals)}" if self.signals else "no measured signals declared"
            raise TypeError(
                f"{self.spec.name}.step() takes {expected} ({declared}), got {2 + len(signals)} values"
            )

    def step(self, y: float, r: float, *signals: float) -> float:
        """One sample: ``y`` is y_k just measured, ``r`` is r_k; returns u_k.

        Parameters
        ----------
        y, r : float
            The measured output and the command at sample k.
        *signals : float
            Values of the model's declared measured signals, in order.

        Returns
        -------
        float
            u_k, to be applied before y_{k+1} is measured.

        Raises
        ------
        TypeError
            If the number of signals does not match the model.
        """
        self._check_signals(signals)
        return self._step(float(y), float(r), tuple(float(value) for value in signals))

    def replay(
        self,
        y_seq: Sequence[float],
        r_seq: Sequence[float],
        u_applied_seq: Sequence[float],
        *,
        signals: dict[str, Sequence[float]] | None = None,
        with_status: bool = False,
    ) -> Any:
        """Controller outputs on recorded data, from zero history.

        Each u_k is computed from the recorded history (y_0..y_k, r_k and the
        applied u_0..u_{k-1}), never from the controller's own earlier outputs:
        the incremental law is not stable on its own, so this is the way to
        compare a controller with a recorded run step by step.

        Parameters
        ----------
        y_seq, r_seq, u_applied_seq : sequence of float
            Recorded outputs, commands and applied inputs, all the same length.

        signals : dict, optional
            Recorded values of each declared measured signal, by name.
        with_status : bool
            Also return the status flags of every sample.

        Returns
        -------
        numpy.ndarray, or (numpy.ndarray, numpy.ndarray) with ``with_status``
            u_k as the controller computes it at each sample (and its flags).
        """
        y = np.asarray(y_seq, dtype=float)
        r = np.asarray(r_seq, dtype=float)
        u_applied = np.asarray(u_applied_seq, dtype=float)
        if not (y.shape == r.shape == u_applied.shape and y.ndim == 1):
            raise ValueError(f"replay: y, r and u must be 1-D and of one length, got shapes {y.shape}, {r.shape}, {u_applied.shape}")
        given = signals or {}
        missing = [name for name in self.signals if name not in given]
        if missing or set(given) - set(self.signals):
            raise ValueError(f"replay: signals must be exactly {', '.join(self.signals) or 'none'}, got {', '.join(given) or 'none'}")
        recorded = [np.asarray(given[name], dtype=float) for name in self.signals]
        if any(values.shape != y.shape for values in recorded):
            raise ValueError("replay: every signal must have one value per sample")
        self.reset()
        computed = np.empty(len(y))
        flags = np.zeros(len(y), dtype=np.int64)
        for k in range(len(y)):
            computed[k] = self._step(float(y[k]), float(r[k]), tuple(float(values[k]) for values in recorded))
            flags[k] = self.status
            self._overwrite_input(float(u_applied[k]))
        return (computed, flags) if with_status else computed
