"""Which names a model file may give its controller and its measured signals.

The model name prefixes every C symbol and names the output files; a signal
name becomes a C parameter of ``NAME_step``. Both must be C identifiers that
cannot collide with C, the standard headers, or the generated code's own
identifiers.
"""

from __future__ import annotations

import re

from ..errors import SpecError, located
from ..expr import FUNCTION_ARITY
from .c_names import reserved_by
from .reader import describe

__all__ = ["IDENTIFIER", "check_name", "check_signal_names"]

_C_KEYWORDS = frozenset(
    """auto break case char const continue default do double else enum extern float for goto
    if inline int long register restrict return short signed sizeof static struct switch
    typedef union unsigned void volatile while _Bool _Complex _Imaginary _Alignas _Alignof
    _Atomic _Generic _Noreturn _Static_assert _Thread_local""".split()
)
_C_HEADER_STEMS = frozenset(
    """assert complex ctype errno fenv float inttypes iso646 limits locale math setjmp signal
    stdalign stdarg stdatomic stdbool stddef stdint stdio stdlib stdnoreturn string tgmath
    threads time uchar wchar wctype""".split()
)
IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
# Names a measured signal may not take: the built-in signals and symbols, the
# functions, and the identifiers the generated step/track/init_at use. ``trusted``,
# a local of earlier generated steps, stays reserved as docs/model-file.md lists it,
# so that which model files are valid does not change with the generated code.
_RESERVED_SIGNALS = frozenset(
    {"y", "u", "r", "k", "pi", "s", "table", "sample", "status", "u_applied", "y0", "u0", "trusted", "flags"} | set(FUNCTION_ARITY)
)
_GENERATED_LOCAL = re.compile(r"v[0-9]+\Z")  # the fixed-point build's value locals v0, v1, ...


def check_name(source: str, name: str) -> None:
    def bad(what: str) -> SpecError:
        return SpecError(located(source, "name", f"{what}, got {name!r})"))

    if not IDENTIFIER.match(name):
        raise bad("not a C identifier (expected letters, digits and _, not starting with a digit")
    if name in _C_KEYWORDS:
        raise bad("is a C keyword (expected a name that is not a C keyword")
    if name.lower() in _C_HEADER_STEMS:  # NAME.h would shadow it, on case-insensitive file systems too
        raise bad("is the stem of a standard C header (expected a name whose NAME.h cannot shadow one")
    if name.startswith("_"):
        raise bad("starts with an underscore, reserved in C (expected a name starting with a letter")
    rule = reserved_by(name)
    if rule is not None:
        raise bad(f"is declared or reserved by the C standard library: {rule} (expected a name no standard header declares or reserves")


def check_signal_names(source: str, model_name: str, raw: list) -> tuple[str, ...]:
    """The declared measured signals of ``[model] signals``, each checked (phase 2)."""
    seen: dict[str, None] = {}  # in order, and a set: many signals stay linear
    for index, signal_name in enumerate(raw):
        def bad(what: str) -> SpecError:
            return SpecError(located(source, f"model.signals[{index}]", what))

        if not isinstance(signal_name, str) or not IDENTIFIER.match(signal_name):
            raise bad(f"not a C identifier (expected a name of letters, digits and _, got {describe(signal_name)})")
        if signal_name in _RESERVED_SIGNALS or signal_name in _C_KEYWORDS or signal_name.startswith("_") or _GENERATED_LOCAL.match(signal_name):
            raise bad(
                f"reserved name (expected a name other than y, u, r, k, pi, the functions, C keywords "
                f"and the generated code's own identifiers, got {signal_name!r})"
            )
        rule = reserved_by(signal_name)
        if rule is not None:
            raise bad(
                f"is declared or reserved by the C standard library: {rule} "
                f"(expected a name no standard header declares or reserves, got {signal_name!r})"
            )
        if signal_name.lower().startswith(f"{model_name.lower()}_"):  # NAME_ of the macros too: SG_H, SG_STATUS_U_LIMIT
            raise bad(
                f"starts with the model's C prefix, compared case-insensitively (expected a name not starting with "
                f"{model_name + '_'!r} in any case, the prefix of the generated types and functions and, in capitals, "
                f"of the header's macros, got {signal_name!r})"
            )
        if signal_name in seen:
            raise bad(f"declared twice (expected distinct names, got {signal_name!r} again)")
        seen[signal_name] = None
    return tuple(seen)
