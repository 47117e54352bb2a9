"""The routine layer shared by both builds: the typed data every template lays out.

A routine is what ``templates/base.*.j2`` needs to write the C skeleton
(types, histories, the nine functions, the five public prototypes); the
floating-point routine (:mod:`sdpgen.codegen.floating`) and the fixed-point
one (:mod:`sdpgen.codegen.fixed`) extend :class:`Routine` with what their
arithmetic needs. Every value here is either typed data (sizes, names, records)
or a C expression already printed; the templates decide nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from .. import __version__
from ..design import Design
from ..expr import format_expression

__all__ = [
    "Field", "Statement", "FlagMacro", "SignalParameter", "History", "SdpRows", "Fill", "InputLimits", "Start", "Routine", "start_of",
    "flag_macros", "comment_safe", "lag_range", "shortest", "controller_fields", "design_summary", "commit_histories",
    "fill_histories", "gain_members", "shared_fields",
]


@dataclass(frozen=True)
class Field:
    """One struct member, pre-formatted."""

    declaration: str  # e.g. "paper_example_real y[3]"
    comment: str  # what it holds


@dataclass(frozen=True)
class Statement:
    """One C statement and an optional comment line before it."""

    code: str
    comment: str = ""


@dataclass(frozen=True)
class FlagMacro:
    """One ``NAME_STATUS_*`` macro."""

    macro: str
    value: str
    comment: str


@dataclass(frozen=True)
class SignalParameter:
    """One measured scheduling signal: a parameter of init_at, step and track."""

    index: int  # its position in the sample's signal[] array
    name: str  # its C parameter name (and the suffix of its history member)
    value: str  # printed C of what enters the sample from the parameter


@dataclass(frozen=True)
class History:
    """A history array ``member[size]``, newest first: NAME_commit shifts it and stores ``source`` at 0."""

    member: str  # C lvalue of the array, e.g. "s->y", "s->sdp[j]"
    size: int
    source: str  # the sample's new value, e.g. "y", "sample->signal[0]"

    @property
    def shifted(self) -> bool:
        """Whether a shift loop is needed (a one-entry history is only overwritten)."""
        return self.size > 1

    @property
    def last(self) -> int:
        """The index of the oldest entry, where the shift starts."""
        return self.size - 1

    @property
    def moves(self) -> tuple[tuple[str, str], ...]:
        """The shift as straight-line assignments (target, source), oldest first.

        Written out rather than looped, so that no compiler turns the shift
        into a ``memmove`` call, and a step calls nothing from the C library.
        """
        return tuple((f"{self.member}[{i}]", f"{self.member}[{i - 1}]") for i in range(self.last, 0, -1))


@dataclass(frozen=True)
class SdpRows:
    """The stored SDP rows: ``s->sdp[count][history.size]``, looped over with index j."""

    count: int
    history: History

    @property
    def rows(self) -> tuple[History, ...]:
        """Each row as a history of its own, ``s->sdp[j]`` for j = 0 .. count-1 (NAME_commit writes them out)."""
        history = self.history
        return tuple(
            History(history.member.replace("[j]", f"[{j}]"), history.size, history.source.replace("[j]", f"[{j}]")) for j in range(self.count)
        )


@dataclass(frozen=True)
class Fill:
    """NAME_settle: ``member[0 .. size-1]`` all set to ``value`` (a printed expression)."""

    member: str
    size: int
    value: str


@dataclass(frozen=True)
class InputLimits:
    """The input limits as printed literals; ``None`` where there is none (or it can never bind)."""

    rate: str | None  # du_max
    upper: str | None  # u_max
    lower: str | None  # u_min


@dataclass(frozen=True)
class Start:
    """NAME_init: the state it settles at, zero history or the model file's ``[operating_point]``."""

    y: str  # printed y0
    u: str  # printed u0
    signals: tuple[tuple[int, str], ...]  # (index, printed value) of sample.signal[] set before settling
    name: str  # "zero history" or "the operating point", for the header's comments
    summary: str  # the header's sentence: what NAME_init sets


def start_of(design: Design, y: str, u: str, signals: tuple[tuple[int, str], ...]) -> Start:
    """The :class:`Start` of ``design`` from its printed y0, u0 and signal values."""
    if design.model.operating_point is None:
        return Start(y, u, signals, "zero history", "Zero history: the state after an infinite run at y = u = r = 0")
    y0, u0, values = design.model.start
    names = [name for name, _ in design.signal_history]
    held = "".join(f", {name} = {value!r}" for name, value in zip(names, values))
    return Start(
        y, u, signals, "the operating point",
        f"The operating point: the state after an infinite run at y = {y0!r}, u = {u0!r}, r = {y0!r}{held}",
    )


@dataclass(frozen=True)
class Routine:
    """What the shared skeleton lays out: both builds' routines extend this."""

    name: str  # C prefix
    version: str  # sdpgen version
    value_type: str  # C type of every stored value: NAME_real or NAME_int
    summary: tuple[str, ...]  # header comment lines describing the model and design
    status_flags: tuple[FlagMacro, ...]
    gain_fields: tuple[Field, ...]  # members of NAME_gain_set
    state_fields: tuple[Field, ...]  # members of NAME_state
    sample_fields: tuple[Field, ...]  # members of NAME_sample, one sample's results
    signals: tuple[SignalParameter, ...]  # the measured signals, in parameter order
    histories: tuple[History, ...]  # y, u, then the measured signals
    sdp_rows: SdpRows | None  # the stored SDP rows (None without SDPs)
    design_response: History | None  # s->yd (None without a design filter)
    fills: tuple[Fill, ...]  # NAME_settle: y, u, the measured signals, the design response
    settle_command: str  # NAME_settle: the last command s->r at the operating point
    gains_statements: tuple[Statement, ...]  # body of NAME_gains
    assignable: str  # C condition: the pole assignment is usable this sample
    limits: InputLimits
    zero: str  # the literal 0 of the value type
    start: Start  # NAME_init's operating point (zero history without [operating_point])
    sample_time: str | None  # NAME_SAMPLE_TIME: seconds per sample in shortest round-trip form (None: not given)
    gain_members: tuple[str, ...]  # the members of NAME_gain_set, e.g. "fbar[0]", "divisor": copied one by one (no memcpy)

    @property
    def macro_prefix(self) -> str:
        """The prefix in upper case, for macros."""
        return self.name.upper()

    @property
    def version_alias(self) -> str | None:
        """The version macro's earlier name, ``name_SDPGEN_VERSION``, kept as an alias (None when it is the same)."""
        alias = f"{self.name}_SDPGEN_VERSION"
        return None if alias == f"{self.macro_prefix}_SDPGEN_VERSION" else alias

    @property
    def guard(self) -> str:
        """The header's include guard."""
        return f"{self.macro_prefix}_H"

    @property
    def settle_indices(self) -> tuple[str, ...]:
        """Loop indices NAME_settle declares: i for the fills (y is always filled), j for the SDP rows."""
        return ("i",) + self._row_index

    @property
    def _row_index(self) -> tuple[str, ...]:
        return ("j",) if self.sdp_rows is not None else ()


def flag_macros(macro: str, flags) -> tuple[FlagMacro, ...]:
    """The ``NAME_STATUS_*`` macros of the contract's ``flags``.

    Parameters
    ----------
    macro : str
        The upper-case C prefix.
    flags : iterable of StatusFlag
        From :mod:`sdpgen.contract`.
    """
    return tuple(FlagMacro(f"{macro}_STATUS_{flag.name}", f"{flag.value}u", flag.meaning) for flag in flags)


def comment_safe(text: str) -> str:
    """``text`` with ``*/`` broken, for a C block comment.

    Parameters
    ----------
    text : str
        Any text, e.g. an SDP as written in the model file.
    """
    return text.replace("*/", "* /")


def controller_fields(design: Design, value_type: str, gain_notes: tuple[str, str, str] = ("", "", "")) -> tuple[list[Field], list[Field], list[Field]]:
    """Members of NAME_gain_set, NAME_state and NAME_sample for values of C type ``value_type``.

    Parameters
    ----------
    design : Design
    value_type : str
        C type of every stored value.
    gain_notes : tuple of str
        Appended to the comments of fbar, bg and the divisor (the fixed-point
        build states their Q formats there).
    """
    model = design.model
    n, tau = model.n, model.delay
    count = len(design.sdps)
    macro = model.name.upper()
    gains = [Field(f"{value_type} fbar[{n}]", "fbar_i = b_tau f_i, i = 0 .. n-1" + gain_notes[0])]
    if tau > 1:
        gains.append(Field(f"{value_type} bg[{tau - 1}]", "b(tau-i) gbar_i = b_tau g_i, i = 1 .. tau-1" + gain_notes[1]))
    gains.append(Field(f"{value_type} divisor", "b_tau{chi[k+tau]}: the one division of the law" + gain_notes[2]))
    rows = ", ".join(f"{stored.sdp.label} at chi[k+{stored.shift}]" for stored in design.sdps)
    signals = design.signal_history
    state = [
        Field(f"{value_type} y[{design.y_history}]", f"past outputs {lag_range('y', -1, -design.y_history)}"),
        Field(f"{value_type} u[{design.u_history}]", f"past applied inputs {lag_range('u', -1, -design.u_history)}"),
    ]
    state += [Field(f"{value_type} signal_{name}[{size}]", f"past values of the measured signal {name}, newest first") for name, size in signals]
    sample = []
    if count:
        state.append(Field(f"{value_type} sdp[{count}][{tau}]", f"rows {rows} of the last {tau} samples, newest first"))
        sample.append(Field(f"{value_type} sdp[{count}]", rows))
    if signals:
        sample.append(Field(f"{value_type} signal[{len(signals)}]", "this sample's " + ", ".join(name for name, _ in signals)))
    if design.design_filter is not None:
        state.append(Field(f"{value_type} yd[{design.total_order}]", f"design response {lag_range('y_d', tau - 2, tau - 1 - design.total_order)}"))
        sample.append(Field(f"{value_type} yd", f"design response y_d[k+{tau - 1}]"))
    state += [
        Field(f"{model.name}_gain_set previous", "the previous sample's gains (the held ones while held)"),
        Field(f"{value_type} r", "last valid command"),
        Field("unsigned status", f"{macro}_STATUS_* flags of the last step"),
    ]
    sample.append(Field(f"{model.name}_gain_set gains", "this sample's gains"))
    return gains, state, sample


def lag_range(signal: str, newest: int, oldest: int) -> str:
    """``y[k-1] .. y[k-3]`` for samples k+newest .. k+oldest; one sample alone: ``y[k-1]``.

    Parameters
    ----------
    signal : str
        The name before the brackets.
    newest, oldest : int
        Offsets from k (negative: the past).
    """

    def at(offset: int) -> str:
        return f"{signal}[k{offset:+d}]" if offset else f"{signal}[k]"

    return at(newest) if newest == oldest else f"{at(newest)} .. {at(oldest)}"


def shortest(value: float) -> str:
    """A number for a comment: the shortest text that reads back as the same double (``repr``), no suffix.

    Parameters
    ----------
    value : float
    """
    return repr(float(value))


def design_summary(design: Design) -> list[str]:
    """Header comment lines: the model, the design polynomial, Theorem 2, the input limits."""
    model = design.model
    options = model.codegen
    tau = model.delay
    summary = [f"Model (n = {model.n}, delay = {tau}): y[k] = -sum a_m y[k-m] + b u[k-{tau}] with"]
    for sdp in model.parameters:
        summary.append(f"  {sdp.label} = {comment_safe(format_expression(sdp.tree))}")
    summary.append("Design polynomial D(z^-1) = 1 + " + " + ".join(f"({shortest(c)}) z^-{i + 1}" for i, c in enumerate(design.d)))
    summary.append(f"Closed loop (Theorem 2): y[k] = D(1)/D(z^-1) r[k-{tau}], D(1) = {shortest(1.0 + sum(design.d))}")
    limits_text = ", ".join(
        f"{key} = {value!r}" for key, value in (("u_min", options.u_min), ("u_max", options.u_max), ("du_max", options.du_max)) if value is not None
    )
    summary.append(f"Input limits: {limits_text or 'none'}; gains held when |b_tau| < b_min = {options.b_min!r}")
    if model.sample_time is not None:
        summary.append(f"Sample time: {shortest(model.sample_time)} s ({model.name.upper()}_SAMPLE_TIME)")
    if model.units:
        summary.append("Units: " + ", ".join(f"{name} in {comment_safe(unit)}" for name, unit in model.units))
    return summary


def commit_histories(design: Design) -> tuple[History, ...]:
    """The histories NAME_commit shifts in both builds: y, u and the measured signals."""
    histories = [History("s->y", design.y_history, "y"), History("s->u", design.u_history, "u")]
    histories += [History(f"s->signal_{name}", size, f"sample->signal[{index}]") for index, (name, size) in enumerate(design.signal_history)]
    return tuple(histories)


def gain_members(design: Design) -> tuple[str, ...]:
    """The members of NAME_gain_set one by one: fbar[0 .. n-1], bg[0 .. tau-2], divisor.

    A gain set is copied member by member, not as a struct assignment, which
    some targets (ARMv6-M with double gains) compile to a ``memcpy`` call.
    """
    n, tau = design.model.n, design.model.delay
    return tuple(f"fbar[{i}]" for i in range(n)) + tuple(f"bg[{i}]" for i in range(tau - 1)) + ("divisor",)


def fill_histories(design: Design, design_value: str) -> tuple[Fill, ...]:
    """NAME_settle: y, u, the measured signals and the design response (at ``design_value``) held constant."""
    fills = [Fill("s->y", design.y_history, "y0"), Fill("s->u", design.u_history, "u0")]
    fills += [Fill(f"s->signal_{name}", size, f"sample->signal[{index}]") for index, (name, size) in enumerate(design.signal_history)]
    if design.design_filter is not None:
        fills.append(Fill("s->yd", design.total_order, design_value))
    return tuple(fills)


def shared_fields(
    design: Design, value_type: str, flags, gain_notes: tuple[str, str, str], design_value: str, signal_value: Callable[[str], str],
) -> dict:
    """The :class:`Routine` fields both builds compute alike, by name.

    Parameters
    ----------
    design : Design
    value_type : str
        C type of every stored value (NAME_real or NAME_int).
    flags : iterable of StatusFlag
        The build's status flags.
    gain_notes : tuple of str
        See :func:`controller_fields`.
    design_value : str
        Printed value of the design response at the operating point y0.
    signal_value : callable
        Printed C of what enters the sample from a measured signal's parameter (given its name).
    """
    model = design.model
    macro = model.name.upper()
    gains, state, sample = controller_fields(design, value_type, gain_notes)
    histories = commit_histories(design)
    count = len(design.sdps)
    sdp_rows = SdpRows(count, History("s->sdp[j]", model.delay, "sample->sdp[j]")) if count else None
    design_response = History("s->yd", design.total_order, "sample->yd") if design.design_filter is not None else None
    return dict(
        name=model.name,
        version=__version__,
        value_type=value_type,
        status_flags=flag_macros(macro, flags),
        gain_fields=tuple(gains),
        state_fields=tuple(state),
        sample_fields=tuple(sample),
        signals=tuple(SignalParameter(index, name, signal_value(name)) for index, (name, _) in enumerate(design.signal_history)),
        histories=histories,
        sdp_rows=sdp_rows,
        design_response=design_response,
        fills=fill_histories(design, design_value),
        sample_time=None if model.sample_time is None else shortest(model.sample_time),
        gain_members=gain_members(design),
    )
