"""The closed loop: a controller against a plant, sample by sample, recorded as a :class:`Trace`."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..design.assignment import characteristic_polynomial
from ..spec import Spec
from ..writer import write_csv
from ..contract import ControllerBase
from .plants import PlantProtocol
from .profiles import as_reference, design_response, profile_value, sdp_series, signal_profiles

__all__ = ["Trace", "closed_loop"]


@dataclass(frozen=True)
class Trace:
    """A closed-loop run; arrays indexed by sample k."""

    model: Spec  # the controller's model file (its spec; the public name the field has always had)
    k: np.ndarray  # 0 .. steps-1
    r: np.ndarray  # command r_k
    y: np.ndarray  # measured output y_k
    u: np.ndarray  # applied input u_k
    y_design: np.ndarray  # D(1)/D(z^-1) r_{k-tau}: what Theorem 2 says y should be
    sdp_names: tuple[str, ...]  # "a1" .. "an", "b"
    sdp_values: np.ndarray  # (steps, n + 1): each SDP at chi_k, from the controller's model
    signals: dict[str, np.ndarray] = field(default_factory=dict)  # measured signals by name
    # the controller's NAME_status flags after each sample's step (contract.FIXED_STATUS_FLAGS);
    # empty for a Trace made without them
    status: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def spec(self) -> Spec:
        """The controller's model file: the same object as :attr:`model`, by the name the package uses."""
        return self.model

    def sdp(self, name: str) -> np.ndarray:
        """The values of one SDP (``"a1"`` .. ``"b"``) over the run."""
        return self.sdp_values[:, self.sdp_names.index(name)]

    def columns(self) -> tuple[list[str], np.ndarray]:
        """Column names and a (steps, columns) array: k, r, y, y_design, u and every SDP."""
        names = ["k", "r", "y", "y_design", "u", *self.signals, *self.sdp_names]
        data = np.column_stack([self.k, self.r, self.y, self.y_design, self.u, *self.signals.values(), self.sdp_values])
        return names, data

    def to_csv(self, path: str | Path) -> Path:
        """Write the trace as CSV: a header row, then one row per sample."""
        names, data = self.columns()
        return write_csv(path, names, data)


def closed_loop(
    controller: ControllerBase,
    plant: PlantProtocol,
    reference: Any = None,
    steps: int | None = None,
    signals: dict[str, Any] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Trace:
    """Run ``controller`` against ``plant`` in closed loop.

    Each sample k: ``y = plant.measure(k)``, ``u = controller.step(y, r_k)``,
    ``plant.apply(k, u)``. Both are reset first (a controller and a
    :meth:`Plant.from_model` plant of a model file with an ``[operating_point]``
    then start at rest there, and ``y_design`` is the design response about
    it: y0 + D(1)/D(z^-1) (r - y0)_{k-tau}). The controller's ``status``
    after each step is recorded too (0 for a controller without one).

    Parameters
    ----------
    controller : Controller or ReferenceController
        Anything with ``step``, ``reset`` and ``model``.
    plant : object
        Anything with ``reset()``, ``measure(k)`` and ``apply(k, u)``; see :class:`Plant`.
    reference : sequence, optional
        The model file's [sample, value] pairs, or an array of r_k. Default:
        the model file's ``[simulation] reference``.
    steps : int, optional
        Number of samples. Default: the model file's ``[simulation] steps``
        (or the length of a reference array).
    signals : dict, optional
        The declared measured signals, name -> [sample, value] pairs or array,
        passed to the controller each sample. Default: the model file's
        ``[simulation] signals``. (A plant made by :meth:`Plant.from_model`
        follows its own profiles, the same by default.)
    progress : callable, optional
        ``progress(done, total)``, called every 64 samples and at the end (often enough for a
        line on a terminal when a step is slow, as on an emulated core; the caller throttles).

    Returns
    -------
    Trace
    """
    spec = controller.spec
    if reference is None:
        reference = spec.simulation.reference
    r = as_reference(reference, steps, spec.simulation.steps)
    count = len(r)
    profiles = signal_profiles(spec, signals)
    measured = {name: np.array([profile_value(profiles[name], k) for k in range(count)]) for name in spec.model.signals}
    columns = [measured[name] for name in spec.model.signals]
    controller.reset()
    plant.reset()
    y = np.zeros(count)
    u = np.zeros(count)
    status = np.zeros(count, dtype=np.int64)
    for k in range(count):
        y[k] = plant.measure(k)
        u[k] = controller.step(y[k], r[k], *(column[k] for column in columns))
        status[k] = int(getattr(controller, "status", 0))
        plant.apply(k, u[k])
        if progress is not None and (k % 64 == 63 or k == count - 1):
            progress(k + 1, count)
    d = characteristic_polynomial(spec.design.poles)
    return Trace(
        model=spec,
        k=np.arange(count),
        r=r,
        y=y,
        u=u,
        y_design=design_response(d, spec.model.delay, r, spec.start[0]),
        sdp_names=tuple(f"a{m}" for m in range(1, spec.model.n + 1)) + ("b",),
        sdp_values=sdp_series(spec, y, u, signals=measured),
        signals=measured,
        status=status,
    )
