"""Concurrent writers through the command line: worker processes that run ``sdpgen`` commands in lock-step rounds.

Each worker runs its command once per round between two waits on a shared
barrier, so every round's writers start together and the parent, the last
party of the barrier, looks at the output folder between rounds while no
writer runs. The commands run in ``sdpgen.cli.main`` of the worker's own
process (the console script without a Python start-up per round).
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import multiprocessing
from pathlib import Path
from typing import Callable, Sequence

BARRIER_TIMEOUT_SECONDS = 120.0


def worker(barrier, arguments: Sequence[str], rounds: int, failures) -> None:
    """Run ``sdpgen ARGUMENTS`` once in each of ``rounds`` rounds; a non-zero exit is put on ``failures``."""
    from sdpgen.cli import main

    for round_number in range(rounds):
        barrier.wait(BARRIER_TIMEOUT_SECONDS)
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(list(arguments))
        if code != 0:
            failures.put(f"round {round_number}: sdpgen {' '.join(arguments)}: exit {code}: {err.getvalue().strip()}")
        barrier.wait(BARRIER_TIMEOUT_SECONDS)


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def run_rounds(commands: Sequence[Sequence[str]], rounds: int, check: Callable[[], list[str]]) -> tuple[list[str], list[str]]:
    """Run every command in its own process, all at once, ``rounds`` times; ``check()`` after each round.

    Returns the failures the workers reported (a command that did not exit 0)
    and the problems ``check`` found, each prefixed with its round.
    """
    problems: list[str] = []
    context = multiprocessing.get_context("spawn")  # no fork of the test process (threads, open files)
    barrier = context.Barrier(len(commands) + 1)
    failures = context.Queue()
    processes = [context.Process(target=worker, args=(barrier, list(command), rounds, failures)) for command in commands]
    for process in processes:
        process.start()
    try:
        for round_number in range(rounds):
            barrier.wait(BARRIER_TIMEOUT_SECONDS)  # the writers start
            barrier.wait(BARRIER_TIMEOUT_SECONDS)  # the writers are done
            problems += [f"round {round_number}: {problem}" for problem in check()]
    except BaseException:
        barrier.abort()
        raise
    finally:
        for process in processes:
            process.join(BARRIER_TIMEOUT_SECONDS)
            if process.is_alive():
                process.kill()
    reported = []
    while not failures.empty():
        reported.append(failures.get())
    return reported, problems
