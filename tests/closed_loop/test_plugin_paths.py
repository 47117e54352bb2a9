"""The pytest plugin's model paths: relative to the file that names them, wherever pytest starts."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from tests.conftest import EXAMPLES

TEST_FILE = textwrap.dedent(
    """
    import sdpgen


    def test_model_beside_this_file(sdpgen_build):
        ctl = sdpgen_build("{path}")
        trace = sdpgen.closed_loop(ctl, sdpgen.Plant.from_model(ctl.model), steps=60)
        sdpgen.testing.assert_follows_design(trace, atol=1e-9)
    """
)


def _project(tmp_path, path):
    # project/pytest.ini makes project/ pytest's root; the test and its model sit two folders below it.
    project = tmp_path / "project"
    tests = project / "tests" / "deeper"
    tests.mkdir(parents=True)
    (project / "pytest.ini").write_text("[pytest]\n")
    (tests / "test_beside.py").write_text(TEST_FILE.format(path=path))
    return project, tests


def _pytest(args, cwd):
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args], cwd=cwd, capture_output=True, text=True)


@pytest.mark.slow
def test_a_model_path_is_relative_to_the_test_file_from_any_start_directory(tmp_path):
    project, tests = _project(tmp_path, "models/m.toml")
    (tests / "models").mkdir()
    (tests / "models" / "m.toml").write_text((EXAMPLES / "paper_example.toml").read_text())
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    # from a directory that is neither the root nor the test's folder, and from the test's folder itself
    for cwd, target in ((elsewhere, str(tests / "test_beside.py")), (tests, "test_beside.py"), (project, "tests")):
        result = _pytest([target], cwd)
        assert result.returncode == 0, result.stdout + result.stderr
        assert "1 passed" in result.stdout


@pytest.mark.slow
def test_a_path_of_the_old_rule_says_what_to_write(tmp_path):
    # models/m.toml exists only relative to the root directory (where 0.1.0 looked)
    project, tests = _project(tmp_path, "models/m.toml")
    (project / "models").mkdir()
    (project / "models" / "m.toml").write_text((EXAMPLES / "paper_example.toml").read_text())
    result = _pytest([str(tests / "test_beside.py")], tmp_path)
    assert result.returncode == 1
    assert "model file not found (expected a path relative to the folder of the test file" in result.stdout
    assert "write '../../models/m.toml'" in result.stdout
