"""``make docs``: the Python API reference rendered from the docstrings by pdoc, without a warning."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT, require


def _make_docs(output: Path, *extra: str, env: dict | None = None) -> subprocess.CompletedProcess:
    # this interpreter's environment stands in for .venv; -o: do not (re)install it
    return subprocess.run(
        [require("make"), "-C", str(ROOT), "-o", ".venv/.installed", "docs", f"BIN={Path(sys.executable).parent}", f"DOCS_DIR={output}", *extra],
        capture_output=True, text=True, env=env,
    )


@pytest.mark.slow
def test_make_docs_renders_the_public_api_without_warnings(tmp_path):
    output = tmp_path / "api"
    result = _make_docs(output)
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stderr == ""
    pages = {path.relative_to(output).as_posix() for path in output.rglob("*.html")}
    assert {"index.html", "sdpgen.html", "sdpgen/testing.html", "sdpgen/linear.html", "sdpgen/pytest_plugin.html"} <= pages
    top = (output / "sdpgen.html").read_text()
    for name in ("load_model", "closed_loop", "reference_controller", "SpecError"):
        assert f'id="{name}"' in top, name
    assert "Raises" in (output / "sdpgen" / "testing.html").read_text()  # numpydoc sections rendered
    assert "sdpgen_build" in (output / "sdpgen" / "pytest_plugin.html").read_text()


@pytest.mark.slow
def test_a_docstring_warning_fails_make_docs(tmp_path):
    package = tmp_path / "src" / "brokendoc"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text('"""A module."""\n\n\ndef f(x: "Missing[int") -> int:\n    """A function."""\n    return 1\n')
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "src")}
    result = _make_docs(tmp_path / "api", "DOCS_MODULES=brokendoc", env=env)
    assert result.returncode != 0
    assert "Error parsing type annotation" in result.stderr
