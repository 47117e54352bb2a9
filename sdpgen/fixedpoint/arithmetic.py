"""Integer semantics of the generated C's helpers (NAME_down, _up, _narrow, _divide, _lookup).

The twin's rules (:mod:`sdpgen.fixedpoint.rules`) evaluate plans with these;
the planner uses :func:`interpolate` to measure a table's error. Flags are a
one-element list the helpers OR :data:`~sdpgen.contract.SATURATED` into, as
the C ORs into ``*status``.
"""

from __future__ import annotations

from ..contract import SATURATED

__all__ = ["down", "up", "scale", "narrow", "fit", "divide", "interpolate"]


def down(x: int, bits: int, rounding: str) -> int:
    """NAME_down: x / 2**bits, rounded half up ("nearest") or down ("floor")."""
    if rounding == "nearest":
        x += 1 << (bits - 1)
    return x >> bits  # Python's >> is a floor shift, as NAME_down's portable form


def up(x: int, bits: int, wide_limit: int, flags: list[int]) -> int:
    """NAME_up: x * 2**bits, saturated to the intermediate range."""
    bound = wide_limit >> bits
    if x > bound:
        flags[0] |= SATURATED
        return wide_limit
    if x < -bound:
        flags[0] |= SATURATED
        return -wide_limit
    return x << bits


def scale(x: int, shift: int, rounding: str, wide_limit: int, flags: list[int]) -> int:
    """A plan's shift: down for shift > 0, up (saturating) for shift < 0."""
    if shift > 0:
        return down(x, shift, rounding)
    if shift < 0:
        return up(x, -shift, wide_limit, flags)
    return x


def narrow(x: int, limit: int, flags: list[int]) -> int:
    """NAME_narrow: x saturated to the symmetric word range +-limit."""
    if x > limit:
        flags[0] |= SATURATED
        return limit
    if x < -limit:
        flags[0] |= SATURATED
        return -limit
    return x


def _c_quotient(n: int, d: int) -> tuple[int, int]:
    """C99 ``/`` and ``%``: truncation toward zero."""
    q = abs(n) // abs(d)
    if (n < 0) != (d < 0):
        q = -q
    return q, n - q * d


def fit(value: int, checked: bool, word: int, flags: list[int]) -> int:
    """A sum's or product's result: saturated where it may overflow, else proven to fit (the C's plain cast)."""
    limit = (1 << (word - 1)) - 1
    if checked:
        return narrow(value, limit, flags)
    if abs(value) > limit:  # the C would wrap: the plan's proof is wrong
        raise AssertionError(f"unchecked fixed-point result {value} exceeds the {word}-bit range")
    return value


def divide(n: int, d: int, limit: int, rounding: str, flags: list[int]) -> int:
    """NAME_divide: n / d rounded half away from zero ("nearest") or truncated, saturated; d == 0 saturates."""
    if d == 0:
        flags[0] |= SATURATED
        return 0 if n == 0 else (limit if n > 0 else -limit)
    q, rest = _c_quotient(n, d)
    if rounding == "nearest" and 2 * abs(rest) >= abs(d):
        q += 1 if (n < 0) == (d < 0) else -1
    return narrow(q, limit, flags)


def interpolate(values: tuple[int, ...], start: int, step_bits: int, a: int, rounding: str, flags: list[int]) -> int:
    """NAME_lookup: linear interpolation in a table 2**step_bits argument integers apart from ``start``."""
    offset = a - start
    last = len(values) - 1
    if offset < 0:
        flags[0] |= SATURATED
        return values[0]
    i = offset >> step_bits
    if i >= last:
        if offset > (last << step_bits):
            flags[0] |= SATURATED
        return values[last]
    rest = offset - (i << step_bits)
    if step_bits == 0:
        return values[i]
    return values[i] + down((values[i + 1] - values[i]) * rest, step_bits, rounding)
