"""The public Python API for closed-loop testing."""

from __future__ import annotations

import csv
import importlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import sdpgen
from sdpgen.spec import spec_from_mapping

# The package attribute `sdpgen.build` is the public function; the stage module is here:
build_stage = importlib.import_module("sdpgen.compile.cffi_build")

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
PAPER = EXAMPLES / "paper_example.toml"


@pytest.fixture(scope="module")
def model():
    return sdpgen.load_model(PAPER)


@pytest.fixture(scope="module")
def controller(model, tmp_path_factory):
    return sdpgen.build(model, workdir=tmp_path_factory.mktemp("api"))


def test_public_names():
    for name in ("load_model", "Model", "build", "Controller", "reference_controller", "Plant", "closed_loop", "Trace", "testing",
                 "SdpgenError", "SpecError", "DesignError", "BuildError"):
        assert name in sdpgen.__all__ and hasattr(sdpgen, name)
    assert issubclass(sdpgen.SpecError, ValueError) and issubclass(sdpgen.BuildError, RuntimeError)


def test_load_model_raises_the_cli_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(PAPER.read_text().replace('name = "paper_example"', 'name = "int"'))
    with pytest.raises(sdpgen.SpecError, match=f"^{bad}: name: is a C keyword"):
        sdpgen.load_model(bad)


def test_second_build_compiles_nothing(model, tmp_path, monkeypatch):
    first = sdpgen.build(model, workdir=tmp_path)

    def no_compiling(*args, **kwargs):
        raise AssertionError("compiled again")

    monkeypatch.setattr(build_stage, "_build", no_compiling)
    monkeypatch.setattr(build_stage, "_run_compiler", no_compiling)
    second = sdpgen.build(model, workdir=tmp_path)
    assert second.compiled.module is first.compiled.module
    # each controller still owns its own state
    first.reset()
    second.reset()
    u1 = first.step(0.0, 1.0)
    assert second.step(0.0, 1.0) == u1
    assert first.step(0.0, 1.0) != u1  # first moved on, second did not share it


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


def test_replay_uses_the_recorded_inputs(model, controller):
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(model))
    assert np.array_equal(controller.replay(trace.y, trace.r, trace.u), trace.u)
    # Recorded inputs that differ from the controller's (say a clipped actuator):
    clipped = np.clip(trace.u, -0.5, 0.5)
    c_replay = controller.replay(trace.y, trace.r, clipped)
    python_replay = sdpgen.reference_controller(model).replay(trace.y, trace.r, clipped)
    assert not np.allclose(c_replay, trace.u)
    assert np.max(np.abs(c_replay - python_replay)) < 1e-10
    with pytest.raises(ValueError, match="one length"):
        controller.replay(trace.y, trace.r[:-1], trace.u)


def test_plant_from_function_sees_the_past_most_recent_first(model, controller):
    seen = []

    def plant(k, y_past, u_past):
        seen.append((k, y_past[0], y_past[1], u_past[0], u_past[2], len(y_past), len(u_past)))
        return 0.5 * y_past[0] + u_past[0] + 0.1 * u_past[2]

    recorder = sdpgen.Plant.from_function(plant)
    recorder.reset()
    ys = [recorder.measure(0)]
    recorder.apply(0, 1.0)
    ys.append(recorder.measure(1))
    recorder.apply(1, 2.0)
    ys.append(recorder.measure(2))
    recorder.apply(2, 3.0)
    ys.append(recorder.measure(3))
    assert seen[0] == (0, 0.0, 0.0, 0.0, 0.0, 0, 0)
    assert seen[1] == (1, ys[0], 0.0, 1.0, 0.0, 1, 1)
    assert seen[3] == (3, ys[2], ys[1], 3.0, 1.0, 3, 3)
    assert ys[3] == pytest.approx(0.5 * ys[2] + 3.0 + 0.1 * 1.0)


def test_closed_loop_with_a_function_plant_equal_to_the_model(model, controller):
    import math

    def paper_plant(k, y, u):
        a1 = 0.2 * y[2] - 0.7
        a2 = 0.3 * y[3] * u[4]
        a3 = -1.2 * y[4] - 0.8
        b = 0.1 * math.atan(u[3]) + 2.5
        return -a1 * y[0] - a2 * y[1] - a3 * y[2] + b * u[2]

    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_function(paper_plant))
    sdpgen.testing.assert_follows_design(trace, atol=1e-9)
    exact = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(model))
    assert np.max(np.abs(trace.y - exact.y)) < 1e-12


def test_reference_as_pairs_or_array(controller):
    plant = sdpgen.Plant.from_model(controller.model)
    pairs = sdpgen.closed_loop(controller, plant, reference=[(0, 0.0), (10, 1.0)], steps=50)
    array = sdpgen.closed_loop(controller, plant, reference=np.r_[np.zeros(10), np.ones(40)])
    assert np.array_equal(pairs.r, array.r) and np.array_equal(pairs.y, array.y)
    defaults = sdpgen.closed_loop(controller, plant)
    assert len(defaults.k) == 200 and defaults.r[130] == 0.5
    with pytest.raises(ValueError, match="start at 0"):
        sdpgen.closed_loop(controller, plant, reference=[(5, 1.0)], steps=10)
    with pytest.raises(ValueError, match="fewer than steps"):
        sdpgen.closed_loop(controller, plant, reference=np.ones(5), steps=10)


def test_trace_holds_the_sdps_and_writes_csv(controller, tmp_path):
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(controller.model))
    assert trace.sdp_names == ("a1", "a2", "a3", "b")
    k = 50
    assert trace.sdp("a1")[k] == pytest.approx(0.2 * trace.y[k - 3] - 0.7)
    assert trace.sdp("a2")[k] == pytest.approx(0.3 * trace.y[k - 4] * trace.u[k - 5])
    assert trace.sdp("b")[k] == pytest.approx(0.1 * np.arctan(trace.u[k - 4]) + 2.5)
    assert trace.sdp("b")[0] == 2.5  # zero history
    path = trace.to_csv(tmp_path / "trace.csv")
    rows = list(csv.reader(path.open()))
    assert rows[0] == ["k", "r", "y", "y_design", "u", "a1", "a2", "a3", "b"]
    assert len(rows) == 201
    assert [float(v) for v in rows[51]] == [50, trace.r[50], trace.y[50], trace.y_design[50], trace.u[50], *trace.sdp_values[50]]


def test_assert_follows_design_names_first_and_worst_samples(controller):
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(controller.model))
    sdpgen.testing.assert_follows_design(trace, atol=1e-9)
    y = trace.y.copy()
    y[40] += 1e-3
    y[90] += 5e-3
    bad = sdpgen.Trace(**{**trace.__dict__, "y": y})
    with pytest.raises(AssertionError) as info:
        sdpgen.testing.assert_follows_design(bad, atol=1e-6)
    message = str(info.value)
    assert "first at sample 40, |y - y_d| = 0.001" in message
    assert "worst at sample 90, |y - y_d| = 0.005" in message
    assert "2 of 200 samples" in message
    y[10] = np.nan
    with pytest.raises(AssertionError, match="first at sample 10"):
        sdpgen.testing.assert_follows_design(sdpgen.Trace(**{**trace.__dict__, "y": y}))


def test_float_controller_through_the_api(model, tmp_path):
    ctl = sdpgen.build(model, real="float", workdir=tmp_path)
    assert ctl.real == "float" and ctl.model.codegen.real == "float"
    trace = sdpgen.closed_loop(ctl, sdpgen.Plant.from_model(model))
    sdpgen.testing.assert_follows_design(trace, atol=2e-4)
    with pytest.raises(AssertionError):
        sdpgen.testing.assert_follows_design(trace, atol=1e-9)


def test_example_user_project_passes_as_a_user_runs_it(tmp_path):
    project = tmp_path / "user_tests"
    shutil.copytree(EXAMPLES / "user_tests", project, ignore=shutil.ignore_patterns(".pytest_cache", "__pycache__"))
    result = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"], cwd=project, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "4 passed" in result.stdout
