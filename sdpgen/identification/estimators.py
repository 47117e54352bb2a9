"""The estimators offered by name: ``identify(kind=NAME)`` and ``sdpgen identify --kind NAME``.

Each entry is an :class:`~sdpgen.identification.fit.Estimator` (a log and a
structure in, an :class:`~sdpgen.identification.fit.SdpEstimate` out) and the
one line the command line's help says about it. Adding an estimator is one
module and one entry here; the command line's choices, its help and the
error for an unknown name read this table.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping

from ..errors import UsageError
from .backfitting import INTEGRATED_RANDOM_WALK, RANDOM_WALK, Backfitting
from .fit import Estimator
from .least_squares import LeastSquaresTables

__all__ = ["Registered", "ESTIMATORS", "DEFAULT_ESTIMATOR", "estimator", "estimators_help"]


@dataclass(frozen=True)
class Registered:
    """One estimator of the registry."""

    estimate: Estimator  # the SDPs of a structure from a log
    summary: str  # what it is, in a few words (the command line's help)


ESTIMATORS: Mapping[str, Registered] = MappingProxyType({
    "RW": Registered(Backfitting(order=RANDOM_WALK), "random walk"),
    "IRW": Registered(Backfitting(order=INTEGRATED_RANDOM_WALK), "integrated random walk"),
    "LS": Registered(LeastSquaresTables(), "least squares on tables with fixed breakpoints"),
})
DEFAULT_ESTIMATOR = "RW"


def estimator(name: str) -> Estimator:
    """The registered estimator called ``name``; a ``UsageError`` naming the choices for any other."""
    entry = ESTIMATORS.get(name) if isinstance(name, str) else None
    if entry is None:
        raise UsageError(f"kind: expected one of {', '.join(ESTIMATORS)}, got {str(name)[:20]!r}")
    return entry.estimate


def estimators_help() -> str:
    """``the SDPs' estimator: RW random walk (default), ...``: the choices as the command line's help lists them."""
    parts = [f"{name} {entry.summary}" + (" (default)" if name == DEFAULT_ESTIMATOR else "") for name, entry in ESTIMATORS.items()]
    return "the SDPs' estimator: " + (", ".join(parts[:-1]) + " or " + parts[-1] if len(parts) > 1 else parts[0])
