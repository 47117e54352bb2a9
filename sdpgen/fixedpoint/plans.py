"""The plans: every node's format and every shift, rounding and saturation, fixed once.

:func:`plan_program` chooses each node's Q format from the scaling run and
fixes its plan through the node kind's rules (:mod:`sdpgen.fixedpoint.rules`:
one typed frozen dataclass per plan type, ``SumPlan``, ``LookupPlan``, ...):
a :class:`FixedProgram`. The C printer (:mod:`sdpgen.codegen.fixed_printer`)
and the twin (:mod:`.twin`) both read these plans, each with its own rule
per plan type.

Every shift is clamped to 2*word - 2 bits: beyond that, a wide value becomes
at most one unit (divisions) or saturates (multiplications).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from ..design import Design
from ..errors import DesignError
from .formats import frac_bits, magnitude, to_integer
from .ir import Lowered, Node, NodeKind
from .rules import RULES, FormatContext, FusedPlan, Plan, PlanContext
from .scaling import ScalingRun
from .tables import FunctionTable

__all__ = ["FixedProgram", "plan_program"]


@dataclass(frozen=True)
class FixedProgram:
    """The integer controller: nodes, their formats and their plans (shifts, tables, constants)."""

    lowered: Lowered
    word: int
    rounding: str
    fracs: tuple[int, ...]  # per node
    plans: tuple[Plan, ...]  # per node
    slot_fracs: tuple[tuple[str, int], ...]  # per storage slot
    tables: tuple[FunctionTable | None, ...]  # per node (None unless a function node)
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


def plan_program(model, lowered: Lowered, run: ScalingRun) -> FixedProgram:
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
    formats = FormatContext(lowered, options, run.low, run.high, external)
    _resolve(formats)
    fracs = [formats.known[index] for index in range(len(lowered.nodes))]
    tables = [formats.tables.get(index) for index in range(len(lowered.nodes))]
    slot_fracs = formats.slot_fracs
    for slot, index in formats.writers.items():
        slot_fracs.setdefault(slot, fracs[index])
    _check_slots(lowered, fracs, slot_fracs)

    planning = PlanContext(fracs, word, _fused_terms(lowered))
    for index, node in enumerate(lowered.nodes):
        planning.plans.append(_plan(planning, index, node))
    codegen = model.codegen
    u_frac = external["u"]
    low, high = run.low, run.high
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


def _external_fracs(options, lowered: Lowered, run: ScalingRun) -> dict[str, int]:
    """Formats of the slots read from outside: y, r, u and the signals, explicit or observed.

    u's format (and so its history's) also covers the configured ``u_min`` and
    ``u_max``, so that the clamp can be written in it.
    """
    word, headroom = options.word, options.headroom
    low, high = run.low, run.high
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
            external[slot] = frac_bits(headroom * magnitude(*observed), word)
    codegen = lowered.design.model.codegen
    limits = [abs(value) for value in (codegen.u_min, codegen.u_max) if value is not None]
    if limits:
        external["u"] = min(external["u"], frac_bits(max(limits), word))
    return external


def _resolve(formats: FormatContext) -> None:
    """Every node's format, in passes: a node whose format follows another's (its rule says None) waits for it."""
    lowered = formats.lowered
    pending = list(range(len(lowered.nodes)))
    while pending:
        waiting = []
        for index in pending:
            node = lowered.nodes[index]
            if index == lowered.u:  # u is an output slot: its format is u's
                frac = formats.slot_fracs["u"]
            else:
                frac = RULES[node.kind].format(formats, index, node)
            if frac is None:
                waiting.append(index)
            else:
                formats.known[index] = frac
        if len(waiting) == len(pending):
            raise AssertionError(f"fixed-point formats do not resolve: nodes {waiting}")
        pending = waiting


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
        if node.kind != NodeKind.SUM:
            continue
        for operand in node.operands:
            inner = nodes[operand]
            if not private(operand):
                continue
            if inner.kind == NodeKind.PRODUCT:
                fused[operand] = (1, *inner.operands)
            elif inner.kind == NodeKind.NEGATE:
                target = inner.operands[0]
                if nodes[target].kind == NodeKind.PRODUCT and private(target):
                    fused[operand] = (-1, *nodes[target].operands)
                    fused[target] = (0, -1, None)  # evaluated inside the sum, through its negation
                else:
                    fused[operand] = (-1, target, None)
    return fused


def _plan(planning: PlanContext, index: int, node: Node) -> Plan:
    """Every shift of one node, fixed once for the C and the Python twin."""
    if node.kind not in (NodeKind.LOAD, NodeKind.CONST) and index in planning.fused:
        return FusedPlan()
    return RULES[node.kind].plan(planning, index, node)
