"""Issue 22, "linear time in the input for every reader".

Two guards. The audit reads every regular expression in sdpgen (literals
passed to ``re``, and the compiled patterns modules hold) and refuses the two
shapes that made readers hang: a repetition of a group that repeats
(``(?:\\d+,)*``: item 1's exponential backtracking) and two adjacent
repetitions that can match the same character (``\\d+\\.?\\d*``: item 2's
quadratic split of a digit run). The timing test runs each reader on
adversarial inputs at two sizes 16 times apart and fails when the time grows
like the square of the size: the model loader, the expression parser, the
table-file and data-log readers and the parsers of free-text options.

How the timing stays robust on a busy 2-core machine: it counts the CPU
time of the test's thread (``time.thread_time``: the time other processes
take the core is not counted), each size takes the best of three runs taken
in turns with the other size's (noise only adds time, and a busy spell slows
both), the inputs are large enough for the work to dominate fixed costs, the
cyclic collector is paused, and a case fails only when its growth exceeds
x96 twice in a row (linear growth is x16, measured up to x31 with another
process loading the machine, where a big input's objects no longer fit the
caches; quadratic is x256, diluted to x129..x159 by fixed costs in the old
checks of this issue); a call that runs past 10 s of wall time is a failure
at once.
"""

from __future__ import annotations

import ast
import gc
import importlib
import json
import math
import pkgutil
import re
import signal
import threading
import time
from pathlib import Path
from re import _constants as sre, _parser as sre_parse
from typing import Callable

import pytest

import sdpgen
from sdpgen.cli import options
from sdpgen.errors import SdpgenError
from sdpgen.expr import parse_expression
from sdpgen.identification.data import read_log
from sdpgen.identification.identify import parse_poles, parse_sdp
from sdpgen.spec.tables import read_table_file

PACKAGE = Path(sdpgen.__file__).parent
_REPEATS = (sre.MAX_REPEAT, sre.MIN_REPEAT)  # backtracking repetitions (possessive ones and atomic groups do not backtrack)
_ALPHABET = [chr(code) for code in range(0x300)] + ["\u0660", "\u0966", "\uff11", "\u2003", "\u3000", "\u00a0"]


# ---------------------------------------------------------------- the audit of every pattern


def _literal_patterns() -> list[tuple[str, str, int]]:
    """(pattern, module, flags) of every ``re.X("literal", ...)`` call; a computed pattern must be built at module level."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        functions = [node for node in ast.walk(tree) if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))]
        inside = {id(child) for function in functions for child in ast.walk(function)}
        for node in ast.walk(tree):
            if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and isinstance(node.func.value, ast.Name)
                    and node.func.value.id == "re" and node.args and node.func.attr != "escape"):
                continue
            where = f"{path.relative_to(PACKAGE)}:{node.lineno}"
            argument = node.args[0]
            if isinstance(argument, ast.Constant) and isinstance(argument.value, str):
                found.append((argument.value, where, 0))
            else:  # compiled when the module loads: the runtime scan below sees the pattern
                assert id(node) not in inside, f"{where}: a pattern computed inside a function cannot be audited: build it at module level"
    return found


def _module_patterns() -> list[tuple[str, str, int]]:
    """(pattern, module, flags) of every compiled pattern a module of sdpgen holds (in tuples, lists and dicts too)."""
    found = []

    def visit(value: object, where: str, depth: int = 0) -> None:
        if isinstance(value, re.Pattern):
            found.append((value.pattern, where, value.flags))
        elif depth < 3 and isinstance(value, (tuple, list, frozenset, set)):
            for item in value:
                visit(item, where, depth + 1)
        elif depth < 3 and isinstance(value, dict):
            for item in value.values():
                visit(item, where, depth + 1)

    for info in pkgutil.walk_packages([str(PACKAGE)], prefix="sdpgen."):
        if info.name.endswith(".__main__"):  # runs the command line when imported
            continue
        try:
            module = importlib.import_module(info.name)
        except ImportError:  # an optional extra (the target's unicorn) that is not installed
            continue
        for name, value in vars(module).items():
            visit(value, f"{info.name}.{name}")
    return found


def _characters(item: tuple) -> set[str] | None:
    """The characters (of a sample alphabet) one single-character item matches, or None if it is not one."""
    op, av = item
    if op == sre.LITERAL:
        return {chr(av)}
    if op == sre.NOT_LITERAL:
        return {c for c in _ALPHABET if c != chr(av)}
    if op == sre.ANY:
        return {c for c in _ALPHABET if c != "\n"}
    if op != sre.IN:
        return None
    negate, members = False, set()
    for kind, value in av:
        if kind == sre.NEGATE:
            negate = True
        elif kind == sre.LITERAL:
            members.add(chr(value))
        elif kind == sre.RANGE:
            members |= {c for c in _ALPHABET if value[0] <= ord(c) <= value[1]}
        elif kind == sre.CATEGORY:
            text = {sre.CATEGORY_DIGIT: r"\d", sre.CATEGORY_NOT_DIGIT: r"\D", sre.CATEGORY_SPACE: r"\s",
                    sre.CATEGORY_NOT_SPACE: r"\S", sre.CATEGORY_WORD: r"\w", sre.CATEGORY_NOT_WORD: r"\W"}[value]
            members |= {c for c in _ALPHABET if re.match(text, c)}
    return set(_ALPHABET) - members if negate else members


def _nullable(item: tuple) -> bool:
    op, av = item
    if op in _REPEATS or op == sre.POSSESSIVE_REPEAT:
        return av[0] == 0
    return op in (sre.AT, sre.ASSERT, sre.ASSERT_NOT)


def _problems(items: list, repeated: bool = False) -> list[str]:
    """Nested repetitions, and adjacent repetitions of overlapping characters, in a parsed pattern."""
    problems = []
    last: set[str] | None = None  # the characters of the last unbounded repetition, while only nullable items follow it
    for item in items:
        while item[0] == sre.SUBPATTERN and len(item[1][3]) == 1:  # a group of one item is that item
            problems += _problems([], repeated)
            item = list(item[1][3])[0]
        op, av = item
        if op in _REPEATS:
            low, high, body = av
            unbounded = high == sre.MAXREPEAT
            if unbounded and repeated:
                problems.append("a repetition inside a repetition")
            problems += _problems(list(body), repeated or high > 1)
            single = _characters(body[0]) if len(body) == 1 else None
            if unbounded and single is not None:
                if last is not None and last & single:
                    problems.append("adjacent repetitions that match the same characters")
                last = single
                continue
        elif op == sre.SUBPATTERN:
            problems += _problems(list(av[3]), repeated)
        elif op == sre.BRANCH:
            for branch in av[1]:
                problems += _problems(list(branch), repeated)
        elif op in (sre.ASSERT, sre.ASSERT_NOT):
            problems += _problems(list(av[1]), repeated)
        if not _nullable(item):
            last = None
    return problems


def test_the_audit_finds_the_shapes_that_hung_the_readers():
    assert _problems(list(sre_parse.parse(r"\[(\s*(?:\d+\s*,\s*)*)\]"))) != []  # item 1's table-data pattern
    assert "adjacent repetitions that match the same characters" in _problems(list(sre_parse.parse(r"\d+\.?\d*")))  # item 2's
    assert "adjacent repetitions that match the same characters" in _problems(list(sre_parse.parse(r"\s*\n?\s+")))
    assert "adjacent repetitions that match the same characters" in _problems(list(sre_parse.parse(r"(\w+)(?P<dims>[\[\]0-9]*)$")))
    assert _problems(list(sre_parse.parse(r"[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)?"))) == []
    assert _problems(list(sre_parse.parse(r"[A-Za-z_][A-Za-z0-9_]*\Z"))) == []


def test_no_pattern_in_sdpgen_nests_or_overlaps_repetitions():
    patterns = _literal_patterns() + _module_patterns()
    assert len(patterns) > 20  # the scan sees them (DECIMAL, the table keys, the C names' rules, ...)
    bad = []
    for pattern, where, flags in patterns:
        problems = _problems(list(sre_parse.parse(pattern, flags & ~re.UNICODE)))
        if problems:
            bad.append(f"{where}: {pattern!r}: {', '.join(sorted(set(problems)))}")
    assert not bad, "\n".join(bad)


# ---------------------------------------------------------------- the timing of every reader

_MODEL = 'name = "m"\n[model]\nn = {n}\ndelay = 1\na = {a}\nb = {b}\n{more}[design]\npoles = {poles}\n{tail}'


def _model(b: str = "1.0", n: int = 1, a: list | None = None, more: str = "", tail: str = "") -> str:
    return _MODEL.format(n=n, a=json.dumps(a or ["-0.5"] * n), b=json.dumps(b), more=more, poles=json.dumps([0.1] * (n + 1)), tail=tail)


def _deep(size: int) -> str:
    term = "sin(" * 98 + "y[k-1]" + ")" * 98  # 98 calls deep, inside the limit of 100 levels
    n = max(1, size // (len(term) + 4))
    return _model(n=n, a=[term] * n)


# Each family: the maker of its input of a given size (bytes), and the big size. The sizes go up to
# 1 MB where the work per byte is small and stop lower where it is large (a whole validation per
# term, a Python object per number), so that every big input takes some tens of milliseconds and
# the whole test a few seconds. A data-log or table cell stays under the 128 KiB cell limit, so
# that the number reader itself is timed, not the refusal of a long cell.
Family = tuple[Callable[[int], str], int]
MODEL_FAMILIES: dict[str, Family] = {
    "unclosed table list": (lambda size: _model("table(y[k-1], x=[" + "111," * (size // 4) + " v=[1,2])"), 250_000),
    "digit run": (lambda size: _model("1" * size + "x"), 250_000),
    "inline table data": (lambda size: _model("table(y[k-1], x=[" + ",".join(map(str, range(size // 12))) + "], v=[" + ",".join(["1.5"] * (size // 12)) + "])"), 32_000),
    "deep nesting in many a": (_deep, 16_000),
    "many reference pairs": (lambda size: _model(tail=f"[simulation]\nsteps = {size // 14 + 10}\nreference = [" + ",".join(f"[{i}, {i % 7}.5]" for i in range(size // 14)) + "]\n"), 64_000),
    "many signals": (lambda size: _model(more=f"signals = {json.dumps([f'w{i}' for i in range(size // 10)])}\n"), 128_000),
    "many signals with units": (lambda size: _model(more=f"signals = {json.dumps([f'w{i}' for i in range(size // 20)])}\n",
                                                   tail="[units]\n" + "".join(f'w{i} = "V"\n' for i in range(size // 20))), 128_000),
    "long model name": (lambda size: _model().replace('name = "m"', f'name = "m{"a" * size}"'), 250_000),
    "long signal name": (lambda size: _model(more=f'signals = ["w{"_" * size}x"]\n'), 250_000),
    "repeated quotes": (lambda size: _model("'a'" * (size // 3)), 250_000),
    "many poles": (lambda size: _model().replace("poles = [0.1, 0.1]", f"poles = {json.dumps([0.1] * (size // 5))}"), 64_000),
}
TABLE_FAMILIES: dict[str, Family] = {
    "digit run": (lambda size: "x,v\n0,1\n1," + "1" * size + "x\n", 120_000),
    "many rows": (lambda size: "x,v\n" + "".join(f"{i},{i % 9}.5\n" for i in range(size // 10)), 125_000),
    "many commas": (lambda size: "x,v\n0,1\n" + "," * size + "\n", 250_000),
    "repeated quotes": (lambda size: 'x,v\n0,1\n1,"' + '""' * (size // 2) + '"\n', 250_000),
    "unclosed quote": (lambda size: 'x,v\n0,1\n1,"' + "a," * (size // 2) + "\n", 1_000_000),
    "quoted rows": (lambda size: "x,v\n" + "".join(f'"{i}", "{i % 9}.5"\n' for i in range(size // 14)), 125_000),
}
LOG_FAMILIES: dict[str, Family] = {
    "digit run": (lambda size: "u,y\n1,2\n3," + "1" * size + "x\n", 120_000),
    "many rows": (lambda size: "u,y\n" + "".join(f"{i % 7},{i}\n" for i in range(size // 9)), 250_000),
    "wide header": (lambda size: ",".join(f"c{i}" for i in range(size // 7)) + ",u,y\n", 1_000_000),
    "many commas": (lambda size: "k,u,y\n" + "1,2,3\n" * 30 + "," * size + "\n", 1_000_000),
    "repeated quotes": (lambda size: "k,u,y\n" + "1,2,3\n" * 30 + '"' + '""' * (size // 2) + '",1,2\n', 250_000),
    "quoted rows": (lambda size: "note,u,y\n" + "".join(f'"a,""b"" {i}",{i % 3},{i}\n' for i in range(size // 20)), 125_000),
    "comments": (lambda size: "u,y\n" + "".join(f"# c {i}\n{i % 3},{i}\n" for i in range(size // 16)), 250_000),
    "long column name": (lambda size: "u" * size + ",u,y\n1,2,3\n", 120_000),
}
OPTION_FAMILIES: dict[str, tuple[Callable[[int], Callable[[], object]], int]] = {
    "--at digit run": (lambda size: lambda: options.number(options.operating_point("y=" + "1" * size + "x", "--at")["y"], "--at"), 1_000_000),
    "--at many pairs": (lambda size: lambda: options.operating_point(",".join(f"y{i}=1" for i in range(size // 6)), "--at"), 500_000),
    "--grid digit run": (lambda size: lambda: options.grid("y=" + "1" * size + "x:1:2,u=0:1:2"), 1_000_000),
    "--grid many commas": (lambda size: lambda: options.grid("," * size), 1_000_000),
    "--grid many colons": (lambda size: lambda: options.grid("y=" + ":" * size + ",u=0:1:2"), 1_000_000),
    "--param-spread digit run": (lambda size: lambda: options.spread("1" * size + "x%"), 1_000_000),
    "--sdp unclosed table": (lambda size: lambda: parse_sdp("a1=table(y[k-1], x=[" + "111," * (size // 4)), 1_000_000),
    "--sdp digit run": (lambda size: lambda: parse_sdp("a1=y[k-" + "1" * size + "x]"), 1_000_000),
    "--poles many commas": (lambda size: lambda: parse_poles("0.5," * (size // 4)), 1_000_000),
    "--poles digit run": (lambda size: lambda: parse_poles("1" * size + "x"), 1_000_000),
}
EXPRESSION_FAMILIES: dict[str, Family] = {
    "unclosed table list": (lambda size: "table(y[k-1], x=[" + "111," * (size // 4) + " v=[1,2])", 1_000_000),
    "inline table data": (lambda size: "table(y[k-1], x=[" + ",".join(map(str, range(size // 12))) + "], v=[" + ",".join(["2.5"] * (size // 12)) + "])", 64_000),
    "unclosed brackets": (lambda size: "(" * 150 + "[" * (size - 150), 1_000_000),
    "long name": (lambda size: "y" * size, 1_000_000),
}
FACTOR = 16  # the small input is 1/16 of the big one: linear growth gives x16, quadratic x256
# Measured linear readers grow up to x31 here on a loaded machine (a big input's objects leave the
# processor's caches, a dict of 80 000 keys costs more per key than one of 5 000); the old quadratic
# checks of the declared signals and of the [units] keys grew x129..x159 (the loader's fixed costs
# dilute the x256). The limit sits between.
LIMIT = 6 * FACTOR


def _cases(tmp_path: Path) -> dict[str, tuple[Callable[[int], Callable[[], object]], int]]:
    """Every reader and family: a maker of the call on an input of a given size, and the big size."""

    def written(text: str, name: str) -> Path:
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path

    def model(maker: Callable[[int], str]) -> Callable[[int], Callable[[], object]]:
        return lambda size: (lambda path: lambda: sdpgen.load_model(path))(written(maker(size), f"model_{size}.toml"))

    def table(maker: Callable[[int], str]) -> Callable[[int], Callable[[], object]]:
        return lambda size: (lambda name: lambda: read_table_file(str(tmp_path / "m.toml"), "model.b", name))(written(maker(size), f"t_{size}.csv").name)

    def log(maker: Callable[[int], str]) -> Callable[[int], Callable[[], object]]:
        return lambda size: (lambda path: lambda: read_log(path))(written(maker(size), f"log_{size}.csv"))

    def expression(maker: Callable[[int], str]) -> Callable[[int], Callable[[], object]]:
        return lambda size: (lambda text: lambda: parse_expression(text, "m.toml", "model.b"))(maker(size))

    cases = {}
    for prefix, families, wrap in (("model loader", MODEL_FAMILIES, model), ("table file", TABLE_FAMILIES, table),
                                   ("data log", LOG_FAMILIES, log), ("expression", EXPRESSION_FAMILIES, expression)):
        for family, (maker, big) in families.items():
            cases[f"{prefix}: {family}"] = (wrap(maker), big)
    for family, (make, big) in OPTION_FAMILIES.items():
        cases[f"option {family}"] = (make, big)
    return cases


class _TooSlow(Exception):
    """A timed call ran past its budget (a hang, such as exponential backtracking)."""


def _on_alarm(signum: int, frame: object) -> None:
    raise _TooSlow()


BUDGET = 10.0  # seconds a single timed call may take before it counts as a hang


def _best(call: Callable[[], object], runs: int) -> tuple[float, str]:
    """The shortest of ``runs`` timed calls, and the refusal it gave, if any.

    In the main thread an interval timer interrupts a call that runs past
    ``BUDGET`` (``re`` checks for signals while it backtracks), so that a
    hang fails the test instead of stopping the suite.
    """
    best, refusal = float("inf"), ""
    guarded = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGALRM, _on_alarm) if guarded else None
    try:
        for _ in range(runs):
            start = time.thread_time()
            if guarded:
                signal.setitimer(signal.ITIMER_REAL, BUDGET)
            try:
                call()
            except SdpgenError as exc:  # a refusal is a reader's answer too: it must come in linear time
                refusal = str(exc)
            except _TooSlow:
                return math.inf, f"no answer within {BUDGET:.0f} s"
            finally:
                if guarded:
                    signal.setitimer(signal.ITIMER_REAL, 0)
            best = min(best, time.thread_time() - start)
    finally:
        if guarded:
            signal.signal(signal.SIGALRM, previous)
    return best, refusal


def _growth(make: Callable[[int], Callable[[], object]], big: int) -> tuple[float, float, float, str]:
    """t(big) / t(big / FACTOR), each the best of 3 runs taken in turns (small, big, small, ...) so that
    a busy spell of the machine slows both alike, with the cyclic collector paused: its passes grow
    with every live object of the process (the test's own too), not with the reader's work."""
    small_call, big_call = make(big // FACTOR), make(big)
    small, large, refusal = math.inf, math.inf, ""
    gc.disable()
    try:
        for _ in range(3):
            small = min(small, _best(small_call, 1)[0])
            if math.isinf(small):
                return math.inf, small, math.inf, f"no answer within {BUDGET:.0f} s"
            took, refusal = _best(big_call, 1)
            large = min(large, took)
            if math.isinf(large):
                return math.inf, small, large, refusal
    finally:
        gc.enable()
    return large / max(small, 1e-6), small, large, refusal


def test_every_reader_takes_time_linear_in_its_input(tmp_path):
    (tmp_path / "m.toml").write_text("")  # the model file the table files are relative to
    slow = []
    for label, (make, big) in _cases(tmp_path).items():
        growth, small, large, refusal = _growth(make, big)
        if math.isinf(small) or math.isinf(large):
            slow.append(f"{label}: {big // FACTOR if math.isinf(small) else big} bytes: {refusal}")
            continue
        # the big input reaches the reader: not refused at the door (the model file's 1 MiB, for one), one short line
        assert "too large (expected at most" not in refusal and len(refusal) < 1000 and "\n" not in refusal, (label, refusal[:200])
        if growth > LIMIT:  # measured again before a verdict: a busy machine may have slowed one run
            growth, small, large, _ = _growth(make, big)
        if growth > LIMIT:
            slow.append(f"{label}: {big // FACTOR} -> {big} bytes took {small * 1e3:.2f} -> {large * 1e3:.1f} ms (x{growth:.0f}, linear is x{FACTOR})")
    assert not slow, "super-linear readers:\n" + "\n".join(slow)
