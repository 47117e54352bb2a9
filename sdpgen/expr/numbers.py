"""Numbers written as text: the one decimal grammar of every reader of user text.

A number in a model file's strings, a table file or a data log is ASCII: an
optional sign, digits ``0-9`` with an optional decimal point, an optional
exponent (``1.5``, ``-2e-3``, ``.5``, ``3.``). Python's ``float()`` reads
more, and sdpgen refuses all of it: the digits of other scripts (fullwidth
``１.５``, Arabic-Indic ``١٫٥``), underscores (``1_000``), whitespace of any
script around the number.

The pattern is unambiguous (each character has one place in it: a digit run
is never split two ways), so a match, and a failure on a long run of digits
that does not end as a number, costs time linear in the text.
"""

from __future__ import annotations

import re

__all__ = ["DECIMAL", "NUMBER_FORM", "decimal", "decimal_or_word"]

DECIMAL = re.compile(r"[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)?")
#: What an error message says a number is.
NUMBER_FORM = "an ASCII decimal number such as 1.5 or -2e-3"


def decimal(text: str) -> float | None:
    """The value of ``text`` when the whole of it is a decimal number, else None.

    A number beyond the doubles reads as an infinity (``1e999``), as with
    ``float()``; the caller decides whether that is finite enough.
    """
    return float(text) if DECIMAL.fullmatch(text) else None


_WORDS = ("inf", "infinity", "nan")


def decimal_or_word(text: str) -> float | None:
    """:func:`decimal`, or the value of ``inf``, ``infinity`` or ``nan`` (any case, signed), else None.

    For the readers that say "not finite" rather than "not a number" when
    ``float()`` would have read a word (the caller refuses what is not finite).
    """
    unsigned = text[1:] if text.startswith(("+", "-")) else text
    return float(text) if unsigned.lower() in _WORDS else decimal(text)
