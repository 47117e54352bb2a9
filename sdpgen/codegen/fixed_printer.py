"""The fixed-point C printer: one planned node of a :class:`~sdpgen.fixedpoint.FixedProgram` to C text.

Each plan kind has one rule here, mirroring the twin's rule in
:mod:`sdpgen.fixedpoint` (that mirroring is the bit-exactness check).
"""

from __future__ import annotations

from ..fixedpoint import FixedProgram
from .floating import Statement

__all__ = ["FixedPrinter", "literal", "power_literal"]


def literal(value: int, word: int) -> str:
    return f"INT{word}_C({value})"


def power_literal(frac: int) -> str:
    text = f"{2.0 ** frac:.17g}"
    return text if ("e" in text or "." in text) else text + ".0"


class FixedPrinter:
    """C text of the program's nodes, from their plans."""

    def __init__(self, program: FixedProgram, context: str):
        self.program = program
        self.context = context  # "gains" (w-> is the sample) or "law" (sample. is)
        name = program.design.model.name
        self.name = name
        self.wide = f"{name}_wide"
        self.integer = f"{name}_int"
        self.signal_names = [signal for signal, _ in program.design.signal_history]
        self.used: set[str] = set()

    def ref(self, ref: tuple) -> str:
        kind = ref[0]
        sample = "w->" if self.context == "gains" else "sample."
        if kind in ("y", "r"):
            return kind
        if kind == "signal":
            return f"{sample}signal[{ref[1]}]"
        if kind == "y_hist":
            return f"s->y[{ref[1]}]"
        if kind == "u_hist":
            return f"s->u[{ref[1]}]"
        if kind == "sig_hist":
            return f"s->signal_{self.signal_names[ref[1]]}[{ref[2]}]"
        if kind == "sdp":
            return f"s->sdp[{ref[1]}][{ref[2]}]"
        if kind == "yd":
            return f"s->yd[{ref[1]}]"
        if kind == "r_last":
            return "s->r"
        member = "divisor" if ref[1] == "divisor" else f"{ref[1]}[{ref[2]}]"
        return f"s->previous.{member}" if kind == "previous" else f"{sample}gains.{member}"

    def operand(self, index: int) -> str:
        plan = self.program.plans[index]
        if plan[0] == "load":
            return self.ref(plan[1])
        if plan[0] == "const":
            return literal(plan[1], self.program.word)
        return f"v{index}"

    def wide_operand(self, index: int) -> str:
        return f"({self.wide}){self.operand(index)}"

    def scale(self, text: str, shift: int) -> str:
        if shift > 0:
            self.used.add("down")
            return f"{self.name}_down({text}, {shift})"
        if shift < 0:
            self.used.add("up")
            return f"{self.name}_up({text}, {-shift}, status)"
        return text

    def narrow(self, text: str) -> str:
        return f"{self.name}_narrow({text}, status)"

    def result(self, text: str, checked: bool) -> str:
        """Saturate where overflow is possible; elsewhere the formats prove the value fits."""
        return self.narrow(text) if checked else f"({self.integer})({text})"

    def power(self, bits: int) -> str:
        return literal(1 << bits, 2 * self.program.word)

    def expression(self, index: int) -> str:
        plan = self.program.plans[index]
        kind = plan[0]
        if kind == "negate":
            return f"({self.integer})-{self.operand(plan[1])}"
        if kind == "abs":
            operand = self.operand(plan[1])
            return f"({operand} < 0 ? ({self.integer})-{operand} : {operand})"
        if kind == "sum":
            total = ""
            for a, b, sign, shift in plan[1]:
                text = self.wide_operand(a) if b is None else f"{self.wide_operand(a)} * {self.operand(b)}"
                if shift > 0:
                    text = self.scale(text, shift)
                elif shift < 0:
                    text = f"{text} * {self.power(-shift)}"  # fits by construction: no saturation needed
                if not total:
                    total = text if sign > 0 else f"-({text})"
                else:
                    total += f" + {text}" if sign > 0 else f" - {text}"
            return self.result(self.scale(f"({total})" if plan[2] else total, plan[2]), plan[3])
        if kind == "product":
            return self.result(self.scale(f"{self.wide_operand(plan[1])} * {self.operand(plan[2])}", plan[3]), plan[4])
        if kind == "quotient":
            self.used.add("divide")
            numerator = self.wide_operand(plan[1])
            if plan[3]:
                numerator += f" * {self.power(plan[3])}"
            divisor = self.wide_operand(plan[2])
            if plan[4] > 0:
                divisor = self.scale(divisor, plan[4])
            elif plan[4] < 0:
                divisor = f"{divisor} * {self.power(-plan[4])}"
            return f"{self.name}_divide({numerator}, {divisor}, status)"
        if kind in ("min", "max"):
            candidates = [self.narrow(self.scale(self.wide_operand(operand), -shift)) for operand, shift in plan[1]]
            result = candidates[0]
            for candidate in candidates[1:]:
                result = f"{self.name}_{kind}({result}, {candidate})"  # a function: each argument evaluated once
                self.used.add(kind)
            return result
        if kind == "table":
            self.used.add("lookup")
            table = self.program.tables[plan[2]]
            return (
                f"{self.name}_lookup({self.name}_table{plan[2]}, {len(table.values) - 1}, "
                f"{literal(table.start, 2 * self.program.word)}, {table.step_bits}, {self.operand(plan[1])}, status)"
            )
        raise AssertionError(f"no C form for plan {kind}")

    def statements(self, order: list[int]) -> list[Statement]:
        lines = []
        for index in order:
            kind = self.program.plans[index][0]
            if kind in ("load", "const", "fused"):
                continue
            node = self.program.nodes[index]
            comment = ""
            frac = self.program.fracs[index]
            q = f"Q{self.program.word - 1 - frac}.{frac}"
            if node.kind == "function":
                comment = f"{self.program.tables[index].function} from table {index}"
            lines.append(Statement(f"const {self.integer} v{index} = {self.expression(index)}; /* {q} */", comment))
        return lines
