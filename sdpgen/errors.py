"""The sdpgen exception hierarchy.

Every error sdpgen raises on purpose derives from :class:`SdpgenError`, and
also from the builtin a caller would expect (``ValueError`` for bad input,
``RuntimeError`` for a failed build), so generic handlers still work.
Messages follow one shape: ``FILE: FIELD: what is wrong (expected ..., got ...)``.
"""

from __future__ import annotations

__all__ = ["SdpgenError", "SpecError", "DesignError", "BuildError", "OutputError", "UsageError", "ToolMissingError"]


class SdpgenError(Exception):
    """Base class of every error sdpgen raises on purpose."""


class SpecError(SdpgenError, ValueError):
    """The model file is unreadable, malformed or invalid."""


class DesignError(SdpgenError, ValueError):
    """The model is valid but the pole assignment cannot be carried out."""


class BuildError(SdpgenError, RuntimeError):
    """A C compiler failed; the message quotes the command and its first errors."""


class OutputError(SdpgenError, OSError):
    """Generated files could not be written where the user asked."""


class UsageError(SdpgenError, ValueError):
    """A command-line option is malformed."""


class ToolMissingError(SdpgenError, RuntimeError):
    """An external tool a command needs (e.g. frama-c for ``sdpgen prove``) is not installed."""


def located(source: str, field: str, what: str) -> str:
    """Format a message as ``source: field: what``, leaving out empty parts."""
    return ": ".join(part for part in (source, field, what) if part)
