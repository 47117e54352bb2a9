"""The command line run as a user runs it, in a subprocess."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def sdpgen(*arguments: str, env: dict | None = None, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sdpgen.cli", *arguments],
        capture_output=True, text=True, env=env, cwd=cwd,
    )


def assert_one_line_error(result: subprocess.CompletedProcess, code: int, *fragments: str) -> None:
    assert result.returncode == code, (result.stdout, result.stderr)
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]


def sdpgen_cli(*arguments, cwd=None):
    return subprocess.run([sys.executable, "-m", "sdpgen.cli", *arguments], capture_output=True, text=True, cwd=cwd)
