"""The MISRA C:2012 report (examples/assurance/misra.py): it runs, and its data covers every guideline reported."""

from __future__ import annotations

import re
import sys
from collections import Counter
from pathlib import Path

import pytest

from tests.conftest import GENERATED, ROOT, require

sys.path.insert(0, str(ROOT / "examples" / "assurance"))

import misra  # noqa: E402

ADDON = Path("/usr/lib/x86_64-linux-gnu/cppcheck/addons/misra.py")


def test_the_report_runs_and_every_reported_guideline_has_a_category(tmp_path):
    cppcheck = require("cppcheck")
    sources = [GENERATED / "paper_example.c", GENERATED / "paper_example_q.c", GENERATED / "identified_tables.c"]
    counts = misra.violations(sources, cppcheck)
    assert counts, "the misra addon reported nothing: it did not run"
    known = misra.categories()
    reported = {rule for _, rule in counts}
    assert reported <= set(known), reported - set(known)
    output = tmp_path / "misra.md"
    assert misra.main(["--output", str(output), *map(str, sources)]) == 0  # no unjustified deviation
    text = output.read_text()
    for rule in reported:
        total = sum(count for (_, other), count in counts.items() if other == rule)
        assert re.search(rf"^\| {re.escape(rule)} \| {known[rule]} \| {total} \|", text, re.MULTILINE), rule


def test_the_data_covers_every_guideline_the_addon_checks():
    require("cppcheck")
    addon = ADDON if ADDON.exists() else next(Path("/usr").glob("**/cppcheck/addons/misra.py"), None)
    if addon is None:
        pytest.skip("cppcheck's misra addon not found")
    checked = {f"{major}.{minor}" for major, minor in re.findall(r"def misra_(\d+)_(\d+)\b", addon.read_text())}
    assert checked and checked <= set(misra.categories()), sorted(checked - set(misra.categories()))


def test_a_required_guideline_without_justification_is_a_problem():
    known = misra.categories()
    assert {known["9.1"], known["10.1"], known["12.1"]} == {"mandatory", "required", "advisory"}
    counts = Counter({("x.c", "17.7"): 2, ("x.c", "12.1"): 5, ("x.c", "10.1"): 1})
    text, problems = misra.report(counts, ["x.c"], known, "cppcheck")
    assert problems == ["17.7 (required): violated without a justification"]
    assert "| 12.1 | advisory | 5 |" in text and "**not justified**" in text
    _, unknown = misra.report(Counter({("x.c", "99.1"): 1}), ["x.c"], known, "cppcheck")
    assert unknown and "99.1" in unknown[0]
