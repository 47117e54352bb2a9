"""Reading TOML tables against their allowed keys, with located one-line errors."""

from __future__ import annotations

import json
import math
import re
from typing import Any, Callable

from ..errors import SpecError, located

__all__ = ["Reader", "describe", "describe_key", "is_bare_key", "is_int", "is_number", "is_finite", "is_expression"]

_BARE = re.compile(r"[A-Za-z0-9_-]+")
_INDEX = re.compile(r"[0-9]+\]")
_SHOWN_KEYS = 12  # allowed keys an "unknown key" message lists, at most


def is_bare_key(key: str) -> bool:
    """A bare TOML key, optionally with indices (``a[0]``, ``ranges[2][1]``): shown unquoted in a field.

    Split at the brackets rather than matched by one pattern that repeats a
    group of repetitions.
    """
    head, *indices = key.split("[")
    return bool(_BARE.fullmatch(head)) and all(_INDEX.fullmatch(index) for index in indices)


def describe_key(key: str) -> str:
    """``repr`` of a key, cut to its first 20 characters (a key may be as long as the file)."""
    return repr(key) if len(key) <= 20 else repr(key[:20]) + "..."


def describe(value: Any) -> str:
    kinds = {bool: "boolean", int: "integer", float: "float", str: "string", list: "array", dict: "table"}
    kind = kinds.get(type(value), type(value).__name__)
    shown = repr(value)
    if len(shown) > 60:
        shown = shown[:57] + "..."
    return f"{kind} {shown}"


class Reader:
    """Checks one TOML table against its allowed keys and reads typed values."""

    def __init__(self, source: str, table: Any, path: str, allowed: tuple[str, ...]):
        self.source = source
        self.path = path
        if not isinstance(table, dict):
            raise self.error("", f"wrong type (expected a table, got {describe(table)})")
        known = frozenset(allowed)  # a table may allow a key per declared signal: a set keeps this linear
        for key in table:
            if key not in known:
                shown = ", ".join(allowed[:_SHOWN_KEYS]) + (", ..." if len(allowed) > _SHOWN_KEYS else "")
                raise self.error(key, f"unknown key (expected one of {shown}, got {describe_key(key)})")
        self.table = table

    def field(self, key: str) -> str:
        # Keys that are not bare TOML keys are shown quoted, so a message stays one line.
        shown = key if is_bare_key(key) else json.dumps(key) if len(key) <= 60 else json.dumps(key[:60]) + "..."
        return f"{self.path}.{shown}" if self.path else shown

    def error(self, key: str, what: str) -> SpecError:
        return SpecError(located(self.source, self.field(key) if key else self.path, what))

    def get(self, key: str, expected: str, check: Callable[[Any], bool], default: Any = ...) -> Any:
        if key not in self.table:
            if default is ...:
                raise self.error(key, f"missing (expected {expected})")
            return default
        value = self.table[key]
        if not check(value):
            raise self.error(key, f"wrong value (expected {expected}, got {describe(value)})")
        return value


def is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def is_finite(value: int | float) -> bool:
    try:
        return math.isfinite(float(value))
    except OverflowError:  # an integer too large for a double
        return False


def is_finite_number(value: Any) -> bool:
    """A number (not a bool) whose value is finite as a double."""
    return is_number(value) and is_finite(value)


def is_expression(value: Any) -> bool:
    return isinstance(value, str) or is_number(value)
