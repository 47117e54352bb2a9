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
from typing import Callable, Protocol

import numpy as np

from ..errors import SpecError
from .data import Log
from .structure import Structure, Var, regression

__all__ = ["FitOptions", "SdpCurve", "SdpEstimate", "Estimator", "Guarded", "guarded", "Report", "silent"]

#: How a long identification reports its progress: ``report(stage, done, total)`` (total 0: no count);
#: the command line shows it on a terminal (:mod:`sdpgen.cli.progress`).
Report = Callable[[str, int, int], None]


def silent(stage: str, done: int = 0, total: int = 0) -> None:
    """The :data:`Report` that reports nothing (the default of the Python API)."""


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


@dataclass(frozen=True)
class Guarded:
    """An estimator whose numerical failure on a record is a ``SpecError`` saying what in the record causes it.

    identify's checks before the maths (:mod:`.record`, :mod:`.information`, the search's length rule)
    keep the numerical libraries away from records they cannot fit; this is the seam's last line:
    a ``LinAlgError`` or a non-finite estimate becomes one line naming the structure, the rank of its
    regressors on the record and the library's words, and floating-point warnings stay inside.
    """

    estimate: Estimator  # the estimator guarded

    def __call__(self, log: Log, structure: Structure, options: FitOptions) -> SdpEstimate:
        """The guarded estimator's estimate, or a ``SpecError``."""
        try:
            with np.errstate(all="ignore"):
                result = self.estimate(log, structure, options)
        except np.linalg.LinAlgError as exc:
            raise SpecError(_failure(log, structure, options, f"the estimator's linear algebra failed ({exc})")) from None
        finite = np.all(np.isfinite(result.values)) and all(np.all(np.isfinite(c.value)) for c in result.curves)
        if not finite:
            raise SpecError(_failure(log, structure, options, "the estimate is not finite"))
        return result


def guarded(estimate: Estimator) -> Guarded:
    """``estimate`` behind the seam's guard (:class:`Guarded`)."""
    return estimate if isinstance(estimate, Guarded) else Guarded(estimate)


def _failure(log: Log, structure: Structure, options: FitOptions, what: str) -> str:
    """The message of a numerical failure: the structure, the rank of its regressors, what failed."""
    layout = regression(log, structure, options.start)
    with np.errstate(all="ignore"):
        rank = int(np.linalg.matrix_rank(layout.phi)) if np.all(np.isfinite(layout.phi)) else 0
    names = [f"-y[k-{m + 1}]" for m in range(structure.n)] + [f"u[k-{structure.delay}]"]
    columns = len(names)
    cause = (f"its regressors {', '.join(names)} are linearly dependent on this record (rank {rank} of {columns}: "
             "y is a combination of its own lags and the delayed input, e.g. a copy of a column)") if rank < columns else (
             "the record is too nearly collinear or badly scaled for it")
    return (f"{log.source}: identification of {structure.label()}: {what}: {cause} "
            f"(expected a record on which y, its lags and u are not linearly dependent)")
