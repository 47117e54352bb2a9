"""Running an external tool (the C compiler, binutils, frama-c) from a build directory.

The compile stage, the target's firmware and host builds and ``prove`` all run
their tools through :func:`run_tool`, so a tool that is missing, hangs or fails
is always one :class:`~sdpgen.errors.BuildError` line: the command as a shell
would read it, then what went wrong, quoting the tool's own first lines
(:func:`quoted_lines`).
"""

from __future__ import annotations

import shlex
import subprocess
from pathlib import Path
from typing import Mapping, Sequence

from ..errors import BuildError

__all__ = ["QUOTED_LINES", "quoted_lines", "run_tool"]

#: Lines of a tool's output quoted in a BuildError: enough for the first error and its context.
QUOTED_LINES = 8


def quoted_lines(text: str, *, last: bool = False) -> str:
    """Up to :data:`QUOTED_LINES` non-blank lines of ``text`` joined by ``" | "`` (one line for a message).

    Parameters
    ----------
    text : str
        A tool's output.
    last : bool
        Quote the last lines instead of the first (frama-c ends with its reason).

    Returns
    -------
    str
        The lines, or ``"(no output)"`` when there is none.
    """
    lines = [line for line in text.strip().splitlines() if line.strip()]
    return " | ".join(lines[-QUOTED_LINES:] if last else lines[:QUOTED_LINES]) or "(no output)"


def run_tool(
    command: Sequence[str], cwd: Path, *, tool: str = "", env: Mapping[str, str] | None = None,
    timeout: float | None = None, check: bool = True,
) -> subprocess.CompletedProcess[str]:
    """Run ``command`` in ``cwd`` with its output captured as text.

    Parameters
    ----------
    command : sequence of str
        The program and its arguments (never through a shell).
    cwd : pathlib.Path
        The build directory it runs in.
    tool : str
        What the messages call the program ("the compiler", "frama-c"); empty: nothing.
    env : mapping, optional
        The environment (default: this process's).
    timeout : float, optional
        Seconds after which a run that has not finished is a failure of the tool.
    check : bool
        Raise when the exit code is not 0 (else the caller judges the result).

    Returns
    -------
    subprocess.CompletedProcess
        With ``stdout`` and ``stderr`` as text.

    Raises
    ------
    BuildError
        ``COMMAND: cannot run [TOOL] (reason)`` if it cannot be started,
        ``COMMAND: TOOL did not finish within T s`` after ``timeout``, and with
        ``check`` ``COMMAND: failed with exit code N: first lines`` (stderr, then stdout).
    """
    shown = shlex.join(command)
    try:
        result = subprocess.run(list(command), cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False)
    except OSError as exc:
        raise BuildError(f"{shown}: cannot run{' ' + tool if tool else ''} ({exc.strerror or exc})") from None
    except subprocess.TimeoutExpired:
        raise BuildError(f"{shown}: {tool or 'the tool'} did not finish within {timeout:g} s") from None
    if check and result.returncode != 0:
        raise BuildError(f"{shown}: failed with exit code {result.returncode}: {quoted_lines(result.stderr + result.stdout)}")
    return result
