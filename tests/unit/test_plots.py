"""The figures: time in seconds with a sample time, units on the axes, input limits, SDP small multiples, the envelope."""

from __future__ import annotations

import re
import sys
from dataclasses import replace

import numpy as np
import pytest

import sdpgen
from sdpgen.analysis import monte_carlo, plot_envelope, plot_response, plot_sdps
from sdpgen.errors import ToolMissingError
from sdpgen.writer import pyplot

from tests.conftest import EXAMPLES, ROOT

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def manipulator():
    spec = sdpgen.load_model(EXAMPLES / "hydraulic_manipulator.toml")  # sample_time 0.01, units rad and V, u limits +-20
    return spec, sdpgen.closed_loop(sdpgen.reference_controller(spec), sdpgen.Plant.from_model(spec))


def _plain(spec):
    return replace(spec, sample_time=None, units=(), codegen=replace(spec.codegen, u_min=None, u_max=None))


def test_response_in_seconds_with_units_and_the_input_limits(manipulator, tmp_path):
    spec, trace = manipulator
    figure = plot_response([("nominal", trace)], str(tmp_path / "r.png"))
    assert (tmp_path / "r.png").read_bytes()[:8] == PNG
    upper, lower = figure.axes
    assert upper.get_ylabel() == "output y_k [rad]" and lower.get_ylabel() == "control input u_k [V]"
    assert lower.get_xlabel() == "time t [s] (sample time 0.01 s)"
    assert np.allclose(upper.get_lines()[0].get_xdata(), trace.k * 0.01)
    limits = {line.get_label(): line.get_ydata() for line in lower.get_lines() if line.get_label().startswith("u_m")}
    assert set(limits) == {"u_max = 20.0", "u_min = -20.0"}
    assert list(limits["u_max = 20.0"]) == [20.0, 20.0] and list(limits["u_min = -20.0"]) == [-20.0, -20.0]


def test_response_in_samples_without_sample_time_units_or_limits(manipulator, tmp_path):
    spec, trace = manipulator
    plain = replace(trace, model=_plain(spec))
    figure = plot_response([("nominal", plain)], str(tmp_path / "r.png"))
    upper, lower = figure.axes
    assert upper.get_ylabel() == "output y_k" and lower.get_ylabel() == "control input u_k" and lower.get_xlabel() == "sample k"
    assert np.array_equal(upper.get_lines()[0].get_xdata(), trace.k)
    assert [line.get_label() for line in lower.get_lines()] == ["u_k, nominal"]


def test_each_sdp_on_its_own_axis_over_time_and_against_its_state(manipulator, tmp_path):
    spec, trace = manipulator
    figure = plot_sdps(trace, str(tmp_path / "s.svg"))
    assert (tmp_path / "s.svg").read_bytes().lstrip().startswith(b"<?xml")
    assert len(figure.axes) == 2 * len(trace.sdp_names) == 4  # a row per SDP: over time, against its state
    over_time, over_state = figure.axes[0::2], figure.axes[1::2]
    for axes, name in zip(over_time, trace.sdp_names):
        (line,) = axes.get_lines()
        values = trace.sdp(name)
        assert np.array_equal(line.get_ydata(), values)
        low, high = axes.get_ylim()
        span = float(np.ptp(values))
        if span > 0:  # its own scale: the data fills most of the axis
            assert high - low < 1.5 * span
    b_axes = over_time[-1]
    assert b_axes.get_ylabel() == "b_tau{chi_k}" and 0.02 < np.ptp(trace.sdp("b")) / trace.sdp("b").max() < 0.6
    assert b_axes.get_xlabel() == "time t [s] (sample time 0.01 s)"
    assert over_time[0].get_shared_x_axes().joined(over_time[0], b_axes)
    # a1 = -1 is constant: no state; b depends on u[k-3] and y[k-2], drawn against the one it follows more closely
    assert over_state[0].get_xlabel() == "(constant: no state)"
    y_2 = np.concatenate([[0.0, 0.0], trace.y[:-2]])
    u_3 = np.concatenate([[0.0, 0.0, 0.0], trace.u[:-3]])
    b = trace.sdp("b")
    assert abs(np.corrcoef(y_2, b)[0, 1]) > abs(np.corrcoef(u_3, b)[0, 1])
    assert over_state[1].get_xlabel() == "y[k-2] [rad] (of its 2 signals, the closest)"
    (points,) = over_state[1].get_lines()
    assert np.array_equal(points.get_xdata(), y_2) and np.array_equal(points.get_ydata(), b)


def test_envelope_band_is_translucent_with_its_median(manipulator, tmp_path):
    spec, _ = manipulator
    result = monte_carlo(spec, lambda: sdpgen.reference_controller(spec), runs=12, spread=0.1, noise=0.001, seed=4, progress=None)
    figure = plot_envelope(result, str(tmp_path / "mc.png"), spec=spec)
    axes = figure.axes[0]
    outer, band = axes.collections
    assert 0 < outer.get_alpha() < band.get_alpha() < 1  # both translucent, the 5-95 % band stronger
    median = next(line for line in axes.get_lines() if line.get_label() == "median of the runs")
    assert np.allclose(median.get_ydata(), np.median(result.y, axis=0))
    assert np.allclose(median.get_xdata(), result.k * 0.01)
    assert axes.get_ylabel() == "output y_k [rad]" and axes.get_xlabel().startswith("time t [s]")
    plain = plot_envelope(result, str(tmp_path / "mc2.png"))
    assert plain.axes[0].get_xlabel() == "sample k"


# ---------------------------------------------------------------- the one loader of matplotlib


def test_every_figure_draws_through_the_one_loader():
    plt = pyplot()
    assert plt.get_backend().lower() == "agg" and plt is sys.modules["matplotlib.pyplot"]
    importing = re.compile(r"^\s*(import|from)\s+matplotlib\b", re.MULTILINE)
    scripts = [*(ROOT / "sdpgen").rglob("*.py"), ROOT / "examples" / "figures.py", ROOT / "examples" / "cascaded_tanks" / "run.py", ROOT / "bench" / "run.py"]
    loaders = sorted(str(path.relative_to(ROOT)) for path in scripts if importing.search(path.read_text(encoding="utf-8")))
    assert loaders == ["sdpgen/writer.py"]


def test_without_matplotlib_a_plot_is_one_line_and_writes_nothing(manipulator, tmp_path, monkeypatch):
    spec, trace = manipulator
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # "import matplotlib" now raises ImportError
    with pytest.raises(ToolMissingError) as info:
        plot_response([("nominal", trace)], str(tmp_path / "r.png"))
    message = str(info.value)
    assert message.startswith("matplotlib: cannot be imported (expected matplotlib>=3.7") and "\n" not in message
    assert list(tmp_path.iterdir()) == []
