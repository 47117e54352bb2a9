"""The one runner of external tools (sdpgen.compile.tools): its messages, and that the compile stage, the target and prove use it."""

from __future__ import annotations

import os
import shlex
import stat
import sys
from pathlib import Path

import pytest

import sdpgen
from sdpgen.compile import QUOTED_LINES, quoted_lines, run_tool
from sdpgen.errors import BuildError
from sdpgen.prove import controller_sources, prove_sources
from sdpgen.target.firmware import cross_compiler_version

from tests.conftest import EXAMPLES

# A tool that writes ten numbered lines to stderr, a blank line and two to stdout, then exits 3.
NOISY = "import sys\nfor i in range(10): print(f'error {i}', file=sys.stderr)\nprint()\nprint('out 0'); print('out 1'); sys.exit(3)"


def fake_tool(folder: Path, name: str, script: str) -> Path:
    """An executable ``folder/name`` that runs ``script`` with this Python."""
    path = folder / name
    path.write_text(f"#!{sys.executable}\n{script}\n", encoding="utf-8")
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return path


def test_a_run_returns_the_output(tmp_path):
    result = run_tool([sys.executable, "-c", "import os; print(os.getcwd()); print('to stderr', file=__import__('sys').stderr)"], tmp_path)
    assert result.returncode == 0
    assert Path(result.stdout.strip()).resolve() == tmp_path.resolve() and result.stderr == "to stderr\n"


def test_a_failure_quotes_the_command_and_the_first_lines_stderr_first(tmp_path):
    command = [sys.executable, "-c", NOISY]
    with pytest.raises(BuildError) as info:
        run_tool(command, tmp_path)
    expected = " | ".join(f"error {i}" for i in range(QUOTED_LINES))
    assert str(info.value) == f"{shlex.join(command)}: failed with exit code 3: {expected}"
    assert QUOTED_LINES == 8


def test_without_check_the_caller_judges_the_exit_code(tmp_path):
    result = run_tool([sys.executable, "-c", NOISY], tmp_path, check=False)
    assert result.returncode == 3 and result.stdout == "\nout 0\nout 1\n"


def test_a_missing_program_is_a_build_error_naming_it(tmp_path):
    with pytest.raises(BuildError, match=r"^/nonexistent/cc -c x\.c: cannot run \(No such file or directory\)$"):
        run_tool(["/nonexistent/cc", "-c", "x.c"], tmp_path)
    with pytest.raises(BuildError, match=r"^/nonexistent/cc: cannot run the compiler \(No such file or directory\)$"):
        run_tool(["/nonexistent/cc"], tmp_path, tool="the compiler")


def test_a_run_past_its_timeout_is_a_failure_of_the_tool(tmp_path):
    command = [sys.executable, "-c", "import time; time.sleep(30)"]
    with pytest.raises(BuildError) as info:
        run_tool(command, tmp_path, tool="frama-c", timeout=0.5)
    assert str(info.value) == f"{shlex.join(command)}: frama-c did not finish within 0.5 s"


def test_the_environment_is_the_callers(tmp_path):
    result = run_tool([sys.executable, "-c", "import os; print(os.environ['SDPGEN_PROBE'])"], tmp_path, env={**os.environ, "SDPGEN_PROBE": "seen"})
    assert result.stdout == "seen\n"


def test_quoted_lines():
    text = "\n  first\n\n second\n" + "".join(f"line {i}\n" for i in range(10)) + "   \n"
    assert quoted_lines(text) == "first |  second | " + " | ".join(f"line {i}" for i in range(6))
    assert quoted_lines(text, last=True) == " | ".join(f"line {i}" for i in range(2, 10))
    assert quoted_lines(" \n\n") == "(no output)" == quoted_lines("", last=True)


# ---------------------------------------------------------------- its users


def test_the_cross_toolchain_fails_through_it(tmp_path, monkeypatch):
    fake_tool(tmp_path, "arm-none-eabi-gcc", NOISY)
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(BuildError) as info:
        cross_compiler_version()
    assert str(info.value) == "arm-none-eabi-gcc --version: failed with exit code 3: " + " | ".join(f"error {i}" for i in range(8))
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    with pytest.raises(BuildError, match=r"^arm-none-eabi-gcc --version: cannot run \("):
        cross_compiler_version()


def test_prove_quotes_the_last_lines_of_a_failed_frama_c(tmp_path, monkeypatch):
    # frama-c states its reason at the end of its log (stdout, then stderr)
    (tmp_path / "bin").mkdir()
    frama_c = fake_tool(tmp_path / "bin", "frama-c", NOISY)
    monkeypatch.setenv("PATH", str(frama_c.parent))
    routine, sources = controller_sources(sdpgen.load_model(EXAMPLES / "paper_example.toml"))
    with pytest.raises(BuildError) as info:
        prove_sources(routine, sources, "double", workdir=tmp_path / "build")
    message = str(info.value)
    assert message.startswith(f"{frama_c} -eva ") and "\n" not in message
    assert message.endswith(": frama-c failed (exit 3): " + " | ".join(f"error {i}" for i in range(2, 10)))
