"""The plans: every node's format and every shift, rounding and saturation, fixed once.

:func:`plan_program` chooses each node's Q format from the scaling run and
fixes its plan, one typed frozen dataclass per kind of operation (the
``*Plan`` classes below): a :class:`FixedProgram`. The C printer
(:mod:`sdpgen.codegen.fixed_printer`) and the twin (:mod:`.twin`) both read
these plans, each with its own table from plan type to rule, so a new kind
is one class here and one entry per consumer.

Every shift is clamped to 2*word - 2 bits: beyond that, a wide value becomes
at most one unit (divisions) or saturates (multiplications).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Union

from ..design import Design
from ..errors import DesignError
from .formats import frac_bits, to_integer
from .ir import Lowered, Node, _slot
from .scaling import _ScalingRun
from .tables import FixedTable, _make_table

__all__ = [
    "FixedTable", "FixedProgram", "plan_program", "Plan",
    "LoadPlan", "ConstPlan", "FusedPlan", "NegatePlan", "AbsPlan", "SumTerm", "SumPlan",
    "ProductPlan", "QuotientPlan", "Aligned", "MinMaxPlan", "LookupPlan", "SignPlan",
]


# ---------------------------------------------------------------- plan types
# A shift s > 0 divides by 2**s (rounded as [codegen.fixed] rounding says);
# s < 0 multiplies by 2**-s. Operands are node indices.


@dataclass(frozen=True)
class LoadPlan:
    """A stored or input value, read in place (no statement of its own)."""

    ref: tuple  # the storage place, as Node.ref: ("y",), ("sdp", row, index), ("gain", "fbar", i), ...


@dataclass(frozen=True)
class ConstPlan:
    """A constant, written as a literal where it is used."""

    value: int  # the constant in the node's format


@dataclass(frozen=True)
class FusedPlan:
    """A product or negation accumulated inside the one sum that uses it (never evaluated alone)."""


@dataclass(frozen=True)
class NegatePlan:
    """``-operand`` in the operand's format (saturation is symmetric: it cannot overflow)."""

    operand: int


@dataclass(frozen=True)
class AbsPlan:
    """``|operand|`` in the operand's format."""

    operand: int


@dataclass(frozen=True)
class SignPlan:
    """``sign(operand)``: ``one``, 0 or ``-one`` (``one`` is 1 in the node's format, exact)."""

    operand: int
    one: int  # 1.0 in the node's format: 2**frac


@dataclass(frozen=True)
class SumTerm:
    """One term of a sum, brought to the sum's working format in the wide type."""

    operand: int  # the term, or the first factor of a fused product
    factor: int | None  # the second factor of a fused product (exact wide product), None for a plain term
    sign: int  # +1 added, -1 subtracted
    shift: int  # to the working format; s < 0 fits by construction (no saturation)


@dataclass(frozen=True)
class SumPlan:
    """A sum of terms in the finest working format whose worst case fits the wide type."""

    terms: tuple[SumTerm, ...]
    shift: int  # working format to the node's format (s < 0 saturating)
    checked: bool  # saturate to word bits; False where the operands' bounds prove the result fits


@dataclass(frozen=True)
class ProductPlan:
    """``a*b`` (exact in the wide type) brought to the node's format."""

    a: int
    b: int
    shift: int  # wide product to the node's format (s < 0 saturating)
    checked: bool  # as SumPlan.checked


@dataclass(frozen=True)
class QuotientPlan:
    """``(numerator * 2**scale_up) / divisor'`` rounded, saturated, and divisor 0 saturating."""

    numerator: int
    divisor: int
    scale_up: int  # 0 <= scale_up <= word - 1: the numerator's left shift in the wide type
    rest: int  # divisor' = divisor shifted by rest (at most word - 1 up)


@dataclass(frozen=True)
class Aligned:
    """A min/max operand brought to the plan's common format, in the wide type."""

    operand: int
    align: int  # >= 0: times 2**align (at most word - 1: exact); < 0: divided by 2**-align (rounded)


@dataclass(frozen=True)
class MinMaxPlan:
    """The least or greatest of the operands, compared in one common format, then brought to the node's.

    The common format is the finest of the operands' (or, where their formats
    lie more than ``word - 1`` bits apart, the coarsest's plus ``word - 1``),
    so aligning an operand never saturates; only the result is saturated, and
    only where it exceeds its own format.
    """

    pick: str  # "min" or "max", as the node kind and the C helper NAME_min / NAME_max
    operands: tuple[Aligned, ...]
    shift: int  # common format to the node's format (s < 0 saturating), then saturated to word bits


@dataclass(frozen=True)
class LookupPlan:
    """A one-argument function, linearly interpolated in its table."""

    argument: int
    table: int  # index into FixedProgram.tables (the node's own index)


Plan = Union[LoadPlan, ConstPlan, FusedPlan, NegatePlan, AbsPlan, SignPlan, SumPlan, ProductPlan, QuotientPlan, MinMaxPlan, LookupPlan]


@dataclass(frozen=True)
class FixedProgram:
    """The integer controller: nodes, their formats and their plans (shifts, tables, constants)."""

    lowered: Lowered
    word: int
    rounding: str
    fracs: tuple[int, ...]  # per node
    plans: tuple[Plan, ...]  # per node
    slot_fracs: tuple[tuple[str, int], ...]  # per storage slot
    tables: tuple[FixedTable | None, ...]  # per node (None unless a function node)
    b_min: int  # in the divisor's format, >= 1
    u_min: int | None  # in u's format (which covers it), rounded inward: the clamp never passes the configured limit
    u_max: int | None
    du_max: int | None  # in u's format, in the wide type (rounded down, at least 1, at most twice the word's limit)
    observed: tuple[tuple[float, float], ...]  # per node: (min, max) in the double scaling run
    headroom: float

    @property
    def limit(self) -> int:
        return (1 << (self.word - 1)) - 1

    @property
    def wide_limit(self) -> int:
        return (1 << (2 * self.word - 2)) - 1

    def slot_frac(self, slot: str) -> int:
        return dict(self.slot_fracs)[slot]

    @property
    def nodes(self) -> tuple[Node, ...]:
        return self.lowered.nodes

    @property
    def design(self) -> Design:
        return self.lowered.design


# ---------------------------------------------------------------- the planner


def plan_program(model, lowered: Lowered, run: _ScalingRun) -> FixedProgram:
    """Choose every node's format and fix every shift: the :class:`FixedProgram`.

    Parameters
    ----------
    model : Spec
        The model file (its ``[codegen]`` and ``[codegen.fixed]`` options).
    lowered : Lowered
        The IR, from :func:`~sdpgen.fixedpoint.lower_design`.
    run : scaling run
        A scaling run (:func:`~sdpgen.fixedpoint.scaling_run`) driven through the closed loops: every node's observed range.

    Returns
    -------
    FixedProgram
    """
    options = model.codegen.fixed
    word = options.word
    external = _external_fracs(options, lowered, run)
    formats = _Formats(lowered, run, options, external)
    formats.resolve()
    fracs = [formats.known[index] for index in range(len(lowered.nodes))]
    tables = [formats.tables.get(index) for index in range(len(lowered.nodes))]
    slot_fracs = formats.slot_fracs
    for slot, index in formats.writers.items():
        slot_fracs.setdefault(slot, fracs[index])
    _check_slots(lowered, fracs, slot_fracs)

    planning = _Planning(fracs, word, _fused_terms(lowered))
    for index, node in enumerate(lowered.nodes):
        planning.plans.append(planning.plan(index, node))
    codegen = model.codegen
    u_frac = external["u"]
    low, high = run._recorder.low, run._recorder.high
    return FixedProgram(
        lowered=lowered,
        word=word,
        rounding=options.rounding,
        fracs=tuple(fracs),
        plans=tuple(planning.plans),
        slot_fracs=tuple(sorted(slot_fracs.items())),
        tables=tuple(tables),
        b_min=max(1, to_integer(codegen.b_min, slot_fracs["divisor0"], word)),
        u_min=_limit_integer(model, "u_min", u_frac, word, math.ceil),
        u_max=_limit_integer(model, "u_max", u_frac, word, math.floor),
        du_max=None if codegen.du_max is None else max(1, min(2 * planning.limit, math.floor(math.ldexp(codegen.du_max, u_frac)))),
        observed=tuple(zip(low.tolist(), high.tolist())),
        headroom=options.headroom,
    )


def _limit_integer(model, field: str, u_frac: int, word: int, inward: Callable[[float], int]) -> int | None:
    """A magnitude limit in u's format, rounded toward the inside; one the word cannot hold is refused."""
    value = getattr(model.codegen, field)
    if value is None:
        return None
    integer = inward(math.ldexp(value, u_frac))
    limit = (1 << (word - 1)) - 1
    if abs(integer) > limit:
        reach = math.ldexp(limit, -u_frac)
        raise DesignError(
            f"{model.source}: codegen.{field}: the limit does not fit u's {word}-bit fixed-point format "
            f"(expected |{field}| <= {reach:g}, got {value!r})"
        )
    return integer


def _magnitude(low_value: float, high_value: float) -> float:
    """The largest |value| of an observed range (0 for a range never seen or not finite)."""
    if not (math.isfinite(low_value) and math.isfinite(high_value)):
        return 0.0
    return max(abs(low_value), abs(high_value))


def _external_fracs(options, lowered: Lowered, run: _ScalingRun) -> dict[str, int]:
    """Formats of the slots read from outside: y, r, u and the signals, explicit or observed.

    u's format (and so its history's) also covers the configured ``u_min`` and
    ``u_max``, so that the clamp can be written in it.
    """
    word, headroom = options.word, options.headroom
    low, high = run._recorder.low, run._recorder.high
    external: dict[str, int] = {}
    names = {"y": "y", "r": "r", "u": "u"}
    names.update({f"signal{i}": name for i, (name, _) in enumerate(lowered.design.signal_history)})
    for slot, name in names.items():
        explicit = options.range_of(name)
        if explicit is not None:
            external[slot] = frac_bits(max(abs(explicit[0]), abs(explicit[1])), word)
        else:
            observed = run.inputs.get(slot, [0.0, 0.0])
            if slot == "u":  # the quotient before the limits
                observed = [min(observed[0], low[lowered.u]), max(observed[1], high[lowered.u])]
            external[slot] = frac_bits(headroom * _magnitude(*observed), word)
    codegen = lowered.design.model.codegen
    limits = [abs(value) for value in (codegen.u_min, codegen.u_max) if value is not None]
    if limits:
        external["u"] = min(external["u"], frac_bits(max(limits), word))
    return external


class _Formats:
    """Every node's format, resolved in passes: a node whose format follows another's waits for it.

    Observed nodes take their range's; loads their slot's, negation and abs
    their operand's, tables follow their argument; slots written by nodes
    (SDP rows, gains, y_d) take the writing node's.
    """

    def __init__(self, lowered: Lowered, run: _ScalingRun, options, external: dict[str, int]):
        self.lowered = lowered
        self.options = options
        self.word, self.headroom = options.word, options.headroom
        self.low, self.high = run._recorder.low, run._recorder.high
        self.slot_fracs: dict[str, int] = dict(external)
        self.known: dict[int, int] = {}  # node -> fraction bits
        self.tables: dict[int, FixedTable] = {}
        self.writers = {f"sdp{row}": index for row, index in enumerate(lowered.fresh)}
        for kind, outputs in (("fbar", lowered.fbar), ("bg", lowered.bg), ("divisor", (lowered.divisor,))):
            self.writers.update({f"{kind}{position}": index for position, index in enumerate(outputs)})
        if lowered.yd_new is not None:
            self.writers["yd"] = lowered.yd_new

    def magnitude(self, index: int) -> float:
        return _magnitude(self.low[index], self.high[index])

    def resolve(self) -> None:
        lowered = self.lowered
        pending = list(range(len(lowered.nodes)))
        while pending:
            waiting = []
            for index in pending:
                node = lowered.nodes[index]
                if index == lowered.u:  # u is an output slot: its format is u's
                    frac = self.slot_fracs["u"]
                else:
                    frac = _FORMAT_RULES[node.kind](self, index, node)
                if frac is None:
                    waiting.append(index)
                else:
                    self.known[index] = frac
            if len(waiting) == len(pending):
                raise AssertionError(f"fixed-point formats do not resolve: nodes {waiting}")
            pending = waiting


def _format_load(formats: _Formats, index: int, node: Node) -> int | None:
    slot = _slot(node.ref)
    writer = formats.writers.get(slot)
    if slot not in formats.slot_fracs and writer in formats.known:
        formats.slot_fracs[slot] = formats.known[writer]
    return formats.slot_fracs.get(slot)


def _format_const(formats: _Formats, index: int, node: Node) -> int | None:
    return frac_bits(abs(node.value), formats.word) if node.value else formats.word - 1


def _format_operand(formats: _Formats, index: int, node: Node) -> int | None:
    return formats.known.get(node.operands[0])


def _format_sign(formats: _Formats, index: int, node: Node) -> int | None:
    return frac_bits(1.0, formats.word)  # -1, 0, 1: the finest format that holds 1 exactly


def _format_function(formats: _Formats, index: int, node: Node) -> int | None:
    argument = node.operands[0]
    if argument not in formats.known:
        return None
    formats.tables[index], frac = _make_table(
        formats.lowered.design, node, formats.known[argument], formats.low[argument], formats.high[argument],
        formats.magnitude(index) * formats.headroom, formats.options, formats.word,
    )
    return frac


def _format_observed(formats: _Formats, index: int, node: Node) -> int | None:
    return frac_bits(formats.headroom * formats.magnitude(index), formats.word)


#: Node kind -> its format: fraction bits, or None while what it follows is unknown.
_FORMAT_RULES: dict[str, Callable[[_Formats, int, Node], int | None]] = {
    "load": _format_load,
    "const": _format_const,
    "negate": _format_operand,
    "abs": _format_operand,
    "sign": _format_sign,
    "function": _format_function,
    "sum": _format_observed,
    "product": _format_observed,
    "quotient": _format_observed,
    "min": _format_observed,
    "max": _format_observed,
}


def _check_slots(lowered: Lowered, fracs: list[int], slot_fracs: dict[str, int]) -> None:
    """A stored value and its history must share one format (a generator invariant)."""
    for row, index in enumerate(lowered.fresh):
        assert fracs[index] == slot_fracs[f"sdp{row}"], f"sdp{row}"
    for kind, outputs in (("fbar", lowered.fbar), ("bg", lowered.bg), ("divisor", (lowered.divisor,))):
        for position, index in enumerate(outputs):
            assert fracs[index] == slot_fracs[f"{kind}{position}"], f"{kind}{position}"
def _fused_terms(lowered: Lowered) -> dict[int, tuple[int, int, int | None]]:
    """Sum operands folded into their sum: node -> (sign, a, b), b None for a plain term.

    A product (or a negated product, or a negated value) that only one sum
    uses, and that is no output, is accumulated inside that sum in the wide
    type (multiply-accumulate) instead of being rounded to ``word`` bits first.
    """
    nodes = lowered.nodes
    users = [0] * len(nodes)
    for node in nodes:
        for operand in node.operands:
            users[operand] += 1
    outputs = set(lowered.gains_outputs) | {lowered.u, lowered.numerator}

    def private(index: int) -> bool:
        return users[index] == 1 and index not in outputs

    fused: dict[int, tuple[int, int, int | None]] = {}
    for node in nodes:
        if node.kind != "sum":
            continue
        for operand in node.operands:
            inner = nodes[operand]
            if not private(operand):
                continue
            if inner.kind == "product":
                fused[operand] = (1, *inner.operands)
            elif inner.kind == "negate":
                target = inner.operands[0]
                if nodes[target].kind == "product" and private(target):
                    fused[operand] = (-1, *nodes[target].operands)
                    fused[target] = (0, -1, None)  # evaluated inside the sum, through its negation
                else:
                    fused[operand] = (-1, target, None)
    return fused




class _Planning:
    """What every planning rule reads: the formats, the plans made so far, the fused terms."""

    def __init__(self, fracs: list[int], word: int, fused: dict[int, tuple[int, int, int | None]]):
        self.fracs = fracs
        self.word = word
        self.fused = fused
        self.plans: list[Plan] = []  # of the nodes before the one being planned
        self.most = 2 * word - 2
        self.limit = (1 << (word - 1)) - 1

    def plan(self, index: int, node: Node) -> Plan:
        """Every shift of one node, fixed once for the C and the Python twin."""
        if node.kind not in ("load", "const") and index in self.fused:
            return FusedPlan()
        return _PLAN_RULES[node.kind](self, index, node)

    def clamp(self, shift: int) -> int:
        return max(-self.most, min(self.most, shift))

    def bound(self, operand: int) -> float:
        """The largest magnitude ``operand`` can have: its constant, or its format's limit."""
        plan = self.plans[operand]
        if isinstance(plan, ConstPlan):
            return abs(plan.value) * 2.0 ** -self.fracs[operand]
        return self.limit * 2.0 ** -self.fracs[operand]

    def may_overflow(self, index: int, magnitude: float, roundings: int) -> bool:
        # each rounding may add one unit of the result; margin for the float estimate itself
        return magnitude * 2.0 ** self.fracs[index] * (1 + 2.0**-40) + roundings >= self.limit


def _plan_load(planning: _Planning, index: int, node: Node) -> Plan:
    return LoadPlan(node.ref)


def _plan_const(planning: _Planning, index: int, node: Node) -> Plan:
    return ConstPlan(to_integer(node.value, planning.fracs[index], planning.word))


def _plan_negate(planning: _Planning, index: int, node: Node) -> Plan:
    return NegatePlan(node.operands[0])


def _plan_abs(planning: _Planning, index: int, node: Node) -> Plan:
    return AbsPlan(node.operands[0])


def _plan_sign(planning: _Planning, index: int, node: Node) -> Plan:
    return SignPlan(node.operands[0], 1 << planning.fracs[index])


def _plan_sum(planning: _Planning, index: int, node: Node) -> Plan:
    fracs, word = planning.fracs, planning.word
    terms = []  # (operand, factor, sign, frac of the exact term, bound)
    for operand in node.operands:
        sign, a, b = planning.fused.get(operand, (1, operand, None))
        if b is None:
            terms.append((a, None, sign, fracs[a], planning.bound(a)))
        else:
            terms.append((a, b, sign, fracs[a] + fracs[b], planning.bound(a) * planning.bound(b)))
    total = math.fsum(term[4] for term in terms)
    wide_limit = (1 << (2 * word - 2)) - 1
    finest = max(term[3] for term in terms)
    # the finest working format whose worst-case sum (each rounding one unit) still fits
    work = finest if total == 0.0 else min(finest, math.floor(math.log2((wide_limit - len(terms) - 1) / (total * (1 + 2.0**-40)))))
    planned = tuple(SumTerm(a, b, sign, min(planning.most, term_frac - work)) for a, b, sign, term_frac, _ in terms)
    return SumPlan(planned, planning.clamp(work - fracs[index]), planning.may_overflow(index, total, len(terms) + 1))


def _plan_product(planning: _Planning, index: int, node: Node) -> Plan:
    fracs = planning.fracs
    a, b = node.operands
    shift = planning.clamp(fracs[a] + fracs[b] - fracs[index])
    return ProductPlan(a, b, shift, planning.may_overflow(index, planning.bound(a) * planning.bound(b), 1))


def _plan_quotient(planning: _Planning, index: int, node: Node) -> Plan:
    fracs, word = planning.fracs, planning.word
    a, b = node.operands
    total = fracs[index] + fracs[b] - fracs[a]  # quotient integer = a * 2**total / b
    scale_up = max(0, min(total, word - 1))
    rest = total - scale_up  # > 0: divisor shifted down; < 0: divisor shifted up (at most word - 1)
    return QuotientPlan(a, b, scale_up, max(-(word - 1), min(planning.most, rest)))


def _plan_min_max(planning: _Planning, index: int, node: Node) -> Plan:
    fracs = [planning.fracs[operand] for operand in node.operands]
    common = min(max(fracs), min(fracs) + planning.word - 1)  # every left alignment fits the wide type
    aligned = tuple(Aligned(operand, max(-planning.most, common - frac)) for operand, frac in zip(node.operands, fracs))
    return MinMaxPlan(node.kind, aligned, planning.clamp(common - planning.fracs[index]))


def _plan_function(planning: _Planning, index: int, node: Node) -> Plan:
    return LookupPlan(node.operands[0], index)


#: Node kind -> its plan (the one place a node kind becomes a plan type).
_PLAN_RULES: dict[str, Callable[[_Planning, int, Node], Plan]] = {
    "load": _plan_load,
    "const": _plan_const,
    "negate": _plan_negate,
    "abs": _plan_abs,
    "sign": _plan_sign,
    "sum": _plan_sum,
    "product": _plan_product,
    "quotient": _plan_quotient,
    "min": _plan_min_max,
    "max": _plan_min_max,
    "function": _plan_function,
}
