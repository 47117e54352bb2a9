"""The starter's main.c: warning-free under the strict flags with its own model, in double and float, and it runs."""

from __future__ import annotations

import os
import shutil
import subprocess

import pytest

from sdpgen import load_model
from sdpgen.pipeline import generate
from sdpgen.spec import with_real
from tests.conftest import STRICT_FLAGS
from tests.helpers.cli import sdpgen


@pytest.mark.parametrize("real", ["double", "float"])
def test_the_starter_loop_compiles_strictly_links_and_runs_on_the_host(tmp_path, real):
    compiler = os.environ.get("CC", "cc")
    assert shutil.which(compiler), f"C compiler {compiler!r} not found"
    project = tmp_path / "proj"
    assert sdpgen("init", str(project), "--name", "valve").returncode == 0
    sources = generate(with_real(load_model(project / "valve.toml"), real))
    (project / sources.header_name).write_text(sources.header)
    (project / sources.source_name).write_text(sources.source)
    program = tmp_path / "loop"
    build = subprocess.run(
        [compiler, *STRICT_FLAGS, "-Wshadow", "-Wconversion", "-Wmissing-prototypes", "-O2", "-I", str(project),
         str(project / "main.c"), str(project / sources.source_name), "-lm", "-o", str(program)],
        capture_output=True, text=True,
    )
    assert build.returncode == 0 and build.stderr == "", build.stderr
    assert subprocess.run([str(program)], capture_output=True, timeout=10).returncode == 0
