"""Hardening item 2: whatever the parser accepts converts (SymPy, numeric, batched, C), or is refused with a stated limit.

Long chains of ``+ -`` and ``* /`` are one nesting level however long; other
nesting (parentheses, calls, signs, powers) is limited to ``MAX_DEPTH``.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import time

import numpy as np
import pytest
import sympy as sp

from sdpgen import SpecError, load_model
from sdpgen.design import symbolic_model
from sdpgen.expr import MAX_DEPTH, MAX_TEXT, compile_numeric, format_expression, parse_expression, signals_in, tables_in
from sdpgen.expr.parse import counted_length
from sdpgen.pipeline import generate
from sdpgen.sim.batch import perturbed_numeric


def write_model(tmp_path, b, a="0.5"):
    path = tmp_path / "model.toml"
    path.write_text(f'name = "t"\n[model]\nn = 1\ndelay = 1\na = [{json.dumps(a)}]\nb = {json.dumps(b)}\n[design]\npoles = [0.1, 0.2]\n')
    return path


def longest_chain(op: str, term: str, head: str) -> str:
    count = (MAX_TEXT - len(head)) // len(op + term)
    return head + (op + term) * count


CHAINS = {
    "493 terms": "2 " + "+ y[k-1] " * 493,
    "longest + chain": longest_chain("+", "1", "y[k-1]"),
    "longest - chain": longest_chain("-", "1", "y[k-1]"),
    "longest * chain": longest_chain("*", "1", "2+y[k-1]"),
    "longest / chain": longest_chain("/", "1", "2+y[k-1]"),
    "longest mixed chain": longest_chain("-y[k-1]/2+", "1", "3"),
}


def zero(name, lag):
    return 0.0


@pytest.mark.parametrize("label", list(CHAINS))
def test_long_chains_convert_and_generate(tmp_path, label):
    text = CHAINS[label]
    assert len(text) <= MAX_TEXT
    spec = load_model(write_model(tmp_path, text))
    tree = spec.model.b
    model = symbolic_model(spec)  # the SymPy conversion
    assert model.b.expression.free_symbols <= {sp.Symbol("y[k-1]", real=True)}
    value = compile_numeric(tree)(lambda name, lag: 0.25)
    assert math.isfinite(value)
    assert float(model.b.expression.subs(sp.Symbol("y[k-1]", real=True), 0.25)) == pytest.approx(value, rel=1e-9)
    batched = perturbed_numeric(tree, lambda: np.ones(3))(lambda name, lag: np.full(3, 0.25))
    assert np.allclose(batched, value)
    assert format_expression(tree)
    assert signals_in(tree) and tables_in(tree) == ()
    sources = generate(spec)
    assert "t_step" in sources.source


def test_493_term_sum_is_collected_by_sympy(tmp_path):
    spec = load_model(write_model(tmp_path, CHAINS["493 terms"]))
    y = sp.Symbol("y[k-1]", real=True)
    assert symbolic_model(spec).b.expression == 2 + 493 * y


def nested(depth: int) -> str:
    # depth levels of nesting of several kinds: calls, parentheses, signs, powers
    kinds = ["sin({})", "(1+{})", "-{}", "({})**1", "2*({}-1)"]
    text = "y[k-1]"
    for level in range(depth):
        text = kinds[level % len(kinds)].format(text)
    return "2 + 0*" + "(" + text + ")"


def test_deepest_nesting_accepted_converts_and_generates(tmp_path):
    deepest = None
    for depth in range(MAX_DEPTH, 0, -1):
        try:
            parse_expression(nested(depth), "m.toml", "model.b")
        except SpecError:
            continue
        deepest = depth
        break
    assert deepest is not None and deepest >= 0.7 * MAX_DEPTH
    with pytest.raises(SpecError, match="nested too deeply"):
        parse_expression(nested(deepest + 1), "m.toml", "model.b")
    spec = load_model(write_model(tmp_path, nested(deepest)))
    symbolic_model(spec)
    compile_numeric(spec.model.b)(zero)
    perturbed_numeric(spec.model.b, lambda: np.ones(2))(lambda name, lag: np.zeros(2))
    format_expression(spec.model.b)
    assert "t_step" in generate(spec).source


@pytest.mark.parametrize(
    "text",
    [
        "-" * 3000 + "y[k-1]",
        "y[k-1]" + "**1" * 2000,
        "sin(" * 150 + "y[k-1]" + ")" * 150,
        "(" * 250 + "y[k-1]" + ")" * 250,
        "2**" * 2000 + "1",
    ],
    ids=["signs", "powers", "calls", "parentheses", "constant powers"],
)
def test_too_deep_nesting_is_refused_with_the_limit(tmp_path, text):
    path = write_model(tmp_path, "2 + " + text)
    with pytest.raises(SpecError, match=re.escape(f"{path}: model.b: ") + r".*nested too deeply \(expected at most " + str(MAX_DEPTH)) as info:
        load_model(path)
    message = str(info.value)
    assert "\n" not in message and len(message) < 400, message


def test_error_quotes_only_an_excerpt_of_a_long_expression(tmp_path):
    text = "(" * 250 + "y[k-1]" + ")" * 250 + "+1" * 4000
    path = write_model(tmp_path, text)
    with pytest.raises(SpecError, match="invalid expression") as info:
        load_model(path)
    assert len(str(info.value)) < 400, str(info.value)
    path = write_model(tmp_path, "y[k-1] + foo(1)" + " + 1" * 2000)
    with pytest.raises(SpecError, match=r"invalid expression 'y\[k-1\] \+ foo\(1\)[^']*'\.\.\.: unknown function 'foo'") as info:
        load_model(path)
    assert len(str(info.value)) < 400


@pytest.mark.parametrize("text", ["'" + "a" * 5000 + "'", "a" * 5000, "a" * 5000 + "(1)"])
def test_long_bad_tokens_are_shortened(tmp_path, text):
    with pytest.raises(SpecError) as info:
        load_model(write_model(tmp_path, text))
    assert len(str(info.value)) < 400, str(info.value)


def test_short_chains_keep_their_written_order():
    tree = parse_expression("y[k-1] - 2 - y[k-2] + 3", "m.toml", "a", ("y", "u"))
    assert format_expression(tree) == "y[k-1] - 2 - y[k-2] + 3"


def test_long_chain_tree_is_shallow_and_exact():
    text = " - ".join(f"y[k-{i}]" for i in range(1, 600))
    tree = parse_expression(text, "m.toml", "a", ("y", "u"))
    lookup = lambda name, lag: float(lag) ** 1.5  # noqa: E731
    expected = lookup("y", 1) - sum(lookup("y", i) for i in range(2, 600))
    assert compile_numeric(tree)(lookup) == pytest.approx(expected, rel=1e-12)
    depth, stack = 0, [(tree, 1)]
    while stack:
        node, level = stack.pop()
        depth = max(depth, level)
        for child in getattr(node, "left", None), getattr(node, "right", None), getattr(node, "operand", None):
            if child is not None:
                stack.append((child, level + 1))
    assert depth <= 20


# Issue 22 item 1: the table-data pattern behind counted_length backtracked exponentially over an
# x=[...] list without its closing bracket (24 elements: over 60 s), before any length limit.
UNCLOSED_TABLE = "table(y[k-1], x=[" + "111," * 24 + " v=[1,2])"


def test_an_unclosed_table_list_is_refused_at_once_through_the_cli(tmp_path):
    path = write_model(tmp_path, UNCLOSED_TABLE)
    assert len(path.read_bytes()) < 260  # the 209-byte file of the issue, give or take the name
    command = [sys.executable, "-m", "sdpgen.cli", "generate", "--list-files", str(path)]
    try:
        result = subprocess.run(command, capture_output=True, text=True, timeout=30)
    except subprocess.TimeoutExpired:
        pytest.fail("a 24-element unclosed x=[...] list hangs the model loader")
    assert result.returncode == 2, result.stderr
    assert "model.b: invalid expression" in result.stderr and "Traceback" not in result.stderr


@pytest.mark.parametrize("count", [24, 1000, 100_000])
def test_counted_length_of_unclosed_lists_is_immediate(count):
    text = "table(y[k-1], x=[" + "111," * count + " v=[1,2])"
    start = time.perf_counter()
    assert counted_length(text) == len(text) - len("1,2")  # the v list is data, the unclosed x list is not
    assert time.perf_counter() - start < 1.0


@pytest.mark.parametrize(
    ("text", "data"),
    [
        ("table(y[k-1], x=[1, 2.5, -3e-2], v=[4,5,6])", ["1, 2.5, -3e-2", "4,5,6"]),
        ("table(y[k-1], x=[ 1 , 2 , ], v = [ ])", [" 1 , 2 , ", " "]),
        ("table(y[k-1], x=[1,,2], v=[1,2])", ["1,2"]),  # not a list of numbers: counted
        ("table(y[k-1], x=[,], v=[.5, 3.])", [".5, 3."]),
        ("table(y[k-1], xx=[1,2], v=[1,2])", ["1,2"]),  # xx is not a key
        ("2*x[k-1]", []),
    ],
)
def test_counted_length_leaves_out_exactly_the_inline_numbers(text, data):
    assert counted_length(text) == len(text) - sum(len(part) for part in data)
