"""The project ``sdpgen init`` writes: its model verifies, its tests pass as written, from inside and from elsewhere."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.helpers.cli import sdpgen


@pytest.mark.slow
def test_the_starter_model_verifies_and_its_tests_pass_as_written(tmp_path):
    project = tmp_path / "proj"
    assert sdpgen("init", str(project), "--name", "heater").returncode == 0
    verified = sdpgen("verify", str(project / "heater.toml"))
    assert verified.returncode == 0, verified.stdout + verified.stderr
    for cwd, target in ((project, []), (tmp_path, [str(project / "tests")])):
        result = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *target], cwd=cwd, capture_output=True, text=True)
        assert result.returncode == 0, result.stdout + result.stderr
        assert "3 passed" in result.stdout
