"""The lowering: the design's SymPy assignments become the flat IR of :mod:`.ir`.

:func:`lower_design` turns the design into a flat, hash-consed list of
:class:`~.ir.Node`: loads of the state, constants, sums, products, quotients
and negation from SymPy's Add, Mul and Pow, and every call the rules of a
kind lower (:meth:`~.rules.KindRules.lower_call`: abs, min, the tabulated
one-argument functions, ...).
"""

from __future__ import annotations

import sympy as sp

from ..design import DESIGN_NEW, R_LAST, R_SYMBOL, Design, design_history, signal_of
from ..errors import DesignError
from .ir import Lowered, Node, NodeKind
from .rules import RULES

__all__ = ["lower_design"]

#: Each kind's rules once (min and max share theirs), in kind order: who lowers a call.
_CALL_RULES = tuple(dict.fromkeys(RULES.values()))


class _Lowering:
    def __init__(self, design: Design):
        self.design = design
        self.nodes: list[Node] = []
        self.memo: dict[Node, int] = {}
        self.symbols: dict[sp.Symbol, int] = {}

    def add(self, node: Node) -> int:
        if RULES[node.kind].commutative:
            node = Node(node.kind, tuple(sorted(node.operands)), node.ref, node.value, node.function)
        if node not in self.memo:
            self.memo[node] = len(self.nodes)
            self.nodes.append(node)
        return self.memo[node]

    def const(self, value: float) -> int:
        return self.add(Node(NodeKind.CONST, value=float(value)))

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
            return self.add(Node(NodeKind.SUM, tuple(self.lower(term) for term in expression.args)))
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
                result = self.add(Node(NodeKind.QUOTIENT, (result, self.product(below))))
            return self.add(Node(NodeKind.NEGATE, (result,))) if coefficient == -1 else result
        if expression.is_Pow:
            base, exponent = expression.args
            if exponent.is_Integer:
                power = int(exponent)
                if power > 0:
                    return self.power(base, power)
                return self.add(Node(NodeKind.QUOTIENT, (self.const(1.0), self.power(base, -power))))
            if exponent.is_Number and not base.is_Number:
                return self.add(Node(NodeKind.FUNCTION, (self.lower(base),), value=float(exponent), function="power"))
            if base.is_Number and not exponent.is_Number:
                return self.add(Node(NodeKind.FUNCTION, (self.lower(exponent),), value=float(base), function="exponential"))
            raise self.fail(expression, "a power with a variable exponent")
        if isinstance(expression, (sp.Function, sp.Min, sp.Max)):  # a call: the kind whose rules lower it
            name = type(expression).__name__
            operands = tuple(self.lower(argument) for argument in expression.args)
            for rules in _CALL_RULES:
                node = rules.lower_call(name, operands)
                if node is not None:
                    return self.add(node)
        raise self.fail(expression, f"function {type(expression).__name__}")

    def power(self, base: sp.Expr, power: int) -> int:
        """base**power by repeated squaring (each square one product node)."""
        if power == 1:
            return self.lower(base)
        half = self.power(base, power // 2)
        square = self.add(Node(NodeKind.PRODUCT, (half, half)))
        return self.add(Node(NodeKind.PRODUCT, (square, self.lower(base)))) if power % 2 else square

    def product(self, factors: list[int]) -> int:
        result = factors[0]
        for factor in factors[1:]:
            result = self.add(Node(NodeKind.PRODUCT, (result, factor)))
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
        If an SDP uses something without a fixed-point form (a power with a
        variable exponent).
    """
    model = design.model
    n, tau = model.n, model.delay
    lowering = _Lowering(design)
    symbols = lowering.symbols

    def load(symbol: sp.Symbol, ref: tuple) -> None:
        symbols[symbol] = lowering.add(Node(NodeKind.LOAD, ref=ref))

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
    law.symbols = {symbol: index for symbol, index in symbols.items() if lowering.nodes[index].kind == NodeKind.LOAD}
    for index, ((previous, _), current) in enumerate(zip(design.previous[:n], design.solution.fbar)):
        law.symbols[previous] = law.add(Node(NodeKind.LOAD, ref=("previous", "fbar", index)))
        law.symbols[current] = law.add(Node(NodeKind.LOAD, ref=("gain", "fbar", index)))
    for index, ((previous, _), current) in enumerate(zip(design.previous[n : n + tau - 1], design.solution.bg)):
        law.symbols[previous] = law.add(Node(NodeKind.LOAD, ref=("previous", "bg", index)))
        law.symbols[current] = law.add(Node(NodeKind.LOAD, ref=("gain", "bg", index)))
    law.symbols[design.previous[-1][0]] = law.add(Node(NodeKind.LOAD, ref=("previous", "divisor", 0)))
    numerator = law.lower(design.numerator)
    u = law.add(Node(NodeKind.QUOTIENT, (numerator, law.add(Node(NodeKind.LOAD, ref=("gain", "divisor", 0))))))
    return Lowered(design, tuple(lowering.nodes), tuple(fresh), yd_new, fbar, bg, divisor, numerator, u)


def _all_symbols(design: Design) -> set[sp.Symbol]:
    expressions = [stored.fresh_value for stored in design.sdps] + [a.value for a in design.future + design.assignments]
    expressions += [current for _, current in design.previous] + [design.numerator]
    if design.design_filter is not None:
        expressions.append(design.design_filter)
    return set().union(*(expression.free_symbols for expression in expressions))

