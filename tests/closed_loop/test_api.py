"""The public Python API for closed-loop testing."""

from __future__ import annotations

import csv
import shutil
import subprocess
import sys

import numpy as np
import pytest

import sdpgen

from tests.conftest import EXAMPLES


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


@pytest.mark.slow
def test_example_user_project_passes_as_a_user_runs_it(tmp_path):
    project = tmp_path / "user_tests"
    shutil.copytree(EXAMPLES / "user_tests", project, ignore=shutil.ignore_patterns(".pytest_cache", "__pycache__"))
    result = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"], cwd=project, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "4 passed" in result.stdout
