"""Concurrent writers of one group into one folder, through the command line: each round ends with one writer's complete group.

Two models share the name ``twin`` (different poles, so different ``twin.h``
and ``twin.c``); in every round one process generates each into the same
folder at the same moment, and the folder must then hold the pair of one of
them, byte for byte, and nothing else (no temporary, backup or lock file).
The slow variant adds ``simulate --csv --plot`` (a trace and its figure) and
``identify -o --plot`` (a model file and its figure) writers of two runs each
into the same folder, over more rounds. ``SDPGEN_STRESS_ROUNDS`` sets the rounds of either (say 100
to measure how often a writer without the folder lock mixes two pairs: 3 of
100 rounds of the fast variant did).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from tests.helpers.cli import sdpgen
from tests.helpers.stress import digest, run_rounds

TWIN = """format = 1
name = "twin"

[model]
n = 1
delay = 1
a = ["-0.8 + 0.1*tanh(y[k-1])"]
b = "0.5"

[design]
poles = [{pole}, {pole}]

[simulation]
steps = 60
"""


def _models(folder: Path) -> list[Path]:
    paths = []
    for label, pole in (("a", 0.5), ("b", 0.6)):
        path = folder / f"twin_{label}.toml"
        path.write_text(TWIN.format(pole=pole))
        paths.append(path)
    return paths


def _logs(folder: Path) -> list[Path]:
    """Two records of one first-order plant, different inputs: identify finds two different models."""
    paths = []
    for seed in (1, 2):
        rng = np.random.default_rng(seed)
        u = np.repeat(rng.uniform(-1.0, 1.0, 31), 10)[:300]
        y = np.zeros(300)
        for k in range(1, 300):
            y[k] = 0.8 * y[k - 1] + 0.5 * u[k - 1] + 0.001 * rng.standard_normal()
        path = folder / f"log_{seed}.csv"
        path.write_text("u,y\n" + "".join(f"{a:.17g},{b:.17g}\n" for a, b in zip(u, y)))
        paths.append(path)
    return paths


def _group(make_command, inputs, names, shared: Path, scratch: Path):
    """The commands writing ``names`` into ``shared`` and the digests of each one's group, from a run alone."""
    commands, expected = [], set()
    for index, source in enumerate(inputs):
        alone = scratch / f"{names[0]}_{index}"
        alone.mkdir()
        result = sdpgen(*make_command(source, alone))
        assert result.returncode == 0, result.stderr
        expected.add(tuple(digest(alone / name) for name in names))
        commands.append(make_command(source, shared))
    assert len(expected) == len(inputs), "the writers must write different files, or a mix would not show"
    return commands, names, expected


def _stress(tmp_path: Path, rounds: int, heavy: bool) -> None:
    shared, scratch = tmp_path / "shared", tmp_path / "alone"
    shared.mkdir()
    scratch.mkdir()
    models = _models(tmp_path)
    groups = [_group(lambda model, out: ("generate", str(model), "-o", str(out)), models, ("twin.h", "twin.c"), shared, scratch)]
    if heavy:
        groups.append(_group(lambda model, out: ("simulate", str(model), "--csv", str(out / "twin.csv"), "--plot", str(out / "twin.png")),
                             models, ("twin.csv", "twin.png"), shared, scratch))
        groups.append(_group(lambda log, out: ("identify", str(log), "-o", str(out / "found.toml"), "--plot", str(out / "found.png"),
                                               "--n", "1", "--delay", "1"), _logs(tmp_path), ("found.toml", "found.png"), shared, scratch))
    every_name = sorted(name for _, names, _ in groups for name in names)

    def check() -> list[str]:
        problems = []
        present = sorted(os.listdir(shared))
        if present != every_name:
            problems.append(f"the folder holds {present}, expected {every_name}")
        for _, names, expected in groups:
            found = tuple(digest(shared / name) if (shared / name).exists() else "missing" for name in names)
            if found not in expected:
                problems.append(f"{' + '.join(names)} are not one writer's group: {found} (expected one of {sorted(expected)})")
        return problems

    failures, problems = run_rounds([command for commands, _, _ in groups for command in commands], rounds, check)
    assert failures == [], failures
    assert problems == [], f"{len(problems)} problems in {rounds} rounds: {problems[:5]}"


def test_two_generates_of_one_name_into_one_folder_leave_one_complete_pair(tmp_path):
    _stress(tmp_path, rounds=int(os.environ.get("SDPGEN_STRESS_ROUNDS", "8")), heavy=False)


@pytest.mark.slow
def test_many_concurrent_writers_of_groups_into_one_folder_leave_complete_groups(tmp_path):
    _stress(tmp_path, rounds=int(os.environ.get("SDPGEN_STRESS_ROUNDS", "12")), heavy=True)
