"""The estimator seam: what an estimator of the SDPs takes and what it returns.

An estimator (:class:`Estimator`) takes a :class:`~sdpgen.identification.data.Log`,
a :class:`~sdpgen.identification.structure.Structure` and :class:`FitOptions`,
and returns an :class:`SdpEstimate`: each SDP at each sample and, for each SDP,
its curve against its sorted scheduling variable with standard errors. What
follows does not depend on the estimator: the structure search ranks the
estimates of many structures, the tables (:mod:`.tables`) reduce each curve
to the fewest breakpoints its band allows and refine them by the simulation
error, and the model file is written. The estimators offered by name are in
:mod:`.estimators`; adding one is one module and one entry there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .data import Log
from .structure import Structure, Var

__all__ = ["FitOptions", "SdpCurve", "SdpEstimate", "Estimator"]


@dataclass(frozen=True)
class FitOptions:
    """What the caller asks of any estimator, beside the log and the structure."""

    start: int | None = None  # the first sample fitted, L (None: the structure's own; the search fits every structure from one L0)
    screening: bool = False  # a quick fit that only ranks structures: an iterative estimator may stop early


@dataclass
class SdpCurve:
    """One SDP against its state: sorted states, estimated values and standard errors.

    A constant SDP has one value (``x`` is ``[0.0]``, ``state`` None).
    """

    name: str  # a1 .. an or b
    state: Var | None  # its scheduling variable, None for a constant
    x: np.ndarray  # the state at each sample, sorted
    value: np.ndarray  # the SDP at each of those samples
    se: np.ndarray  # its standard error there (the band is +-2 se)
    nvr: float | None  # the random walk's noise-variance ratio, None for an estimator without one
    edf: float  # the effective number of parameters the SDP takes


@dataclass
class SdpEstimate:
    """An estimator's result for one structure: the SDP values at each sample and the fit figures."""

    structure: Structure
    values: np.ndarray  # (N - L, n + 1): each SDP at each sample
    curves: list[SdpCurve]  # one per SDP, a1 .. an then b
    residual: np.ndarray  # (N - L,): the one-step prediction error
    edf: float  # the effective number of parameters, over all SDPs
    iterations: int  # passes over the SDPs (1 for a one-shot estimator)

    @property
    def prediction_rmse(self) -> float:
        """The RMS of the one-step prediction error."""
        return float(np.sqrt(np.mean(self.residual ** 2)))


class Estimator(Protocol):
    """Estimates the SDPs of one structure from a log (one-step prediction y_k from the measured past)."""

    def __call__(self, log: Log, structure: Structure, options: FitOptions) -> SdpEstimate:
        """The estimate of ``structure``'s SDPs on ``log`` from sample ``options.start`` on."""
