"""verify's progress line: on a terminal only, after about two seconds, rewritten in place (a fake tty and clock)."""

from __future__ import annotations

import io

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
