"""Q formats: how many fraction bits a range needs, and reals to and from integers.

A value of ``word`` bits with ``f`` fraction bits stands for ``integer * 2**-f``.
"""

from __future__ import annotations

import math

__all__ = ["frac_bits", "to_integer", "to_real", "magnitude"]


def frac_bits(magnitude: float, word: int) -> int:
    """Fraction bits of the ``word``-bit format whose range just exceeds ``magnitude``.

    Parameters
    ----------
    magnitude : float
        The largest |value| to hold (0, inf or NaN: taken as 1).
    word : int
        Bits per value, sign included.

    Returns
    -------
    int
        Between ``-word`` and ``2*word - 2``.
    """
    if magnitude <= 0.0 or not math.isfinite(magnitude):
        magnitude = 1.0
    exponent = math.frexp(magnitude)[1]  # magnitude < 2**exponent
    return max(-word, min(2 * word - 2, word - 1 - exponent))


def to_integer(value: float, frac: int, word: int) -> int:
    """``value * 2**frac`` rounded half away from zero, saturated; NaN -> 0 (what NAME_*_from_real does).

    Parameters
    ----------
    value : float
    frac : int
        Fraction bits of the target format.
    word : int
        Bits per value: the result lies in +-(2**(word-1) - 1).

    Returns
    -------
    int
    """
    limit = (1 << (word - 1)) - 1
    if value != value:
        return 0
    scaled = value * 2.0**frac  # as the C: a power-of-two scale, inf past the double range
    if scaled >= limit:
        return limit
    if scaled <= -limit:
        return -limit
    whole = math.trunc(scaled)
    rest = scaled - whole
    if rest >= 0.5:
        whole += 1
    elif rest <= -0.5:
        whole -= 1
    return int(whole)


def to_real(value: int, frac: int) -> float:
    """The real a ``frac``-fraction-bit integer stands for (exact in double).

    Parameters
    ----------
    value : int
    frac : int

    Returns
    -------
    float
        ``value * 2**-frac``.
    """
    return math.ldexp(float(value), -frac)


def magnitude(low: float, high: float) -> float:
    """The largest |value| of an observed range (0 for a range never seen or not finite).

    Parameters
    ----------
    low, high : float
        The range; a range never seen is (inf, -inf).

    Returns
    -------
    float
    """
    if not (math.isfinite(low) and math.isfinite(high)):
        return 0.0
    return max(abs(low), abs(high))
