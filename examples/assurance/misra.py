"""MISRA C:2012 report of the generated code with cppcheck's misra addon (``make misra``).

Runs ``cppcheck --addon=misra`` on every ``generated/*.c`` (with its header),
counts the violations per guideline, and writes ``docs/misra.md``: each
guideline violated, its category (mandatory, required or advisory, from
``misra_c2012.csv`` beside this script: numbers and categories only, no rule
texts) and its count per file, then the deviations: every violated mandatory
or required guideline with its justification (kept below). Exits 1 when a
reported guideline is missing from the data file, or a mandatory or required
one has no justification.

Usage: ``python examples/assurance/misra.py [--output docs/misra.md] [SOURCE.c ...]``
"""

from __future__ import annotations

import argparse
import csv
import re
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

from sdpgen.writer import write_text

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
CATEGORIES = HERE / "misra_c2012.csv"
ADDON = "misra"
_REPORTED = re.compile(r"^(?P<file>[^\t]+)\t(?P<line>\d+)\tmisra-c2012-(?P<rule>(?:Dir )?\d+\.\d+)$")

# The deviations from required (or mandatory) guidelines, each with its justification.
JUSTIFICATIONS = {
    "2.2": (
        "The closed-loop gain D(1) multiplies (r - y) in the control law even where it is exactly 1 (a deadbeat "
        "design prints `1*(r - y)`): an operation without effect, kept so that the law has one form for every "
        "design. Compilers fold it; it changes no value."
    ),
    "10.1": (
        "Shifts of signed 64-bit intermediates in the fixed-point build (`NAME_down`, `NAME_lookup`): Q-format "
        "arithmetic is signed by nature. A right shift is only applied to a non-negative value (a negative one is "
        "shifted as `~(~x >> n)`), a left shift only to a non-negative one, and `sdpgen prove` shows with Frama-C "
        "EVA, for every input, that no shift of a negative value and no overflow occurs (EVA raises an alarm on "
        "either; see docs/proofs.md)."
    ),
    "10.3": (
        "An integer constant in a floating-point expression (`1 - a1_k3`), as SymPy prints exact integers: the "
        "usual arithmetic conversions convert it exactly (the printer writes only integers far below 2^24), so "
        "no value changes."
    ),
}


def categories(path: Path = CATEGORIES) -> dict[str, str]:
    """Guideline number -> category, from the data file (``#`` lines are comments)."""
    rows = [line for line in path.read_text(encoding="utf-8").splitlines() if line and not line.startswith("#")]
    return {row["guideline"]: row["category"] for row in csv.DictReader(rows)}


def violations(sources: list[Path], cppcheck: str = "cppcheck") -> Counter:
    """(file name, guideline) -> count of the misra addon's reports on ``sources`` (each with its header)."""
    with tempfile.TemporaryDirectory(prefix="sdpgen-misra-") as temporary:
        folder = Path(temporary)
        for source in sources:
            shutil.copy(source, folder / source.name)
            header = source.with_suffix(".h")
            if header.exists():
                shutil.copy(header, folder / header.name)
        command = [
            cppcheck, f"--addon={ADDON}", "--std=c99", "--quiet", "--suppress=missingIncludeSystem", "-I.",
            "--template={file}\t{line}\t{id}", *sorted(source.name for source in sources),
        ]
        completed = subprocess.run(command, cwd=folder, capture_output=True, text=True, check=False)
    counts: Counter = Counter()
    for line in (completed.stdout + completed.stderr).splitlines():
        match = _REPORTED.match(line.strip())
        if match:
            counts[(Path(match["file"]).name, match["rule"])] += 1
    if completed.returncode != 0 and not counts:
        raise RuntimeError(f"{' '.join(command)}: exit {completed.returncode}: {completed.stderr.strip()[:300]}")
    return counts


def _version(cppcheck: str) -> str:
    return subprocess.run([cppcheck, "--version"], capture_output=True, text=True, check=False).stdout.strip() or "cppcheck"


def _key(rule: str) -> tuple[int, ...]:
    return tuple(int(part) for part in re.findall(r"\d+", rule))


def report(counts: Counter, files: list[str], known: dict[str, str], version: str) -> tuple[str, list[str]]:
    """The text of docs/misra.md and the problems (unknown guidelines, unjustified deviations)."""
    rules = sorted({rule for _, rule in counts}, key=_key)
    problems = [f"{rule}: not in {CATEGORIES.name}" for rule in rules if rule not in known]
    lines = [
        "# MISRA C:2012 report of the generated code", "",
        f"Written by `make misra` (`examples/assurance/misra.py`) from a real run of {version}'s misra addon "
        f"(`cppcheck --addon=misra --std=c99`) on the {len(files)} generated controllers in `generated/`. "
        "Categories from the published MISRA C:2012 guideline list (numbers and categories only, "
        "`examples/assurance/misra_c2012.csv`; the rule texts are MISRA's and not reproduced).", "",
        "| guideline | category | violations | files |", "|---|---|---|---|",
    ]
    for rule in rules:
        total = sum(count for (_, other), count in counts.items() if other == rule)
        where = sorted({name for name, other in counts if other == rule})
        lines.append(f"| {rule} | {known.get(rule, '**unknown**')} | {total} | {', '.join(f'`{name}`' for name in where) if len(where) <= 3 else f'{len(where)} files'} |")
    by_category = Counter()
    for (_, rule), count in counts.items():
        by_category[known.get(rule, "unknown")] += count
    lines += ["", "Totals: " + ", ".join(f"{by_category[c]} {c}" for c in ("mandatory", "required", "advisory")) + ".", ""]
    lines += ["## Deviations (mandatory and required guidelines)", ""]
    deviations = [rule for rule in rules if known.get(rule) in ("mandatory", "required")]
    if not deviations:
        lines.append("None: no mandatory or required guideline is violated.")
    for rule in deviations:
        justification = JUSTIFICATIONS.get(rule)
        if justification is None:
            problems.append(f"{rule} ({known[rule]}): violated without a justification")
            justification = "**not justified**"
        lines.append(f"* **{rule}** ({known[rule]}): {justification}")
    lines += ["", "The advisory guidelines violated are the generated code's style (e.g. 12.1 operator precedence "
              "written without extra parentheses, 15.5 early returns, 19.2 the union of the IEEE bit tests, "
              "see [c-api.md](c-api.md#finite-math-safety)); they need no formal deviation.", ""]
    return "\n".join(lines), problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", default=str(ROOT / "docs" / "misra.md"))
    parser.add_argument("--cppcheck", default="cppcheck")
    parser.add_argument("sources", nargs="*", help="C sources (default: generated/*.c)")
    arguments = parser.parse_args(argv)
    cppcheck = shutil.which(arguments.cppcheck)
    if cppcheck is None:
        print(f"misra.py: error: {arguments.cppcheck}: not found", file=sys.stderr)
        return 2
    sources = [Path(path) for path in arguments.sources] or sorted((ROOT / "generated").glob("*.c"))
    counts = violations(sources, cppcheck)
    text, problems = report(counts, [source.name for source in sources], categories(), _version(cppcheck))
    print(f"wrote {write_text(arguments.output, text)}")
    for problem in problems:
        print(f"misra.py: error: {problem}", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
