"""The fixed-point IR: the design's SymPy assignments lowered to elementary operations.

:func:`lower_design` turns the design into a flat, hash-consed list of
:class:`Node`: loads of the state, constants, sums, products, quotients,
negation, abs/min/max/sign and one-argument functions (tabulated later).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from ..design import DESIGN_NEW, R_LAST, R_SYMBOL, Design, design_history, signal_of
from ..errors import DesignError
from ..expr.functions import TABULATED_FUNCTIONS

__all__ = ["Node", "Lowered", "lower_design"]

_FUNCTIONS = TABULATED_FUNCTIONS


@dataclass(frozen=True)
class Node:
    """One elementary operation; operands are indices of earlier nodes.

    ``kind`` is one of load, const, sum, product, quotient, negate, abs, min,
    max, sign, function. A load names a storage place (``ref``); a const holds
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
        if isinstance(expression, sp.sign):
            return self.add(Node("sign", (self.lower(expression.args[0]),)))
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

    Parameters
    ----------
    design : Design

    Returns
    -------
    Lowered
        The nodes (operands before users) and the outputs each C function computes.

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
