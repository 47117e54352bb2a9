"""The command line as a user runs it.

:func:`sdpgen` runs ``main()`` in this process (the exit code, stdout and
stderr the console script would give, without a Python start-up per call);
with ``env`` it starts a fresh process instead, since the environment (such
as ``CC``) and a fresh build cache are what such a test is about.
:func:`sdpgen_process` always starts the console's module in a subprocess.
"""

from __future__ import annotations

import io
import os
import subprocess
import sys
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path


def sdpgen_process(*arguments: str, env: dict | None = None, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sdpgen.cli", *arguments], capture_output=True, text=True, env=env, cwd=cwd)


def sdpgen(*arguments: str, env: dict | None = None, cwd: Path | None = None) -> subprocess.CompletedProcess:
    if env is not None:
        return sdpgen_process(*arguments, env=env, cwd=cwd)
    from sdpgen.cli import main

    out, err = io.StringIO(), io.StringIO()
    here = os.getcwd()
    try:
        if cwd is not None:
            os.chdir(cwd)
        with redirect_stdout(out), redirect_stderr(err):
            try:
                code = main(list(arguments))
            except SystemExit as exc:  # argparse: usage errors (2), --help and --version (0)
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    finally:
        os.chdir(here)
    return subprocess.CompletedProcess(["sdpgen", *arguments], code, out.getvalue(), err.getvalue())


def assert_one_line_error(result: subprocess.CompletedProcess, code: int, *fragments: str) -> None:
    assert result.returncode == code, (result.stdout, result.stderr)
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]


def sdpgen_cli(*arguments, cwd=None):
    return sdpgen(*arguments, cwd=cwd)
