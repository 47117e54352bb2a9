"""Integer semantics of the generated C's helpers (NAME_down, _up, _narrow, _divide, _lookup).

The twin evaluates plans with these; the planner uses :func:`_interpolate`
to measure a table's error. Flags are a one-element list the helpers OR
:data:`~sdpgen.contract.SATURATED` into, as the C ORs into ``*status``.
"""

from __future__ import annotations

from ..contract import SATURATED

__all__: list[str] = []


def _down(x: int, bits: int, rounding: str) -> int:
    if rounding == "nearest":
        x += 1 << (bits - 1)
    return x >> bits  # Python's >> is a floor shift, as NAME_down's portable form


def _up(x: int, bits: int, wide_limit: int, flags: list[int]) -> int:
    bound = wide_limit >> bits
    if x > bound:
        flags[0] |= SATURATED
        return wide_limit
    if x < -bound:
        flags[0] |= SATURATED
        return -wide_limit
    return x << bits


def _scale(x: int, shift: int, rounding: str, wide_limit: int, flags: list[int]) -> int:
    if shift > 0:
        return _down(x, shift, rounding)
    if shift < 0:
        return _up(x, -shift, wide_limit, flags)
    return x


def _narrow(x: int, limit: int, flags: list[int]) -> int:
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


def _divide(n: int, d: int, limit: int, rounding: str, flags: list[int]) -> int:
    if d == 0:
        flags[0] |= SATURATED
        return 0 if n == 0 else (limit if n > 0 else -limit)
    q, rest = _c_quotient(n, d)
    if rounding == "nearest" and 2 * abs(rest) >= abs(d):
        q += 1 if (n < 0) == (d < 0) else -1
    return _narrow(q, limit, flags)


def _interpolate(values: tuple[int, ...], start: int, step_bits: int, a: int, rounding: str, flags: list[int]) -> int:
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
    return values[i] + _down((values[i + 1] - values[i]) * rest, step_bits, rounding)
