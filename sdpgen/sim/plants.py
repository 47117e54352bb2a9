"""Plants: the model file's SDP model simulated, or any Python function of the past."""

from __future__ import annotations

from typing import Any, Callable, Protocol

import numpy as np

from ..expr import compile_numeric
from ..spec import Spec
from .profiles import profile_value, signal_profiles

__all__ = ["PlantProtocol", "PastValues", "Plant", "ModelPlant", "FunctionPlant"]


class _History:
    """Signal values by absolute sample index; before the start the values at rest (zero history: 0)."""

    def __init__(self, before: dict[str, float] | None = None) -> None:
        self.values: dict[str, list[float]] = {"y": [], "u": []}
        self.before = before or {}

    def at(self, name: str, index: int) -> float:
        if index < 0:
            return self.before.get(name, 0.0)
        return self.values[name][index]


class PlantProtocol(Protocol):
    """What :func:`closed_loop` needs of a plant; called reset, then measure/apply each sample."""

    def reset(self) -> None: ...

    def measure(self, k: int) -> float: ...

    def apply(self, k: int, u: float) -> None: ...


class PastValues:
    """Past samples of one signal, most recent first: ``past[j]`` is x_{k-1-j}.

    Indexing before the start of the run gives ``before``: 0.0 (zero history)
    or the value at rest at an operating point. ``len`` is the number of
    samples recorded so far. Slices give numpy arrays.
    """

    def __init__(self, values: list[float], before: float = 0.0):
        self._values = values
        self._before = before

    def __len__(self) -> int:
        return len(self._values)

    def __getitem__(self, index: int | slice) -> Any:
        if isinstance(index, slice):
            stop = len(self._values) if index.stop is None else index.stop
            return np.array([self[j] for j in range(index.start or 0, stop, index.step or 1)])
        if index < 0:
            raise IndexError(f"past values are indexed 0 (most recent) upwards, got {index}")
        position = len(self._values) - 1 - index
        return self._values[position] if position >= 0 else self._before

    def __repr__(self) -> str:
        return f"PastValues({list(reversed(self._values))!r})"


class Plant:
    """Ready-made plants for :func:`closed_loop`.

    Any object with ``reset()``, ``measure(k) -> y_k`` and ``apply(k, u_k)``
    is a plant; these are two common ones.
    """

    def reset(self) -> None:
        """Zero history."""
        raise NotImplementedError

    def measure(self, k: int) -> float:
        """y_k (called once per sample, before :meth:`apply`)."""
        raise NotImplementedError

    def apply(self, k: int, u: float) -> None:
        """Record u_k as applied."""
        raise NotImplementedError

    @staticmethod
    def from_model(model: Spec, signals: dict[str, Any] | None = None) -> "ModelPlant":
        """The model file's plant: its ``[plant]`` section if it has one, else its SDP model
        (zero mismatch), its output clamped to that section's ``y_min``/``y_max`` (the
        plant's saturation) when given. Measured signals follow ``signals`` (name -> [sample, value]
        pairs or array), by default the file's ``[simulation] signals``. It starts at rest
        at the ``[operating_point]`` when the file has one (y, u and the signals before
        sample 0 at their values there), else from zero history."""
        return ModelPlant(model, signals)

    @staticmethod
    def from_function(
        function: Callable[[int, PastValues, PastValues], float], *, y0: float = 0.0, u0: float = 0.0,
    ) -> "FunctionPlant":
        """A plant from ``f(k, y_past, u_past) -> y_k``.

        ``y_past[j]`` is y_{k-1-j} and ``u_past[j]`` is u_{k-1-j} (most recent
        first; before the start ``y0`` and ``u0``: 0.0, zero history, unless
        the plant starts at rest at an operating point); see :class:`PastValues`.
        """
        return FunctionPlant(function, y0=y0, u0=u0)


class ModelPlant(Plant):
    """An SDP model as a plant: y_k = -sum a_m{chi_k} y_{k-m} + b{chi_k} u_{k-tau},
    clamped to the section's output limits ``[y_min, y_max]`` when it has them."""

    def __init__(self, spec: Spec, signals: dict[str, Any] | None = None):
        self.spec = spec
        self.section = spec.plant or spec.model
        self._a = [compile_numeric(tree) for tree in self.section.a]
        self._b = compile_numeric(self.section.b)
        self._profiles = signal_profiles(spec, signals)
        self.reset()

    def reset(self) -> None:
        """At rest at the model file's operating point (y0, u0 and the signals' values before sample 0), else zero history."""
        self._history = _History(self.spec.start_values)

    def measure(self, k: int) -> float:
        history = self._history
        if k != len(history.values["y"]):
            raise ValueError(f"measure({k}) out of order: expected sample {len(history.values['y'])}")

        def lookup(name: str, lag: int) -> float:
            if name in ("y", "u"):
                return history.at(name, k - lag)
            return profile_value(self._profiles[name], k - lag) if k - lag >= 0 else history.at(name, k - lag)

        y = -sum(f(lookup) * history.at("y", k - m) for m, f in enumerate(self._a, start=1))
        y += self._b(lookup) * history.at("u", k - self.section.delay)
        y = self.section.clamp(y)  # the section's output limits (y_min, y_max), if any
        history.values["y"].append(y)
        return y

    def apply(self, k: int, u: float) -> None:
        self._history.values["u"].append(float(u))


class FunctionPlant(Plant):
    """A plant given by ``f(k, y_past, u_past) -> y_k``."""

    def __init__(self, function: Callable[[int, PastValues, PastValues], float], *, y0: float = 0.0, u0: float = 0.0):
        self.function = function
        self.before = (float(y0), float(u0))  # y and u before sample 0
        self.reset()

    def reset(self) -> None:
        self._y: list[float] = []
        self._u: list[float] = []

    def measure(self, k: int) -> float:
        y = float(self.function(k, PastValues(self._y, self.before[0]), PastValues(self._u, self.before[1])))
        self._y.append(y)
        return y

    def apply(self, k: int, u: float) -> None:
        self._u.append(float(u))
