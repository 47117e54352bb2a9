"""Progress of a long ``sdpgen verify`` on stderr: only on a terminal, only after about two seconds."""

from __future__ import annotations

import sys
import time
from typing import Callable, TextIO

__all__ = ["Progress", "PROGRESS_DELAY"]

PROGRESS_DELAY = 2.0  # seconds of silence before the first progress line
_INTERVAL = 0.25  # seconds between updates of the line


def _is_terminal(stream: TextIO) -> bool:
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


class Progress:
    """A one-line progress report, rewritten in place (``\\r``), that a quick run never shows.

    Parameters
    ----------
    stream : file, optional
        Where to write (default: ``sys.stderr``).
    is_terminal : callable, optional
        ``is_terminal(stream)``: whether to report at all (default: ``stream.isatty()``);
        tests inject a fake one.
    clock : callable, optional
        Seconds, monotonic (default: ``time.monotonic``).
    delay : float, optional
        Nothing is written before this many seconds have passed (default: PROGRESS_DELAY).
    command : str, optional
        The command the line names (default ``verify``).
    unit : str, optional
        What ``done`` and ``total`` count (default ``samples``; empty: a bare count).
    """

    def __init__(self, stream: TextIO | None = None, is_terminal: Callable[[TextIO], bool] | None = None,
                 clock: Callable[[], float] | None = None, delay: float | None = None, *, command: str = "verify",
                 unit: str = "samples"):
        self.command, self.unit = command, unit
        self.stream = sys.stderr if stream is None else stream
        self.enabled = (is_terminal or _is_terminal)(self.stream)
        self.clock = clock or time.monotonic
        self.delay = PROGRESS_DELAY if delay is None else delay
        self.start = self.clock()
        self.last = -float("inf")
        self.shown = False

    def __call__(self, stage: str, done: int = 0, total: int = 0) -> None:
        """Report ``stage`` (with ``done`` of ``total`` samples when total > 0), throttled."""
        if not self.enabled:
            return
        now = self.clock()
        elapsed = now - self.start
        if elapsed < self.delay or (now - self.last < _INTERVAL and done < total):
            return
        self.last = now
        unit = f" {self.unit}" if self.unit else ""
        count = f" {done}/{total}{unit} ({100 * done / total:.0f} %)" if total > 0 else ""
        self.stream.write(f"\r\033[Ksdpgen: {self.command}: {stage}{count}, {elapsed:.0f} s")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        """End the line, if one was written (the report that follows starts on its own line)."""
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()
            self.shown = False
