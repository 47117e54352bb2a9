"""Parsing of command-line option values that argparse cannot type by itself.

Every malformed value is a one-line :class:`~sdpgen.errors.UsageError`
naming the option (exit code 2).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import UsageError

__all__ = ["operating_point", "number", "spread", "grid"]


def operating_point(text: str, option: str) -> dict[str, str]:
    values = {}
    for part in text.split(","):
        key, _, value = part.partition("=")
        if not value:
            raise UsageError(f"{option}: expected name=value pairs separated by commas, got {text!r}")
        values[key.strip()] = value.strip()
    return values


def number(text: str, option: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"{option}: not a number (got {text!r})") from None
    if not math.isfinite(value):
        raise UsageError(f"{option}: not finite (got {text!r})")
    return value


def spread(text: str) -> float:
    value = number(text.rstrip("%"), "--param-spread") / (100.0 if text.endswith("%") else 1.0)
    if not 0.0 <= value < 1.0:
        raise UsageError(f"--param-spread: expected 0 <= spread < 100%, got {text!r}")
    return value


def grid(text: str | None) -> tuple[list[float], list[float]]:
    if not text:
        return [], []
    values = operating_point(text, "--grid")
    axes = []
    for key in ("y", "u"):
        if key not in values:
            raise UsageError(f"--grid: expected y=A:B:N,u=C:D:M, got {text!r}")
        parts = values[key].split(":")
        if len(parts) != 3:
            raise UsageError(f"--grid: {key} needs start:stop:count, got {values[key]!r}")
        start, stop = number(parts[0], "--grid"), number(parts[1], "--grid")
        try:
            count = int(parts[2])
        except ValueError:
            raise UsageError(f"--grid: count must be an integer, got {parts[2]!r}") from None
        if not 1 <= count <= 1000:
            raise UsageError(f"--grid: count must be 1 .. 1000, got {count}")
        with np.errstate(all="ignore"):  # a span beyond the doubles overflows: refused below
            points = np.linspace(start, stop, count)
        if not np.all(np.isfinite(points)):
            raise UsageError(f"--grid: {key} = {values[key]!r} has points that are not finite (expected a span within the doubles)")
        axes.append(list(points))
    return axes[0], axes[1]
