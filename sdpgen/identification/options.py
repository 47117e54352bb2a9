"""The options of :func:`~sdpgen.identification.identify.identify`, in one frozen dataclass.

``identify(u, y, n=2, kind="IRW")`` and ``identify(u, y, options=IdentifyOptions(n=2, kind="IRW"))``
are the same call; :class:`IdentifyKeywords` types the keyword form (the same
names, checked against the dataclass by a unit test).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence, TypedDict

from .estimators import DEFAULT_ESTIMATOR
from .structure import Var

__all__ = ["IdentifyOptions", "IdentifyKeywords", "SdpChoice", "PoleChoice"]

SdpChoice = Mapping[str, str | Var | None] | Sequence[str]  # {"a1": "y[k-1]", "b": ("u", 2)} or ["a1=y[k-1]", ...]
PoleChoice = Sequence[complex] | str  # [0.5, 0.5] or "0.5+0.4j,0.5-0.4j,0.7"


@dataclass(frozen=True)
class IdentifyOptions:
    """What ``identify`` is asked for, beside the data (docs/identification.md)."""

    n: int | None = None  # number of a-parameters (None: searched over 1..4)
    delay: int | None = None  # the delay tau (None: searched over 1..6)
    sdp: SdpChoice | None = None  # scheduling variables fixed by the caller (the others are searched)
    name: str = "identified"  # the model's name: the C prefix
    poles: PoleChoice | None = None  # the closed-loop poles (None: the default design rule)
    kind: str = DEFAULT_ESTIMATOR  # the estimator of the SDPs, a name in estimators.ESTIMATORS
    detect_limits: bool = True  # look for an output saturation in y (identify.output_limits)
    y_min: float | None = None  # force the lower output limit (it must not cut the record)
    y_max: float | None = None  # force the upper output limit (it must not cut the record)
    sample_time: float | None = None  # written as the model's sample_time, seconds per sample (None: not written)
    units: Mapping[str, str] | None = None  # written as [units]: signal (y, u or a measured signal) -> unit


class IdentifyKeywords(TypedDict, total=False):
    """The fields of :class:`IdentifyOptions` as keyword arguments of ``identify``."""

    n: int | None
    delay: int | None
    sdp: SdpChoice | None
    name: str
    poles: PoleChoice | None
    kind: str
    detect_limits: bool
    y_min: float | None
    y_max: float | None
    sample_time: float | None
    units: Mapping[str, str] | None
