"""The public API's build: cffi compiles once, caches across processes, quotes compiler errors; the built controller's interface."""

from __future__ import annotations

import importlib
import os
import subprocess
import sys

import pytest

import sdpgen
from sdpgen.spec import spec_from_mapping

from tests.helpers.fixtures import PAPER


# The package attribute `sdpgen.build` is the public function; the stage module is here:
build_stage = importlib.import_module("sdpgen.compile.cffi_build")


def test_second_build_compiles_nothing(model, tmp_path, monkeypatch):
    first = sdpgen.build(model, workdir=tmp_path)

    def no_compiling(*args, **kwargs):
        raise AssertionError("compiled again")

    monkeypatch.setattr(build_stage, "_build", no_compiling)
    monkeypatch.setattr(build_stage, "run_tool", no_compiling)
    second = sdpgen.build(model, workdir=tmp_path)
    assert second.compiled.module is first.compiled.module
    # each controller still owns its own state
    first.reset()
    second.reset()
    u1 = first.step(0.0, 1.0)
    assert second.step(0.0, 1.0) == u1
    assert first.step(0.0, 1.0) != u1  # first moved on, second did not share it


@pytest.mark.slow
def test_cache_directory_is_shared_across_processes(tmp_path):
    # A fresh model name, so no earlier build of this process can be reused.
    spec_file = tmp_path / "cached.toml"
    spec_file.write_text(PAPER.read_text().replace('name = "paper_example"', 'name = "cached_model"'))
    script = (
        "import sys, sdpgen\n"
        "ctl = sdpgen.build(sdpgen.load_model(sys.argv[1]), workdir=sys.argv[2])\n"
        "print(ctl.step(0.0, 1.0))\n"
    )
    cache = tmp_path / "cache"
    first = subprocess.run([sys.executable, "-c", script, str(spec_file), str(cache)], capture_output=True, text=True)
    assert first.returncode == 0, first.stderr
    # The second process cannot compile (CC=false): it must use the cache.
    second = subprocess.run([sys.executable, "-c", script, str(spec_file), str(cache)], capture_output=True, text=True,
                            env=dict(os.environ, CC="false"))
    assert second.returncode == 0, second.stderr
    assert first.stdout == second.stdout


def test_build_error_quotes_the_command_and_the_errors(tmp_path, monkeypatch):
    spec = spec_from_mapping({"name": "broken_build", "model": {"n": 1, "delay": 1, "a": [0.5], "b": 1}, "design": {"poles": [0, 0]}})
    monkeypatch.setenv("CC", "cc -include /nonexistent/missing_header.h")
    with pytest.raises(sdpgen.BuildError) as info:
        sdpgen.build(spec, workdir=tmp_path)
    message = str(info.value)
    assert message.startswith("cc -include /nonexistent/missing_header.h -std=c99 -Wall")
    assert "missing_header.h" in message and "No such file" in message
    assert "\n" not in message


def test_step_with_wrong_number_of_signals_is_a_type_error(controller):
    with pytest.raises(TypeError, match=r"paper_example.step\(\) takes y, r \(no measured signals declared\), got 3 values"):
        controller.step(0.0, 1.0, 2.0)
    twin = sdpgen.reference_controller(controller.model)
    with pytest.raises(TypeError, match="takes y, r"):
        twin.step(0.0, 1.0, 2.0)


def test_reset_restores_zero_history(controller):
    controller.reset()
    first = [controller.step(y, 1.0) for y in (0.0, 0.1, 0.3)]
    controller.reset()
    assert [controller.step(y, 1.0) for y in (0.0, 0.1, 0.3)] == first
