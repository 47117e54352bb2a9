"""The progress line of long commands (verify, verify --target; identify and validate reuse it): on a terminal
only, after about two seconds, rewritten in place (a fake tty and clock), and kept alive by a ticker while a
stage reports nothing (a real clock, a pseudo-terminal)."""

from __future__ import annotations

import io
import os
import pty
import threading
import time

import pytest

from sdpgen.cli.progress import PROGRESS_DELAY, Progress


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def progress(terminal: bool):
    stream, clock = io.StringIO(), Clock()
    return Progress(stream, is_terminal=lambda s: terminal and s is stream, clock=clock), stream, clock


def test_nothing_on_a_stream_that_is_not_a_terminal():
    report, stream, clock = progress(terminal=False)
    clock.now += 60
    report("closed loop", 10, 20)
    report.close()
    assert stream.getvalue() == ""


def test_nothing_in_the_first_two_seconds():
    report, stream, clock = progress(terminal=True)
    assert PROGRESS_DELAY == pytest.approx(2.0)
    report("building the controller")
    clock.now += 1.9
    report("closed loop", 1024, 4096)
    report.close()
    assert stream.getvalue() == ""


def test_a_long_run_shows_its_stage_and_samples_on_one_line():
    report, stream, clock = progress(terminal=True)
    clock.now += 2.5
    report("closed loop", 1024, 4096)
    clock.now += 0.1
    report("closed loop", 2048, 4096)  # throttled: a quarter second between updates
    clock.now += 0.5
    report("closed loop", 4096, 4096)
    report("replaying the run on the reference controller")
    report.close()
    text = stream.getvalue()
    assert text.count("\r") == 3 and text.endswith("\n") and text.count("\n") == 1
    assert "sdpgen: verify: closed loop 1024/4096 samples (25 %), 2 s" in text
    assert "2048/4096" not in text and "closed loop 4096/4096 samples (100 %), 3 s" in text
    assert "replaying the run on the reference controller, 3 s" in text


# ---------------------------------------------------------------- issue 22: other commands, the ticker, a real terminal


def test_other_commands_and_units_name_themselves():
    stream, clock = io.StringIO(), Clock()
    with Progress(stream, is_terminal=lambda s: True, clock=clock, delay=0.0, command="identify") as progress:
        progress("searching the structure", 3, 12, unit="candidates")
    assert stream.getvalue() == "\r\033[Ksdpgen: identify: searching the structure 3/12 candidates (25 %), 0 s\n"


def test_not_a_terminal_writes_nothing_and_starts_no_thread():
    stream = io.StringIO()  # isatty() is False
    before = threading.active_count()
    with Progress(stream, delay=0.0) as progress:
        assert threading.active_count() == before
        progress("closed loop", 200, 200)
    assert stream.getvalue() == ""


def test_a_stage_that_reports_nothing_still_shows_after_the_delay():
    # a compiler or an estimator that runs for seconds without a callback: the ticker rewrites the line
    stream = io.StringIO()
    with Progress(stream, is_terminal=lambda s: True, delay=0.2) as progress:
        progress("cross-compiling for cortex-m4f (-Os) and building the host driver")
        time.sleep(1.5)
        shown = stream.getvalue()
    assert "sdpgen: verify: cross-compiling for cortex-m4f (-Os) and building the host driver, " in shown
    assert stream.getvalue().endswith("\n") and stream.getvalue().count("\n") == 1


def test_a_pty_is_a_terminal():
    # the real check, as a user's terminal gives it: a pseudo-terminal's end is a tty, a pipe is not
    leader, follower = pty.openpty()
    try:
        with os.fdopen(follower, "w", closefd=False) as terminal, Progress(terminal, delay=0.0, ticker=False) as progress:
            assert progress.enabled
            progress("closed loop", 10, 10)
        assert b"sdpgen: verify: closed loop 10/10 samples (100 %)" in os.read(leader, 4096)
    finally:
        os.close(leader)
        os.close(follower)
    read, write = os.pipe()
    with os.fdopen(write, "w") as pipe:
        assert not Progress(pipe, delay=0.0, ticker=False).enabled
    os.close(read)
