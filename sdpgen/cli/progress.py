"""Progress of a long command (``verify``, ``verify --target``, ``identify``, ``validate``) on stderr:
only on a terminal, only after about two seconds, one line rewritten in place.

A stage that runs long without reporting (a compiler, an estimator) still shows: once the delay has
passed, a background ticker rewrites the line with the elapsed time every second, so a run is never
silent for more than :data:`PROGRESS_DELAY` seconds on a terminal.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import Callable, TextIO

__all__ = ["Progress", "PROGRESS_DELAY"]

PROGRESS_DELAY = 2.0  # seconds of silence before the first progress line
_INTERVAL = 0.25  # seconds between updates of the line by the run's own reports
_TICK = 1.0  # seconds between rewrites by the ticker while a stage reports nothing


def _is_terminal(stream: TextIO) -> bool:
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty and isatty())
    except (OSError, ValueError):  # a closed or detached stream is no terminal
        return False


class Progress:
    """A one-line progress report, rewritten in place (``\\r``), that a quick run never shows.

    Call it with each stage (and, for a stage that counts, ``done`` of ``total``); :meth:`close`
    (or leaving a ``with`` block) ends the line. Writes nothing unless the stream is a terminal.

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
        The command the line names: ``sdpgen: COMMAND: stage …`` (default ``"verify"``).
    unit : str, optional
        What ``done`` and ``total`` count when a report does not say (default ``samples``; empty: a bare count).
    ticker : bool, optional
        Keep rewriting the line (the elapsed time) from a background thread while a stage
        reports nothing (default: with the real clock only; a fake clock does not advance by itself).
    """

    def __init__(self, stream: TextIO | None = None, is_terminal: Callable[[TextIO], bool] | None = None,
                 clock: Callable[[], float] | None = None, delay: float | None = None, command: str = "verify",
                 ticker: bool | None = None, unit: str = "samples"):
        self.stream = sys.stderr if stream is None else stream
        self.enabled = (is_terminal or _is_terminal)(self.stream)
        self.clock = clock or time.monotonic
        self.delay = PROGRESS_DELAY if delay is None else delay
        self.command, self.default_unit = command, unit
        self.start = self.clock()
        self.last = -float("inf")
        self.shown = False
        self.stage, self.done, self.total, self.unit = "starting", 0, 0, unit
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        if self.enabled and (clock is None if ticker is None else ticker):
            self._thread = threading.Thread(target=self._tick, name="sdpgen-progress", daemon=True)
            self._thread.start()

    def __call__(self, stage: str, done: int = 0, total: int = 0, unit: str | None = None) -> None:
        """Report ``stage`` (with ``done`` of ``total`` ``unit`` when total > 0), throttled: the line is
        rewritten at most every quarter second, and always for the last of a count."""
        if not self.enabled:
            return
        with self._lock:
            self.stage, self.done, self.total = stage, done, total
            self.unit = self.default_unit if unit is None else unit
            now = self.clock()
            if now - self.start < self.delay or (now - self.last < _INTERVAL and done < total):
                return
            self._write(now)

    def _write(self, now: float) -> None:
        """Rewrite the line (the lock held)."""
        if self._stop.is_set():
            return
        self.last = now
        total = self.total
        unit = f" {self.unit}" if self.unit else ""
        count = f" {self.done}/{total}{unit} ({100 * self.done / total:.0f} %)" if total > 0 else ""
        self.stream.write(f"\r\033[Ksdpgen: {self.command}: {self.stage}{count}, {now - self.start:.0f} s")
        self.stream.flush()
        self.shown = True

    def _tick(self) -> None:
        """The ticker: after the delay, rewrite the line whenever the run has not for a second."""
        while not self._stop.wait(min(_TICK, max(0.05, self.delay - (self.clock() - self.start)))):
            with self._lock:
                now = self.clock()
                if now - self.start >= self.delay and now - self.last >= _TICK:
                    self._write(now)

    def close(self) -> None:
        """Stop the ticker and end the line, if one was written (what follows starts on its own line)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        with self._lock:
            if self.shown:
                self.stream.write("\n")
                self.stream.flush()
                self.shown = False

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
