"""The fixed-point stage: a :class:`~sdpgen.design.Design` becomes an integer program.

``real = "fixed"`` adds one stage between design and codegen::

    design -> lower (IR) -> scale (ranges from a double run) -> plan (shifts) -> C / Python twin

* :func:`lower_design` turns the design's SymPy assignments into a flat,
  hash-consed list of elementary operations (:class:`Node`): loads of the
  state, constants, sums, products, quotients, negation, abs/min/max and
  one-argument functions (tabulated).
* :func:`scale_program` runs that list in double arithmetic in closed loop
  against the model file's plant and records every node's range; each node's
  Q format (its number of fraction bits) follows from the range times the
  headroom, or from an explicit range.
* :func:`plan_program` fixes every shift, rounding and saturation: a
  :class:`FixedProgram`. The C of :mod:`sdpgen.codegen.fixed` and the Python twin
  :class:`FixedTwin` both read these plans, so they compute the same integers.

In the import order this stage follows :mod:`sdpgen.sim` (its scaling
run is a closed-loop simulation) and precedes :mod:`sdpgen.codegen.fixed`.

Arithmetic: a value of ``word`` bits with ``f`` fraction bits stands for
``integer * 2**-f``; results saturate to +-(2**(word-1) - 1) (symmetric, so
negation never overflows) and set ``STATUS_SATURATED``; intermediates use
``2*word`` bits and are bounded by construction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
import sympy as sp

from ..contract import GAINS_HELD, RATE_LIMIT, SATURATED, U_LIMIT
from ..design import DESIGN_NEW, R_LAST, R_SYMBOL, Design, design_history, signal_of
from ..errors import DesignError
from ..expr import table_lookup
from ..expr.functions import TABULATED_FUNCTIONS
from ..sim import ControllerBase, Plant, closed_loop, diverged_runs, perturbed_closed_loops

__all__ = [
    "Node", "FixedTable", "FixedProgram", "FixedTwin",
    "lower_design", "scale_program", "plan_program", "fixed_program",
    "to_integer", "to_real", "frac_bits", "interval_ranges", "interval_widening_bits",
    "watching_twin", "headroom_report", "RangeReport",
    "SATURATED",
]

_FUNCTIONS = TABULATED_FUNCTIONS


# ---------------------------------------------------------------- the IR


@dataclass(frozen=True)
class Node:
    """One elementary operation; operands are indices of earlier nodes.

    ``kind`` is one of load, const, sum, product, quotient, negate, abs, min,
    max, function. A load names a storage place (``ref``); a const holds
    ``value``; a function holds its name (``function``, e.g. "atan",
    "table0", "power") and a constant parameter in ``value`` (the exponent).
    """

    kind: str
    operands: tuple[int, ...] = ()
    ref: tuple = ()
    value: float = 0.0
    function: str = ""


@dataclass(frozen=True)
class Lowered:
    """The design as IR: nodes and the outputs each C function computes."""

    design: Design
    nodes: tuple[Node, ...]
    fresh: tuple[int, ...]  # per stored SDP row: its value at chi[k+f]
    yd_new: int | None  # design response y_d[k+tau-1] ("design" mode)
    fbar: tuple[int, ...]
    bg: tuple[int, ...]
    divisor: int
    numerator: int  # b_tau u_k by the incremental law (reads the applied gains)
    u: int  # numerator / applied divisor

    @property
    def gains_outputs(self) -> tuple[int, ...]:
        """What NAME_gains computes: the fresh SDP rows, the gains, and y_d in "design" mode."""
        return self.fresh + self.fbar + self.bg + (self.divisor,) + (() if self.yd_new is None else (self.yd_new,))

    @property
    def gains_order(self) -> list[int]:
        """The nodes NAME_gains evaluates, in order (the C and the twin alike)."""
        return _reachable(self.nodes, list(self.gains_outputs))

    @property
    def law_order(self) -> list[int]:
        """The nodes of the incremental law in NAME_step, in order, ending with u."""
        return _reachable(self.nodes, [self.u])


def _slot(ref: tuple) -> str:
    """The storage class of a load: all places of one slot share a Q format."""
    kind = ref[0]
    if kind in ("y", "y_hist"):
        return "y"
    if kind == "u_hist":
        return "u"
    if kind in ("r", "r_last"):
        return "r"
    if kind in ("signal", "sig_hist"):
        return f"signal{ref[1]}"
    if kind == "sdp":
        return f"sdp{ref[1]}"
    if kind == "yd":
        return "yd"
    return f"{ref[1]}{ref[2]}"  # gain / previous: fbar0, bg1, divisor0


class _Lowering:
    def __init__(self, design: Design):
        self.design = design
        self.nodes: list[Node] = []
        self.memo: dict[Node, int] = {}
        self.symbols: dict[sp.Symbol, int] = {}

    def add(self, node: Node) -> int:
        if node.kind in ("sum", "product", "min", "max"):
            node = Node(node.kind, tuple(sorted(node.operands)), node.ref, node.value, node.function)
        if node not in self.memo:
            self.memo[node] = len(self.nodes)
            self.nodes.append(node)
        return self.memo[node]

    def const(self, value: float) -> int:
        return self.add(Node("const", value=float(value)))

    def fail(self, expression: sp.Expr, what: str) -> DesignError:
        model = self.design.model
        return DesignError(
            f"{model.source}: codegen.real: {what} has no fixed-point form "
            f"(expected sums, products, quotients, integer powers and one-argument functions, got {sp.sstr(expression)!r})"
        )

    def lower(self, expression: sp.Expr) -> int:
        if expression in self.symbols:
            return self.symbols[expression]
        if not expression.free_symbols:  # numbers, pi, and constant calls such as exp(2)
            return self.const(float(expression))
        if isinstance(expression, sp.Symbol):
            raise self.fail(expression, f"symbol {expression.name!r}")
        if expression.is_Add:
            return self.add(Node("sum", tuple(self.lower(term) for term in expression.args)))
        if expression.is_Mul:
            coefficient, factors = expression.as_coeff_mul()
            above: list[int] = []
            below: list[int] = []
            for factor in factors:
                if factor.is_Pow and factor.exp.is_Integer and int(factor.exp) < 0:
                    below.append(self.power(factor.base, -int(factor.exp)))
                else:
                    above.append(self.lower(factor))
            if coefficient not in (1, -1):
                above.append(self.const(float(coefficient)))
            result = self.product(above) if above else self.const(1.0)
            if below:
                result = self.add(Node("quotient", (result, self.product(below))))
            return self.add(Node("negate", (result,))) if coefficient == -1 else result
        if expression.is_Pow:
            base, exponent = expression.args
            if exponent.is_Integer:
                power = int(exponent)
                if power > 0:
                    return self.power(base, power)
                return self.add(Node("quotient", (self.const(1.0), self.power(base, -power))))
            if exponent.is_Number and not base.is_Number:
                return self.add(Node("function", (self.lower(base),), value=float(exponent), function="power"))
            if base.is_Number and not exponent.is_Number:
                return self.add(Node("function", (self.lower(exponent),), value=float(base), function="exponential"))
            raise self.fail(expression, "a power with a variable exponent")
        if isinstance(expression, sp.Abs):
            return self.add(Node("abs", (self.lower(expression.args[0]),)))
        if isinstance(expression, (sp.Min, sp.Max)):
            kind = "min" if isinstance(expression, sp.Min) else "max"
            return self.add(Node(kind, tuple(self.lower(argument) for argument in expression.args)))
        if isinstance(expression, sp.Function) and len(expression.args) == 1:
            name = type(expression).__name__
            if name in _FUNCTIONS or (name.startswith("table") and name[5:].isdigit()):
                return self.add(Node("function", (self.lower(expression.args[0]),), function=name))
        raise self.fail(expression, f"function {type(expression).__name__}")

    def power(self, base: sp.Expr, power: int) -> int:
        """base**power by repeated squaring (each square one product node)."""
        if power == 1:
            return self.lower(base)
        half = self.power(base, power // 2)
        square = self.add(Node("product", (half, half)))
        return self.add(Node("product", (square, self.lower(base)))) if power % 2 else square

    def product(self, factors: list[int]) -> int:
        result = factors[0]
        for factor in factors[1:]:
            result = self.add(Node("product", (result, factor)))
        return result


def lower_design(design: Design) -> Lowered:
    """The per-sample computation of ``design`` as IR nodes.

    Raises
    ------
    DesignError
        If an SDP uses something without a fixed-point form (``atan2``, a
        variable exponent).
    """
    model = design.model
    n, tau = model.n, model.delay
    lowering = _Lowering(design)
    symbols = lowering.symbols

    def load(symbol: sp.Symbol, ref: tuple) -> None:
        symbols[symbol] = lowering.add(Node("load", ref=ref))

    signal_index = {name: index for index, (name, _) in enumerate(design.signal_history)}
    symbols_by_signal = {}
    for symbol in sorted(_all_symbols(design), key=lambda symbol: symbol.name):
        signal = signal_of(symbol)
        if signal is not None and symbol not in (R_SYMBOL, R_LAST):
            symbols_by_signal[symbol] = signal
    for symbol, (name, lag) in symbols_by_signal.items():
        if name == "y":
            load(symbol, ("y",) if lag == 0 else ("y_hist", lag - 1))
        elif name == "u":
            load(symbol, ("u_hist", lag - 1))
        else:
            load(symbol, ("signal", signal_index[name]) if lag == 0 else ("sig_hist", signal_index[name], lag - 1))
    load(R_SYMBOL, ("r",))
    load(R_LAST, ("r_last",))
    for row, stored in enumerate(design.sdps):
        for index, symbol in enumerate(stored.history):
            load(symbol, ("sdp", row, index))
    if design.design_filter is not None:
        for index in range(design.total_order):
            load(design_history(index), ("yd", index))

    fresh = []
    for stored in design.sdps:
        fresh.append(lowering.lower(stored.fresh_value))
        symbols[stored.fresh] = fresh[-1]
    yd_new = None
    if design.design_filter is not None:
        yd_new = lowering.lower(design.design_filter)
        symbols[DESIGN_NEW] = yd_new
    for assignment in design.future + design.assignments:
        symbols[assignment.target] = lowering.lower(assignment.value)
    fbar = tuple(lowering.lower(current) for _, current in design.previous[:n])
    bg = tuple(lowering.lower(current) for _, current in design.previous[n : n + tau - 1])
    divisor = lowering.lower(design.solution.divisor)

    # The law reads the gains applied this sample (held ones while held) and the previous ones.
    law = _Lowering(design)
    law.nodes, law.memo = lowering.nodes, lowering.memo
    law.symbols = {symbol: index for symbol, index in symbols.items() if lowering.nodes[index].kind == "load"}
    for index, ((previous, _), current) in enumerate(zip(design.previous[:n], design.solution.fbar)):
        law.symbols[previous] = law.add(Node("load", ref=("previous", "fbar", index)))
        law.symbols[current] = law.add(Node("load", ref=("gain", "fbar", index)))
    for index, ((previous, _), current) in enumerate(zip(design.previous[n : n + tau - 1], design.solution.bg)):
        law.symbols[previous] = law.add(Node("load", ref=("previous", "bg", index)))
        law.symbols[current] = law.add(Node("load", ref=("gain", "bg", index)))
    law.symbols[design.previous[-1][0]] = law.add(Node("load", ref=("previous", "divisor", 0)))
    numerator = law.lower(design.numerator)
    u = law.add(Node("quotient", (numerator, law.add(Node("load", ref=("gain", "divisor", 0))))))
    return Lowered(design, tuple(lowering.nodes), tuple(fresh), yd_new, fbar, bg, divisor, numerator, u)


def _all_symbols(design: Design) -> set[sp.Symbol]:
    expressions = [stored.fresh_value for stored in design.sdps] + [a.value for a in design.future + design.assignments]
    expressions += [current for _, current in design.previous] + [design.numerator]
    if design.design_filter is not None:
        expressions.append(design.design_filter)
    return set().union(*(expression.free_symbols for expression in expressions))


def _reachable(nodes: tuple[Node, ...], outputs: list[int]) -> list[int]:
    """Indices of the nodes ``outputs`` need, in evaluation order."""
    needed: set[int] = set()
    stack = list(outputs)
    while stack:
        index = stack.pop()
        if index in needed:
            continue
        needed.add(index)
        stack.extend(nodes[index].operands)
    return sorted(needed)


# ---------------------------------------------------------------- formats


def frac_bits(magnitude: float, word: int) -> int:
    """Fraction bits of the ``word``-bit format whose range just exceeds ``magnitude``."""
    if magnitude <= 0.0 or not math.isfinite(magnitude):
        magnitude = 1.0
    exponent = math.frexp(magnitude)[1]  # magnitude < 2**exponent
    return max(-word, min(2 * word - 2, word - 1 - exponent))


def to_integer(value: float, frac: int, word: int) -> int:
    """``value * 2**frac`` rounded half away from zero, saturated; NaN -> 0 (what NAME_*_from_real does)."""
    limit = (1 << (word - 1)) - 1
    if value != value:
        return 0
    scaled = value * 2.0**frac  # as the C: a power-of-two scale, inf past the double range
    if scaled >= limit:
        return limit
    if scaled <= -limit:
        return -limit
    whole = math.trunc(scaled)
    rest = scaled - whole
    if rest >= 0.5:
        whole += 1
    elif rest <= -0.5:
        whole -= 1
    return int(whole)


def to_real(value: int, frac: int) -> float:
    """The real a ``frac``-fraction-bit integer stands for (exact in double)."""
    return math.ldexp(float(value), -frac)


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


# ---------------------------------------------------------------- scaling run (double)


class _Recorder:
    """Per-node (min, max) over everything evaluated."""

    def __init__(self, count: int):
        self.low = np.full(count, np.inf)
        self.high = np.full(count, -np.inf)

    def see(self, index: int, value: float) -> None:
        if value < self.low[index]:
            self.low[index] = value
        if value > self.high[index]:
            self.high[index] = value


class _Machine(ControllerBase):
    """The controller's state machine, shared by the double scaling run and the integer twin.

    Subclasses supply the arithmetic: node evaluation, input conversion,
    the assignability test and the limits.
    """

    lowered: Lowered

    def _setup(self, model, lowered: Lowered) -> None:
        self.model = model
        self.lowered = lowered
        design = lowered.design
        self._gains_order = lowered.gains_order
        self._law_order = lowered.law_order
        self._tau = design.model.delay
        self.reset()

    # state ------------------------------------------------------------
    def _blank(self, y0, u0, signals, r0, yd0, zero) -> None:
        design = self.lowered.design
        self.y = [y0] * design.y_history
        self.u = [u0] * design.u_history
        self.sig = [[signals[index]] * size for index, (_, size) in enumerate(design.signal_history)]
        self.sdp = [[zero] * self._tau for _ in design.sdps]
        self.yd = [yd0] * design.total_order
        self.r_last = r0
        self.previous = {"fbar": [zero] * design.model.n, "bg": [zero] * (self._tau - 1), "divisor": [zero]}

    def _load(self, ref: tuple, inputs: dict, gains: dict | None) -> Any:
        kind = ref[0]
        if kind in ("y", "r"):
            return inputs[kind]
        if kind == "signal":
            return inputs["signals"][ref[1]]
        if kind == "y_hist":
            return self.y[ref[1]]
        if kind == "u_hist":
            return self.u[ref[1]]
        if kind == "sig_hist":
            return self.sig[ref[1]][ref[2]]
        if kind == "sdp":
            return self.sdp[ref[1]][ref[2]]
        if kind == "yd":
            return self.yd[ref[1]]
        if kind == "r_last":
            return self.r_last
        if kind == "previous":
            return self.previous[ref[1]][ref[2]]
        return gains[ref[1]][ref[2]]  # "gain": this sample's applied gains

    def _run(self, order: list[int], inputs: dict, gains: dict | None) -> dict[int, Any]:
        values: dict[int, Any] = {}
        nodes = self.lowered.nodes
        for index in order:
            node = nodes[index]
            if node.kind == "load":
                values[index] = self._load(node.ref, inputs, gains)
                self._loaded(index, values[index])
            else:
                values[index] = self._evaluate(index, node, values)
        return values

    def _gains(self, y, signals) -> tuple[list, Any, dict]:
        lowered = self.lowered
        values = self._run(self._gains_order, {"y": y, "signals": signals}, None)
        gains = {
            "fbar": [values[i] for i in lowered.fbar],
            "bg": [values[i] for i in lowered.bg],
            "divisor": [values[lowered.divisor]],
        }
        fresh = [values[i] for i in lowered.fresh]
        yd = None if lowered.yd_new is None else values[lowered.yd_new]
        return fresh, yd, gains

    def _prepare(self, y, signals):
        fresh, yd, gains = self._gains(y, signals)
        status = 0
        if not self._assignable(gains["divisor"][0]):
            gains = {key: list(value) for key, value in self.previous.items()}
            status |= GAINS_HELD
        return fresh, yd, gains, status

    def _commit(self, fresh, yd, gains, y, r, u, signals) -> None:
        for row, value in enumerate(fresh):
            self.sdp[row] = [value] + self.sdp[row][:-1]
        self.previous = {key: list(value) for key, value in gains.items()}
        if self.y:
            self.y = [y] + self.y[:-1]
        self.u = [u] + self.u[:-1]
        for index, value in enumerate(signals):
            self.sig[index] = [value] + self.sig[index][:-1]
        if yd is not None:
            self.yd = [yd] + self.yd[:-1]
        self.r_last = r

    def _settle(self, y0, u0, signals, r0, yd0, zero) -> None:
        self._blank(y0, u0, signals, r0, yd0, zero)
        fresh, _, _ = self._gains(y0, signals)
        for row, value in enumerate(fresh):
            self.sdp[row] = [value] * self._tau
        _, _, gains = self._gains(y0, signals)
        self.previous = gains

    def _law(self, y, r, signals, gains):
        values = self._run(self._law_order, {"y": y, "r": r, "signals": signals}, gains)
        return values[self.lowered.u]

    def _loaded(self, index: int, value: Any) -> None:
        """Hook: a load's value (the scaling run records it)."""

    # ControllerBase plumbing ---------------------------------------------
    @property
    def status(self) -> int:
        return self._status

    def _overwrite_input(self, u_applied: float) -> None:
        self.u[0] = self._input("u", u_applied)


class _ScalingRun(_Machine):
    """The IR in double arithmetic, recording every node's range (the scaling run)."""

    def __init__(self, model, lowered: Lowered, strict: bool = True):
        self._recorder = _Recorder(len(lowered.nodes))
        self.inputs = {"y": [math.inf, -math.inf], "r": [math.inf, -math.inf], "u": [math.inf, -math.inf]}
        self.strict = strict  # a non-finite value raises; else it marks the run failed
        self.failed = False
        self._setup(model, lowered)

    def absorb(self, other: "_ScalingRun") -> None:
        """Take in another run's ranges."""
        self._recorder.low = np.minimum(self._recorder.low, other._recorder.low)
        self._recorder.high = np.maximum(self._recorder.high, other._recorder.high)
        for slot, (low, high) in other.inputs.items():
            self._see_input(slot, low)
            self._see_input(slot, high)

    def _see_input(self, slot: str, value: float) -> None:
        low_high = self.inputs.setdefault(slot, [math.inf, -math.inf])
        low_high[0] = min(low_high[0], value)
        low_high[1] = max(low_high[1], value)

    def _input(self, slot: str, value: float) -> float:
        self._see_input(slot, value)
        return value

    def _loaded(self, index: int, value: float) -> None:
        self._recorder.see(index, value)

    def _evaluate(self, index: int, node: Node, values: dict) -> float:
        operands = [values[i] for i in node.operands]
        kind = node.kind
        if kind == "const":
            value = node.value
        elif kind == "sum":
            value = math.fsum(operands)
        elif kind == "product":
            value = operands[0] * operands[1]
        elif kind == "quotient":
            value = operands[0] / operands[1] if operands[1] != 0.0 else math.copysign(math.inf, operands[0])
        elif kind == "negate":
            value = -operands[0]
        elif kind == "abs":
            value = abs(operands[0])
        elif kind == "min":
            value = min(operands)
        elif kind == "max":
            value = max(operands)
        else:
            try:
                value = _true_function(self.lowered.design, node)(operands[0])
            except (ValueError, OverflowError, ZeroDivisionError):  # outside the function's domain
                value = math.nan
        if not math.isfinite(value):
            if not self.strict:
                self.failed = True
                return value
            model = self.lowered.design.model
            raise DesignError(
                f"{model.source}: simulation: the double scaling run of the fixed-point controller is not finite "
                f"(expected finite values to scale from, got {value!r} in a {kind}); give [codegen.fixed] ranges or change the run"
            )
        self._recorder.see(index, value)
        return value

    def _assignable(self, divisor: float) -> bool:
        return abs(divisor) >= self.model.codegen.b_min

    def reset(self) -> None:
        self.init_at(0.0, 0.0, *([0.0] * len(self.lowered.design.signal_history)))

    def init_at(self, y0: float, u0: float, *signals: float) -> None:
        signals = tuple(self._input(f"signal{i}", value) for i, value in enumerate(signals))
        self._settle(self._input("y", y0), self._input("u", u0), signals, y0, y0, 0.0)
        self._status = 0

    def track(self, y: float, r: float, u_applied: float, *signals: float) -> None:
        signals = tuple(self._input(f"signal{i}", value) for i, value in enumerate(signals))
        y, r = self._input("y", y), self._input("r", r)
        fresh, yd, gains, self._status = self._prepare(y, signals)
        self._commit(fresh, yd, gains, y, r, self._input("u", u_applied), signals)

    def _step(self, y: float, r: float, signals: tuple[float, ...]) -> float:
        signals = tuple(self._input(f"signal{i}", value) for i, value in enumerate(signals))
        y, r = self._input("y", y), self._input("r", r)
        fresh, yd, gains, status = self._prepare(y, signals)
        u = self._law(y, r, signals, gains)
        options = self.model.codegen
        if options.du_max is not None:
            u = min(max(u, self.u[0] - options.du_max), self.u[0] + options.du_max)
        if options.u_max is not None:
            u = min(u, options.u_max)
        if options.u_min is not None:
            u = max(u, options.u_min)
        self._commit(fresh, yd, gains, y, r, u, signals)
        self._status = status
        return u


def _true_function(design: Design, node: Node) -> Callable[[float], float]:
    name = node.function
    if name == "power":
        exponent = node.value
        return lambda x: math.pow(x, exponent)
    if name == "exponential":
        base = node.value
        return lambda x: math.pow(base, x)
    if name.startswith("table"):
        return table_lookup(design.model.tables[int(name[5:])])
    return _FUNCTIONS[name]


def _describe_function(node: Node) -> str:
    if node.function == "power":
        return f"x**{node.value!r}"
    if node.function == "exponential":
        return f"{node.value!r}**x"
    return f"{node.function}(x)"


def scale_program(model, lowered: Lowered, runs: Sequence[tuple[Any, Any]] = ()) -> _ScalingRun:
    """Run the IR in double arithmetic over the model file's verification run, then ``runs``.

    Parameters
    ----------
    model : Spec
    lowered : Lowered
    runs : sequence of (plant, reference)
        More closed loops to observe ranges over (e.g. Monte Carlo plants from
        :meth:`sdpgen.Plant.from_function`); ``reference`` as for
        :func:`sdpgen.closed_loop` (None: the model file's).

    Returns
    -------
    The run, whose recorder holds every node's (min, max) over all runs.
    """
    run = _ScalingRun(model, lowered)
    closed_loop(run, Plant.from_model(model))
    for plant, reference in runs:
        closed_loop(run, plant, reference)
    options = model.codegen.fixed
    if options.montecarlo_runs:
        perturbed = [_ScalingRun(model, lowered, strict=False) for _ in range(options.montecarlo_runs)]
        y, _ = perturbed_closed_loops(model, perturbed, options.montecarlo_spread, options.montecarlo_noise, options.montecarlo_seed)
        for other, diverged in zip(perturbed, diverged_runs(model, y)):
            if not (diverged or other.failed):
                run.absorb(other)
    return run


# ---------------------------------------------------------------- plans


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


# ---------------------------------------------------------------- interval cross-check


def interval_ranges(program: FixedProgram) -> tuple[tuple[float, float], ...]:
    """Naive interval propagation: each node's range from its operands' intervals.

    Loads start from their observed ranges; every other node's interval
    follows from its operands' intervals alone (a function node from its
    table's values). It encloses every observed value, and through the f-bar
    recursion it is far wider than what the run saw, which is why formats
    come from the run: this is only a cross-check of the scaling run.
    """
    intervals: list[tuple[float, float]] = []
    for index, node in enumerate(program.nodes):
        operands = [intervals[i] for i in node.operands]
        kind = node.kind
        if kind == "load":
            interval = program.observed[index]
        elif kind == "const":
            interval = (node.value, node.value)
        elif kind == "sum":
            interval = (math.fsum(low for low, _ in operands), math.fsum(high for _, high in operands))
        elif kind == "product":
            (a, b), (c, d) = operands
            corners = [a * c, a * d, b * c, b * d]
            interval = (min(corners), max(corners))
        elif kind == "quotient":
            (a, b), (c, d) = operands
            if c <= 0.0 <= d:
                interval = (-math.inf, math.inf)
            else:
                corners = [a / c, a / d, b / c, b / d]
                interval = (min(corners), max(corners))
        elif kind == "negate":
            interval = (-operands[0][1], -operands[0][0])
        elif kind == "abs":
            low, high = operands[0]
            interval = (0.0 if low <= 0.0 <= high else min(abs(low), abs(high)), max(abs(low), abs(high)))
        elif kind in ("min", "max"):
            pick = min if kind == "min" else max
            interval = (pick(low for low, _ in operands), pick(high for _, high in operands))
        else:
            table = program.tables[index]
            values = [to_real(value, program.fracs[index]) for value in table.values]
            interval = (min(values), max(values))
        intervals.append(interval)
    return tuple(intervals)


def interval_widening_bits(program: FixedProgram) -> tuple[float, int]:
    """The most bits naive intervals would add to any node's format, and that node."""
    worst, where = 0.0, -1
    for index, ((low, high), (seen_low, seen_high)) in enumerate(zip(interval_ranges(program), program.observed)):
        seen = max(abs(seen_low), abs(seen_high))
        if program.nodes[index].kind in ("load", "const") or not (seen > 0.0 and math.isfinite(seen)):
            continue
        bound = max(abs(low), abs(high))
        extra = math.inf if not math.isfinite(bound) else math.log2(max(bound, seen) / seen)
        if extra > worst:
            worst, where = extra, index
    return worst, where


# ---------------------------------------------------------------- integer semantics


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


class FixedTwin(_Machine):
    """The integer controller in Python, bit for bit the generated C.

    Reads the same :class:`FixedProgram` plans as the C. ``step`` and friends
    take and return reals, converted exactly as ``NAME_*_from_real`` and
    ``NAME_u_to_real`` do; ``step_integer`` works on the integers.
    """

    def __init__(self, model, program: FixedProgram):
        self.program = program
        self._flags = [0]
        self._setup(model, program.lowered)

    # conversions ---------------------------------------------------------
    def frac(self, slot: str) -> int:
        """Fraction bits of ``slot`` ("y", "r", "u", "signal0", ...)."""
        return self.program.slot_frac(slot)

    def _input(self, slot: str, value: float) -> int:
        return to_integer(value, self.frac(slot), self.program.word)

    def _clip(self, value: int) -> int:
        return _narrow(int(value), self.program.limit, self._flags)

    # arithmetic ----------------------------------------------------------
    def _evaluate(self, index: int, node: Node, values: dict) -> int:
        program = self.program
        plan = program.plans[index]
        kind = plan[0]
        flags = self._flags
        rounding, limit, wide = program.rounding, program.limit, program.wide_limit
        if kind == "const":
            return plan[1]
        if kind == "negate":
            return -values[plan[1]]
        if kind == "abs":
            return abs(values[plan[1]])
        if kind == "fused":
            return 0  # accumulated inside its sum; never read
        if kind == "sum":
            total = 0
            for a, b, sign, shift in plan[1]:
                value = values[a] if b is None else values[a] * values[b]
                value = _down(value, shift, rounding) if shift > 0 else value << -shift  # left shifts fit by construction
                total += value if sign > 0 else -value
            return self._result(_scale(total, plan[2], rounding, wide, flags), plan[3])
        if kind == "product":
            return self._result(_scale(values[plan[1]] * values[plan[2]], plan[3], rounding, wide, flags), plan[4])
        if kind == "quotient":
            numerator = values[plan[1]] << plan[3]
            divisor = values[plan[2]]
            rest = plan[4]
            divisor = _down(divisor, rest, rounding) if rest > 0 else divisor << -rest
            return _divide(numerator, divisor, limit, rounding, flags)
        if kind in ("min", "max"):
            candidates = [_narrow(_scale(values[operand], -shift, rounding, wide, flags), limit, flags) for operand, shift in plan[1]]
            return min(candidates) if kind == "min" else max(candidates)
        table = program.tables[plan[2]]
        return _interpolate(table.values, table.start, table.step_bits, values[plan[1]], rounding, flags)

    def _result(self, value: int, checked: bool) -> int:
        """A sum's or product's result: saturated where it may overflow, else proven to fit."""
        if checked:
            return _narrow(value, self.program.limit, self._flags)
        if abs(value) > self.program.limit:  # the C would wrap: the plan's proof is wrong
            raise AssertionError(f"unchecked fixed-point result {value} exceeds the {self.program.word}-bit range")
        return value

    def _assignable(self, divisor: int) -> bool:
        return abs(divisor) >= self.program.b_min

    def _convert(self, value: int, source: str, target: str) -> int:
        """A stored value re-expressed in another slot's format (settle: y0 as r and as y_d)."""
        shift = self.frac(source) - self.frac(target)
        return _narrow(_scale(value, shift, self.program.rounding, self.program.wide_limit, self._flags), self.program.limit, self._flags)

    # the C functions -----------------------------------------------------
    def reset(self) -> None:
        self.init_at_integer(0, 0, *([0] * len(self.lowered.design.signal_history)))

    def init_at_integer(self, y0: int, u0: int, *signals: int) -> None:
        """``NAME_init_at`` on integers."""
        self._flags = [0]
        y0, u0 = self._clip(y0), self._clip(u0)
        signals = tuple(self._clip(value) for value in signals)
        yd0 = self._convert(y0, "y", "yd") if self.lowered.yd_new is not None else 0
        self._settle(y0, u0, signals, self._convert(y0, "y", "r"), yd0, 0)
        self._status = self._flags[0]

    def init_at(self, y0: float, u0: float, *signals: float) -> None:
        self._check_signals(signals)
        self.init_at_integer(self._input("y", y0), self._input("u", u0), *self._signal_inputs(signals))

    def _signal_inputs(self, signals) -> tuple[int, ...]:
        return tuple(self._input(f"signal{i}", value) for i, value in enumerate(signals))

    def step_integer(self, y: int, r: int, *signals: int) -> int:
        """``NAME_step`` on integers: y and r in their formats, u in its format."""
        self._flags = [0]
        program = self.program
        y, r = self._clip(y), self._clip(r)
        signals = tuple(self._clip(value) for value in signals)
        fresh, yd, gains, status = self._prepare(y, signals)
        u = self._law(y, r, signals, gains)
        if program.du_max is not None:
            if u > self.u[0] + program.du_max:
                u = _narrow(self.u[0] + program.du_max, program.limit, self._flags)
                status |= RATE_LIMIT
            if u < self.u[0] - program.du_max:
                u = _narrow(self.u[0] - program.du_max, program.limit, self._flags)
                status |= RATE_LIMIT
        if program.u_max is not None and u > program.u_max:
            u = program.u_max
            status |= U_LIMIT
        if program.u_min is not None and u < program.u_min:
            u = program.u_min
            status |= U_LIMIT
        self._commit(fresh, yd, gains, y, r, u, signals)
        self._status = status | self._flags[0]
        return u

    def track_integer(self, y: int, r: int, u_applied: int, *signals: int) -> None:
        """``NAME_track`` on integers."""
        self._flags = [0]
        y, r, u_applied = self._clip(y), self._clip(r), self._clip(u_applied)
        signals = tuple(self._clip(value) for value in signals)
        fresh, yd, gains, status = self._prepare(y, signals)
        self._commit(fresh, yd, gains, y, r, u_applied, signals)
        self._status = status | self._flags[0]

    def _step(self, y: float, r: float, signals: tuple[float, ...]) -> float:
        u = self.step_integer(self._input("y", y), self._input("r", r), *self._signal_inputs(signals))
        return to_real(u, self.frac("u"))

    def track(self, y: float, r: float, u_applied: float, *signals: float) -> None:
        self._check_signals(signals)
        self.track_integer(self._input("y", y), self._input("r", r), self._input("u", u_applied), *self._signal_inputs(signals))

    def __repr__(self) -> str:
        return f"<sdpgen.FixedTwin {self.model.name} (Q, {self.program.word}-bit) from {self.model.source}>"


@dataclass(frozen=True)
class RangeReport:
    """How close a run came to each format's limit."""

    min_headroom_bits: float  # smallest log2(format limit / largest |integer| seen) over all variables
    tightest: str  # which variable: vN as in the generated C, or a stored signal
    per_node: dict[int, float]  # headroom in bits of every node that was ever non-zero


class _Watching(FixedTwin):
    """A twin that also records each node's largest |integer|."""

    def __init__(self, model, program: FixedProgram):
        self.largest = [0] * len(program.nodes)
        super().__init__(model, program)

    def _evaluate(self, index: int, node: Node, values: dict) -> int:
        value = super()._evaluate(index, node, values)
        self._loaded(index, value)
        return value

    def _loaded(self, index: int, value: int) -> None:
        if abs(value) > self.largest[index]:
            self.largest[index] = abs(value)


def watching_twin(model, program: FixedProgram) -> _Watching:
    """A :class:`FixedTwin` that records every node's largest |integer| (for headroom reports)."""
    return _Watching(model, program)


def headroom_report(twin: _Watching) -> RangeReport:
    """Smallest headroom, in bits, between the values a run produced and their formats."""
    program = twin.program
    best = math.inf
    tightest = "none"
    per_node = {}
    for index, node in enumerate(program.nodes):
        if node.kind == "const" or twin.largest[index] == 0:
            continue
        bits = math.log2(program.limit / twin.largest[index])
        per_node[index] = bits
        if bits < best:
            frac = program.fracs[index]
            what = f"stored {_slot(node.ref)}" if node.kind == "load" else f"v{index}, {node.kind}"
            best, tightest = bits, f"{what}, Q{program.word - 1 - frac}.{frac}"
    return RangeReport(best, tightest, per_node=per_node)
