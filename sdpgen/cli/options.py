"""Parsing of command-line option values that argparse cannot type by itself.

Every malformed value is a one-line :class:`~sdpgen.errors.UsageError`
naming the option (exit code 2).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import UsageError
from ..expr.numbers import NUMBER_FORM, decimal_or_word
from ..expr.parse import SHORT, excerpt

__all__ = ["operating_point", "number", "spread", "grid"]


def operating_point(text: str, option: str) -> dict[str, str]:
    values = {}
    for part in text.split(","):
        key, _, value = part.partition("=")
        if not value:
            raise UsageError(f"{option}: expected name=value pairs separated by commas, got {excerpt(text)}")
        values[key.strip()] = value.strip()
    return values


def number(text: str, option: str) -> float:
    """A finite number in ASCII digits (``float()`` also reads other scripts' digits and underscores)."""
    value = decimal_or_word(text.strip(" \t"))
    if value is None:
        raise UsageError(f"{option}: not a number (expected {NUMBER_FORM}, got {excerpt(text)})")
    if not math.isfinite(value):
        raise UsageError(f"{option}: not finite (got {excerpt(text)})")
    return value


def spread(text: str) -> float:
    value = number(text.rstrip("%"), "--param-spread") / (100.0 if text.endswith("%") else 1.0)
    if not 0.0 <= value < 1.0:
        raise UsageError(f"--param-spread: expected 0 <= spread < 100%, got {text!r}")
    return value


GRID_FORM = "y=START:STOP:COUNT,u=START:STOP:COUNT with finite numbers in ASCII digits and COUNT in 1..1000, e.g. y=-1:2:4,u=-5:1:3"


def grid(text: str | None) -> tuple[list[float], list[float]]:
    """``--grid y=A:B:N,u=C:D:M``: the y and u points; every error shows the whole expected form."""
    if not text:
        return [], []

    def bad(problem: str) -> UsageError:
        return UsageError(f"--grid: {problem} (expected {GRID_FORM}, got {excerpt(text)})")

    values: dict[str, str] = {}
    for part in text.split(","):
        key, _, value = part.partition("=")
        key = key.strip()
        if not value:
            raise bad(f"{excerpt(part.strip(), SHORT)} is not name=START:STOP:COUNT")
        if key not in ("y", "u") or key in values:
            raise bad(f"unknown or repeated axis {excerpt(key, SHORT)}")
        values[key] = value.strip()
    axes = []
    for key in ("y", "u"):
        if key not in values:
            raise bad(f"axis {key} missing")
        parts = values[key].split(":")
        if len(parts) != 3:
            raise bad(f"{key} needs START:STOP:COUNT, got {excerpt(values[key], SHORT)}")
        start, stop = (decimal_or_word(part.strip(" \t")) for part in parts[:2])
        shown = f"{excerpt(parts[0], SHORT)} and {excerpt(parts[1], SHORT)}"
        if start is None or stop is None:
            raise bad(f"{key}: START and STOP must be numbers, got {shown}")
        if not (math.isfinite(start) and math.isfinite(stop)):
            raise bad(f"{key}: START and STOP must be finite, got {shown}")
        count_text = parts[2].strip(" \t")
        if not (count_text.isascii() and count_text.isdigit()):
            raise bad(f"{key}: COUNT must be an integer, got {excerpt(parts[2], SHORT)}")
        count = int(count_text)
        if not 1 <= count <= 1000:
            raise bad(f"{key}: COUNT must be in 1..1000, got {count}")
        with np.errstate(all="ignore"):  # a span beyond the doubles overflows: refused below
            points = np.linspace(start, stop, count)
        if not np.all(np.isfinite(points)):
            raise bad(f"{key} = {values[key]!r} has points that are not finite (a span within the doubles)")
        axes.append(list(points))
    return axes[0], axes[1]
