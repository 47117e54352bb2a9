"""The plans: every node's format and every shift, rounding and saturation, fixed once.

:func:`plan_program` chooses each node's Q format from the scaling run and
fixes its plan: a :class:`FixedProgram`, which the C printer
(:mod:`sdpgen.codegen.fixed_printer`) and the twin (:mod:`.twin`) both read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

from ..design import Design
from ..errors import DesignError
from .arithmetic import _interpolate
from .formats import frac_bits, to_integer, to_real
from .ir import Lowered, Node, _slot, lower_design
from .scaling import _describe_function, _ScalingRun, _true_function, scale_program

__all__ = ["FixedTable", "FixedProgram", "plan_program", "fixed_program"]


@dataclass(frozen=True)
class FixedTable:
    """A one-argument function tabulated on a power-of-two grid of its argument's integers."""

    function: str  # what it replaces, for comments ("atan", "table0", "power 0.5")
    start: int  # argument integer of entry 0
    step_bits: int  # entries are 2**step_bits argument integers apart
    values: tuple[int, ...]  # function values in the node's format
    low: float  # the real span covered
    high: float
    max_error: float  # largest |table - function| over the span, in real units


@dataclass(frozen=True)
class FixedProgram:
    """The integer controller: nodes, their formats and their plans (shifts, tables, constants)."""

    lowered: Lowered
    word: int
    rounding: str
    fracs: tuple[int, ...]  # per node
    plans: tuple[tuple, ...]  # per node, see _plan
    slot_fracs: tuple[tuple[str, int], ...]  # per storage slot
    tables: tuple[FixedTable | None, ...]  # per node (None unless a function node)
    b_min: int  # in the divisor's format, >= 1
    u_min: int | None  # in u's format
    u_max: int | None
    du_max: int | None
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


def plan_program(model, lowered: Lowered, run: _ScalingRun) -> FixedProgram:
    """Choose every node's format and fix every shift: the :class:`FixedProgram`."""
    options = model.codegen.fixed
    word = options.word
    headroom = options.headroom
    nodes = lowered.nodes
    low, high = run._recorder.low, run._recorder.high

    def magnitude(low_value: float, high_value: float) -> float:
        if not (math.isfinite(low_value) and math.isfinite(high_value)):
            return 0.0
        return max(abs(low_value), abs(high_value))

    # Slots read from outside: y, r, u and the signals, explicit or observed.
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

    # Formats: observed nodes first; loads take their slot's, negation and abs their
    # operand's, tables follow their argument; slots written by nodes (SDP rows,
    # gains, y_d) take the writing node's. Resolved in passes until complete.
    writers = {f"sdp{row}": index for row, index in enumerate(lowered.fresh)}
    for kind, outputs in (("fbar", lowered.fbar), ("bg", lowered.bg), ("divisor", (lowered.divisor,))):
        writers.update({f"{kind}{position}": index for position, index in enumerate(outputs)})
    if lowered.yd_new is not None:
        writers["yd"] = lowered.yd_new
    fracs_known: dict[int, int] = {}
    tables_made: dict[int, FixedTable] = {}
    slot_fracs: dict[str, int] = dict(external)
    pending = list(range(len(nodes)))
    while pending:
        waiting = []
        for index in pending:
            node = nodes[index]
            frac = None
            if index == lowered.u:
                frac = external["u"]
            elif node.kind == "load":
                slot = _slot(node.ref)
                if slot not in slot_fracs and writers.get(slot) in fracs_known:
                    slot_fracs[slot] = fracs_known[writers[slot]]
                frac = slot_fracs.get(slot)
            elif node.kind == "const":
                frac = frac_bits(abs(node.value), word) if node.value else word - 1
            elif node.kind in ("negate", "abs"):
                frac = fracs_known.get(node.operands[0])
            elif node.kind == "function":
                argument = node.operands[0]
                if argument in fracs_known:
                    tables_made[index], frac = _make_table(
                        lowered.design, node, fracs_known[argument], low[argument], high[argument],
                        magnitude(low[index], high[index]) * headroom, options, word,
                    )
            else:
                frac = frac_bits(headroom * magnitude(low[index], high[index]), word)
            if frac is None:
                waiting.append(index)
            else:
                fracs_known[index] = frac
        if len(waiting) == len(pending):
            raise AssertionError(f"fixed-point formats do not resolve: nodes {waiting}")
        pending = waiting
    fracs = [fracs_known[index] for index in range(len(nodes))]
    tables = [tables_made.get(index) for index in range(len(nodes))]
    for slot, index in writers.items():
        slot_fracs.setdefault(slot, fracs[index])
    _check_slots(lowered, fracs, slot_fracs)

    fused = _fused_terms(lowered)
    plans: list[tuple] = []
    for index, node in enumerate(nodes):
        plans.append(_plan(index, node, fracs, word, plans, fused))
    codegen = model.codegen
    u_frac = external["u"]
    divisor_frac = slot_fracs["divisor0"]
    limited = lambda value: None if value is None else to_integer(value, u_frac, word)  # noqa: E731
    return FixedProgram(
        lowered=lowered,
        word=word,
        rounding=options.rounding,
        fracs=tuple(fracs),
        plans=tuple(plans),
        slot_fracs=tuple(sorted(slot_fracs.items())),
        tables=tuple(tables),
        b_min=max(1, to_integer(codegen.b_min, divisor_frac, word)),
        u_min=limited(codegen.u_min),
        u_max=limited(codegen.u_max),
        du_max=None if codegen.du_max is None else max(1, to_integer(codegen.du_max, u_frac, word)),
        observed=tuple(zip(low.tolist(), high.tolist())),
        headroom=headroom,
    )


def _check_slots(lowered: Lowered, fracs: list[int], slot_fracs: dict[str, int]) -> None:
    """A stored value and its history must share one format (a generator invariant)."""
    for row, index in enumerate(lowered.fresh):
        assert fracs[index] == slot_fracs[f"sdp{row}"], f"sdp{row}"
    for kind, outputs in (("fbar", lowered.fbar), ("bg", lowered.bg), ("divisor", (lowered.divisor,))):
        for position, index in enumerate(outputs):
            assert fracs[index] == slot_fracs[f"{kind}{position}"], f"{kind}{position}"


def _make_table(design, node: Node, arg_frac: int, low: float, high: float, out_magnitude: float, options, word: int):
    """Tabulate a one-argument function over its argument's widened range."""
    function = _true_function(design, node)
    size = options.table_size
    limit = (1 << (word - 1)) - 1
    if not (math.isfinite(low) and math.isfinite(high)):
        low = high = 0.0
    centre, half = (low + high) / 2.0, (high - low) / 2.0
    resolution = math.ldexp(1.0, -arg_frac)
    half = max(half, resolution * (size - 1) / 2.0) * options.headroom
    reach = to_real(limit, arg_frac)  # the largest |argument| its format holds

    def grid(span_low: float, span_high: float):
        count = max(1.0, math.ldexp(span_high - span_low, arg_frac) / (size - 1))
        step_bits = min(word - 3, max(0, math.ceil(math.log2(count))))  # (v[i+1]-v[i]) * rest stays in the wide type
        start = max(-limit, min(limit, math.floor(math.ldexp(span_low, arg_frac))))
        # the power-of-two step may cover the span in fewer than table_size entries: keep only those
        needed = math.ceil((math.ldexp(span_high, arg_frac) - start) / (1 << step_bits)) + 1
        points = [to_real(start + (i << step_bits), arg_frac) for i in range(max(2, min(size, needed)))]
        # entries the argument cannot reach hold the reachable end's value: they must not widen the output format
        values = [function(max(-reach, min(reach, x))) for x in points]
        if not all(math.isfinite(v) for v in values):
            raise ValueError
        return start, step_bits, points, values

    # Widened, but never across zero where the run stayed on one side (exp(-u**2),
    # sqrt, log: the far side would only waste the table and the output format),
    # and never past the argument format's own range.
    span_low, span_high = centre - half, centre + half
    if low >= 0.0:
        span_low = max(span_low, 0.0)
    if high <= 0.0:
        span_high = min(span_high, 0.0)
    span_low, span_high = max(span_low, -reach), min(span_high, reach)
    try:
        start, step_bits, points, values = grid(span_low, span_high)
    except (ValueError, OverflowError, ZeroDivisionError):
        try:  # outside the function's domain: the observed range only
            start, step_bits, points, values = grid(low, max(high, low + resolution * (size - 1)))
        except (ValueError, OverflowError, ZeroDivisionError):
            raise DesignError(
                f"{design.model.source}: codegen.fixed: {_describe_function(node)} cannot be tabulated over its observed "
                f"argument range (expected a function finite on [{low!r}, {high!r}], got a non-finite value)"
            ) from None
    frac = frac_bits(max([out_magnitude] + [abs(v) for v in values]), word)
    integers = tuple(to_integer(v, frac, word) for v in values)
    # the largest error of the interpolated table, 8 points per interval
    error = 0.0
    for i in range(len(integers) - 1):
        for j in range(8):
            offset = (j << step_bits) // 8
            x_int = start + (i << step_bits) + offset
            if abs(x_int) > limit:
                continue  # not reachable
            x = to_real(x_int, arg_frac)
            try:
                exact = function(x)
            except (ValueError, OverflowError, ZeroDivisionError):
                continue
            approx = to_real(_interpolate(integers, start, step_bits, x_int, options.rounding, [0]), frac)
            error = max(error, abs(approx - exact))
    table = FixedTable(
        function=_describe_function(node), start=start, step_bits=step_bits, values=integers,
        low=points[0], high=points[-1], max_error=error,
    )
    return table, frac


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


def _plan(index: int, node: Node, fracs: list[int], word: int, plans_so_far: list[tuple], fused: dict) -> tuple:
    """Every shift of one node, fixed once for the C and the Python twin.

    * ``("sum", ((a, b, sign, shift), ...), final, checked)``: each term,
      ``a`` or the exact wide product ``a*b`` (b not None), divided by
      2**shift (shift > 0, rounded) or multiplied by 2**-shift, then added
      with its sign; the working format is the finest the operands' formats
      allow without any overflow of the wide sum. The sum is then divided by
      2**final (final > 0, rounded) or multiplied by 2**-final (saturating);
    * ``("fused",)``: a product or negation accumulated inside its sum;
    * ``("product", a, b, shift, checked)``: a*b divided by 2**shift (> 0) or
      multiplied by 2**-shift (< 0, saturating);
    * ``checked`` is False where the operands' formats prove the result fits
      its own: saturation only where overflow is possible;
    * ``("quotient", a, b, scale_up, rest)``: (a * 2**scale_up) / b', with b'
      = b divided by 2**rest (> 0) or times 2**-rest (< 0);
    * ``("min"/"max", ((operand, align), ...))``: each operand times 2**align
      (saturating) or divided by 2**-align, then compared;
    * ``("table", argument, node)``, ``("load", ref)``, ``("const", integer)``,
      ``("negate"/"abs", operand)``.

    Every shift is clamped to 2*word - 2 bits: beyond that, a wide value
    becomes at most one unit (divisions) or saturates (multiplications).
    """
    kind = node.kind
    frac = fracs[index]
    most = 2 * word - 2
    limit = (1 << (word - 1)) - 1

    def clamp(shift: int) -> int:
        return max(-most, min(most, shift))

    def bound(operand: int) -> float:
        """The largest magnitude ``operand`` can have: its constant, or its format's limit."""
        if plans_so_far[operand][0] == "const":
            return abs(plans_so_far[operand][1]) * 2.0 ** -fracs[operand]
        return limit * 2.0 ** -fracs[operand]

    def may_overflow(magnitude: float, roundings: int) -> bool:
        # each rounding may add one unit of the result; margin for the float estimate itself
        return magnitude * 2.0**frac * (1 + 2.0**-40) + roundings >= limit

    if kind == "load":
        return ("load", node.ref)
    if kind == "const":
        return ("const", to_integer(node.value, frac, word))
    if index in fused:
        return ("fused",)
    if kind in ("negate", "abs"):
        return (kind, node.operands[0])
    if kind == "sum":
        terms = []  # (a, b, sign, frac of the exact term, bound)
        for operand in node.operands:
            sign, a, b = fused.get(operand, (1, operand, None))
            if b is None:
                terms.append((a, None, sign, fracs[a], bound(a)))
            else:
                terms.append((a, b, sign, fracs[a] + fracs[b], bound(a) * bound(b)))
        total = math.fsum(term[4] for term in terms)
        wide_limit = (1 << (2 * word - 2)) - 1
        finest = max(term[3] for term in terms)
        # the finest working format whose worst-case sum (each rounding one unit) still fits
        work = finest if total == 0.0 else min(finest, math.floor(math.log2((wide_limit - len(terms) - 1) / (total * (1 + 2.0**-40)))))
        planned = tuple((a, b, sign, min(most, term_frac - work)) for a, b, sign, term_frac, _ in terms)
        return ("sum", planned, clamp(work - frac), may_overflow(total, len(terms) + 1))
    if kind == "product":
        a, b = node.operands
        return ("product", a, b, clamp(fracs[a] + fracs[b] - frac), may_overflow(bound(a) * bound(b), 1))
    if kind == "quotient":
        a, b = node.operands
        total = frac + fracs[b] - fracs[a]  # quotient integer = a * 2**total / b
        scale_up = max(0, min(total, word - 1))
        rest = total - scale_up  # > 0: divisor shifted down; < 0: divisor shifted up (at most word - 1)
        rest = max(-(word - 1), min(most, rest))
        return ("quotient", a, b, scale_up, rest)
    if kind in ("min", "max"):
        return (kind, tuple((t, clamp(frac - fracs[t])) for t in node.operands))
    return ("table", node.operands[0], index)


def fixed_program(model, design: Design, runs: Sequence[tuple[Any, Any]] = ()) -> FixedProgram:
    """Lower, scale and plan ``design``: the whole fixed-point stage.

    ``runs`` are extra (plant, reference) closed loops whose ranges the
    formats must also cover (see :func:`scale_program`).
    """
    lowered = lower_design(design)
    run = scale_program(model, lowered, runs)
    return plan_program(model, lowered, run)
