"""identify's record: its checks before any maths, and its scaling into a moderate range.

The checks (:func:`checked_record`), each a one-line :class:`~sdpgen.errors.SpecError`
naming the column and what in the data is wrong:

- u, y and the measured signals have one length, at least
  MIN_IDENTIFICATION_SAMPLES, and are finite;
- each column's largest magnitude lies in [MIN_MAGNITUDE, MAX_MAGNITUDE] =
  [1e-150, 1e150], so that its squares (sums of squares, the design's
  products, validate's RMSEs) stay normal doubles (a column of zeros has no
  magnitude to judge; y and u of zeros are refused below);
- y varies, and by more than its numeric resolution: its range is at least
  RESOLUTION = 2^20 ulps of its largest magnitude (about 2.3e-10 of it, at least
  six significant digits left for the dynamics); u varies as much (it excites the
  plant), judged relative to its own magnitude, so that an input of 1e-200 and
  2e-200 excites as well as one of 1 and 2.

Scaling (:class:`Scaling`): the identification's maths has absolute
constants (the noise-variance ratios of the random walks, which carry the units
p^2/y^2, their search bounds, the optimisers' tolerances and steps), tuned on records
whose largest magnitude is of order one. A column whose largest magnitude lies
outside [MODERATE_LOW, MODERATE_HIGH] = [1/16, 16] is divided by the power of two
that brings it into [1, 2) -- exact in binary floating point, so the record is
the same record in other units -- the model is identified on the scaled record
and written back in the record's units (each table's breakpoints times its
state's factor, b times factor(y) / factor(u)). Columns inside the range are
fitted as they are, so records of moderate magnitude identify exactly as before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Mapping

import numpy as np
from numpy.typing import ArrayLike

from ..errors import SpecError, located
from .data import Log
from .fit import SdpCurve
from .structure import OutputLimits
from .tables import TableSdp

__all__ = [
    "checked_record", "Scaling", "scaling", "MIN_IDENTIFICATION_SAMPLES", "MIN_MAGNITUDE", "MAX_MAGNITUDE",
    "RESOLUTION", "MODERATE_LOW", "MODERATE_HIGH",
]

MIN_IDENTIFICATION_SAMPLES = 30  # identify's floor, above a log's (data.MIN_SAMPLES): the search needs more (search.search)
MIN_MAGNITUDE = 1e-150
MAX_MAGNITUDE = 1e150
RESOLUTION = 2.0 ** 20 * np.finfo(float).eps  # the smallest range of y (and u) relative to its largest magnitude
MODERATE_LOW = 2.0 ** -4
MODERATE_HIGH = 2.0 ** 4


def _magnitude(values: np.ndarray) -> float:
    return float(np.max(np.abs(values)))


def checked_record(u: ArrayLike, y: ArrayLike, signals: Mapping[str, ArrayLike] | None, source: str) -> Log:
    """The record as a :class:`Log` after identify's rules (module docstring), before any maths."""
    u = np.asarray(u, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if len(u) != len(y):
        raise SpecError(located(source, "samples", f"u and y differ in length (expected equal, got {len(u)} and {len(y)})"))
    if len(y) < MIN_IDENTIFICATION_SAMPLES:
        raise SpecError(located(source, "samples", f"too few samples (expected at least {MIN_IDENTIFICATION_SAMPLES}, got {len(y)})"))
    out = {}
    for name, values in (signals or {}).items():
        values = np.asarray(values, dtype=float).ravel()
        if len(values) != len(y):
            raise SpecError(located(source, name, f"the signal differs in length from y (expected {len(y)}, got {len(values)})"))
        out[name] = values
    columns = (("u", u), ("y", y), *out.items())
    for name, values in columns:
        if not np.all(np.isfinite(values)):
            raise SpecError(located(source, name, f"non-finite samples (expected finite numbers, got NaN or inf at sample {int(np.argmin(np.isfinite(values)))})"))
    for name, values in columns:
        _check_scale(source, name, values)
    _check_variation(source, u, y)
    return Log(source=source, u=u, y=y, signals=out, rows=np.arange(len(y)))


def _check_scale(source: str, name: str, values: np.ndarray) -> None:
    largest = _magnitude(values)
    if largest and not MIN_MAGNITUDE <= largest <= MAX_MAGNITUDE:
        raise SpecError(located(source, name, (
            f"magnitude out of range (expected the largest |{name}| between {MIN_MAGNITUDE:g} and {MAX_MAGNITUDE:g}, "
            f"where its squares stay normal doubles; got {largest:.3g}): rescale the column, e.g. in other units")))


def _check_variation(source: str, u: np.ndarray, y: np.ndarray) -> None:
    """y varies above its resolution (else it carries no information about u); u excites the plant."""
    for name, values in (("u", u), ("y", y)):
        largest, spread = _magnitude(values), float(np.ptp(values))
        if spread > RESOLUTION * largest:
            continue
        first = float(values[0])
        if name == "u":
            got = f"{first!r:.20} in all {len(u)} samples" if spread == 0.0 else f"a range of {spread:.3g} on values up to {largest:.3g}"
            raise SpecError(located(source, "u", f"the input does not excite the plant (expected a varying input, its range "
                                                 f"above {RESOLUTION:.2g} of its largest magnitude; got {got})"))
        if spread == 0.0:
            raise SpecError(located(source, "y", f"constant: it carries no information about u (expected a varying output, "
                                                 f"got {first!r:.20} in all {len(y)} samples)"))
        raise SpecError(located(source, "y", f"varies below its numeric resolution: it carries no information about u (expected "
                                             f"a range above {RESOLUTION:.2g} of its largest magnitude, about "
                                             f"{RESOLUTION / np.finfo(float).eps:.0f} ulps; got a range of {spread:.3g} on values up to {largest:.3g})"))


def _factor(values: np.ndarray) -> float:
    """The power of two a column is divided by: 1 inside the moderate range, else the one that takes it into [1, 2)."""
    largest = _magnitude(values)
    if largest == 0.0 or MODERATE_LOW <= largest <= MODERATE_HIGH:
        return 1.0
    return math.ldexp(1.0, math.frexp(largest)[1] - 1)


@dataclass(frozen=True)
class Scaling:
    """The power of two each column of the record is divided by (1: fitted as it is)."""

    factors: Mapping[str, float]  # "y", "u" and each measured signal -> its factor

    @property
    def identity(self) -> bool:
        """Whether every column is fitted as it is."""
        return all(factor == 1.0 for factor in self.factors.values())

    @property
    def y(self) -> float:
        """The factor of y: RMSEs and output limits in the scaled record, times this, are in y's units."""
        return self.factors["y"]

    def record(self, log: Log) -> Log:
        """The scaled record."""
        if self.identity:
            return log
        f = self.factors
        return Log(source=log.source, u=log.u / f["u"], y=log.y / f["y"],
                   signals={name: values / f[name] for name, values in log.signals.items()}, rows=log.rows)

    def limits(self, limits: OutputLimits) -> OutputLimits:
        """Output limits in the scaled record's units."""
        low, high = limits
        return (None if low is None else low / self.y, None if high is None else high / self.y)

    def _value_factor(self, name: str) -> float:
        """An SDP's factor: a_m is y over y (1), b is y over u."""
        return self.y / self.factors["u"] if name == "b" else 1.0

    def tables(self, sdps: list[TableSdp]) -> list[TableSdp]:
        """The scaled record's tables in the record's units."""
        if self.identity:
            return sdps
        return [TableSdp(sdp.name, sdp.state, None if sdp.x is None else sdp.x * self.factors[sdp.state[0]],
                         sdp.v * self._value_factor(sdp.name)) for sdp in sdps]

    def curves(self, curves: list[SdpCurve]) -> list[SdpCurve]:
        """The scaled record's curves (stage (a)) in the record's units; an NVR carries the units of p^2 / y^2."""
        if self.identity:
            return curves
        out = []
        for curve in curves:
            value_factor = self._value_factor(curve.name)
            x = curve.x if curve.state is None else curve.x * self.factors[curve.state[0]]
            nvr = None if curve.nvr is None else curve.nvr * (value_factor / self.y) ** 2
            out.append(replace(curve, x=x, value=curve.value * value_factor, se=curve.se * value_factor, nvr=nvr))
        return out


def scaling(log: Log) -> Scaling:
    """The :class:`Scaling` of a checked record (module docstring)."""
    factors = {"y": _factor(log.y), "u": _factor(log.u), **{name: _factor(values) for name, values in log.signals.items()}}
    return Scaling(MappingProxyType(factors))
