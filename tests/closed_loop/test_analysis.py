"""Analysis in closed loop: simulate with plots and CSV, linearize then verify, Monte Carlo, scan, the example library."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

import sdpgen
from sdpgen import load_model
from sdpgen.analysis import equilibrium_input, linearize, monte_carlo, plot_envelope, plot_response, plot_sdps, scan
from sdpgen.expr import compile_numeric, signals_in
from sdpgen.linear import nmss, pip
from sdpgen.verify import verify
from sdpgen.spec import spec_from_mapping

from tests.conftest import EXAMPLES, FIGURES
from tests.helpers.cli import sdpgen_cli


# ---------------------------------------------------------------- simulate


@pytest.mark.slow
def test_simulate_writes_plots_and_csv(tmp_path):
    result = sdpgen_cli(
        "simulate", str(EXAMPLES / "paper_example.toml"), "--plot", str(tmp_path / "fig5.png"),
        "--compare", str(EXAMPLES / "paper_deadbeat.toml"), "--sdp-plot", str(tmp_path / "fig6.png"), "--csv", str(tmp_path / "run.csv"),
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines()[1:] == [f"wrote {tmp_path / name}" for name in ("fig5.png", "fig6.png", "run.csv")]
    for name in ("fig5.png", "fig6.png"):
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    rows = list(csv.reader((tmp_path / "run.csv").open()))
    assert rows[0] == ["k", "r", "y", "y_design", "u", "a1", "a2", "a3", "b"] and len(rows) == 201


@pytest.mark.slow
def test_response_plot_has_the_papers_axes_and_lines(tmp_path):
    model = sdpgen.load_model(EXAMPLES / "paper_example.toml")
    deadbeat = sdpgen.load_model(EXAMPLES / "paper_deadbeat.toml")
    slow = sdpgen.closed_loop(sdpgen.build(model), sdpgen.Plant.from_model(model))
    fast = sdpgen.closed_loop(sdpgen.build(deadbeat), sdpgen.Plant.from_model(deadbeat))
    figure = plot_response([("slower", slow), ("deadbeat", fast)], str(tmp_path / "f.png"))
    upper, lower = figure.axes
    assert upper.get_ylabel() == "output y_k" and lower.get_ylabel() == "control input u_k" and lower.get_xlabel() == "sample k"
    labels = [line.get_label() for line in upper.get_lines()]
    assert labels == ["y_k, slower", "design response, slower", "y_k, deadbeat", "design response, deadbeat", "command r_k"]
    assert upper.get_lines()[-1].get_linestyle() == "--"  # the command is dashed
    widths = [line.get_linewidth() for line in lower.get_lines()]
    assert widths[0] > widths[1]  # thick first design, thin compared one
    assert np.array_equal(lower.get_lines()[0].get_ydata(), slow.u)
    sdp_figure = plot_sdps(slow, str(tmp_path / "s.png"))
    assert [[line.get_label() for line in axes.get_lines()] for axes in sdp_figure.axes[0::2]] == [
        ["a_1{chi_k}"], ["a_2{chi_k}"], ["a_3{chi_k}"], ["b_tau{chi_k}"]]  # small multiples: one axis each over time
    assert [axes.get_xlabel() for axes in sdp_figure.axes[1::2]] == [
        "y[k-3]", "u[k-5] (of its 2 signals, the closest)", "y[k-5]", "u[k-4]"]  # and each against its state


# ---------------------------------------------------------------- linearize


@pytest.mark.slow
def test_linearize_writes_a_linear_model_verified_against_the_nonlinear_plant(tmp_path):
    output = tmp_path / "linear.toml"
    result = sdpgen_cli("linearize", str(EXAMPLES / "ventilation_fan.toml"), "--at", "y=1,u=0.5", "-o", str(output))
    assert result.returncode == 0, result.stderr
    linear = load_model(output)
    assert all(not signals_in(tree) for tree in linear.model.a + (linear.model.b,))
    assert linear.plant is not None and linear.plant.a_text == ("-0.9 + 0.3*y[k-1]/(1 + y[k-1]**2)",)
    assert compile_numeric(linear.model.a[0])(lambda name, lag: 0.0) == pytest.approx(-0.9 + 0.3 * 1 / 2)
    report = sdpgen_cli("verify", str(output), "--json")
    figures = json.loads(report.stdout)
    assert figures["theorem2"] is False and figures["passed"] is True
    assert figures["max_abs_y_error"] > 1e-3  # the linear design does not give the design response on the nonlinear plant


# ---------------------------------------------------------------- Monte Carlo


def hand_model(**extra):
    # y_k = 0.5 y_{k-1} + 1.0 u_{k-1}, deadbeat: y_k = r_{k-1} exactly
    return spec_from_mapping({
        "name": "hand", "model": {"n": 1, "delay": 1, "a": [-0.5], "b": 1.0},
        "design": {"poles": [0, 0]}, "simulation": {"steps": 20, "reference": [[0, 0.0], [10, 1.0]]}, **extra,
    })


def test_monte_carlo_statistics_on_a_hand_computable_case():
    model = hand_model()
    result = monte_carlo(model, sdpgen.build(model).clone, runs=5, spread=0.0, noise=0.0, seed=3, progress=None)
    # y_k = r_{k-1}: the only tracking error is r_10 - y_10 = 1, so RMS = sqrt(1/20), max = 1
    assert result.rms_error == pytest.approx(np.full(5, np.sqrt(1 / 20)), rel=1e-12)
    assert result.max_error == pytest.approx(np.ones(5), rel=1e-12)
    assert result.diverged_fraction == 0.0
    summary = result.summary()
    assert summary["rms_error_p50"] == pytest.approx(np.sqrt(0.05)) and summary["runs"] == 5


def test_monte_carlo_perturbs_coefficients_and_reproduces_with_its_seed(tmp_path):
    model = hand_model()
    nominal = sdpgen.build(model)
    first = monte_carlo(model, nominal.clone, runs=50, spread=0.2, noise=0.01, seed=7, progress=None)
    again = monte_carlo(model, nominal.clone, runs=50, spread=0.2, noise=0.01, seed=7, progress=None)
    other = monte_carlo(model, nominal.clone, runs=50, spread=0.2, noise=0.01, seed=8, progress=None)
    assert np.array_equal(first.y, again.y) and not np.array_equal(first.y, other.y)
    assert np.std(first.rms_design_deviation) > 0  # the runs differ
    figure = plot_envelope(first, str(tmp_path / "mc.png"))
    assert (tmp_path / "mc.png").stat().st_size > 10_000
    assert figure.axes[0].get_xlabel() == "sample k" and len(figure.axes[0].collections) == 2
    assert "median of the runs" in [line.get_label() for line in figure.axes[0].get_lines()]


@pytest.mark.slow
def test_montecarlo_cli(tmp_path):
    result = sdpgen_cli("montecarlo", str(EXAMPLES / "ventilation_fan.toml"), "--runs", "40", "--param-spread", "10%",
                        "--noise", "0.01", "--seed", "2", "--json", "--plot", str(tmp_path / "mc.png"))
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["runs"] == 40 and summary["diverged_fraction"] == 0.0
    assert "montecarlo 40 runs [" in result.stderr  # the progress bar
    assert (tmp_path / "mc.png").exists()
    assert result.stderr.rstrip().endswith(f"wrote {tmp_path / 'mc.png'}")  # stdout stays one JSON object
    text = sdpgen_cli("montecarlo", str(EXAMPLES / "ventilation_fan.toml"), "--runs", "3", "--plot", str(tmp_path / "mc.svg"))
    assert text.returncode == 0 and text.stdout.splitlines()[-1] == f"wrote {tmp_path / 'mc.svg'}"
    bad = sdpgen_cli("montecarlo", str(EXAMPLES / "ventilation_fan.toml"), "--runs", "4", "--param-spread", "150%")
    assert bad.returncode == 2 and "--param-spread" in bad.stderr and "Traceback" not in bad.stderr


# ---------------------------------------------------------------- scan


def test_scan_finds_where_assignability_nearly_fails():
    model = spec_from_mapping({
        "name": "crossing", "model": {"n": 1, "delay": 1, "a": ["-0.5"], "b": "0.2 + 0.6*sin(u[k-2])"},
        "design": {"poles": [0.5, 0.4]}, "codegen": {"b_min": 0.05, "u_min": -3.0, "u_max": 3.0},
        "simulation": {"steps": 120, "reference": [[0, 0.0], [5, 0.5], [40, -0.3], [80, 0.4]]},
    })
    trace = sdpgen.closed_loop(sdpgen.build(model), sdpgen.Plant.from_model(model))
    report = scan(model, trace, grid_y=[0.0], grid_u=[-1.0, 0.0, 1.0])
    assert report.min_abs_b < 0.05 and report.near_samples and report.warnings
    assert report.max_abs_u == 3.0
    assert [(u0, round(b, 6)) for _, u0, b in report.grid] == [(-1.0, round(0.2 + 0.6 * np.sin(-1.0), 6)), (0.0, 0.2), (1.0, round(0.2 + 0.6 * np.sin(1.0), 6))]
    paper = sdpgen.load_model(EXAMPLES / "paper_example.toml")
    quiet = scan(paper, sdpgen.closed_loop(sdpgen.build(paper), sdpgen.Plant.from_model(paper)))
    assert not quiet.warnings and quiet.min_abs_b > 2.3


def test_scan_cli():
    result = sdpgen_cli("scan", str(EXAMPLES / "paper_example.toml"), "--grid", "y=-1:2:4,u=-5:1:3")
    assert result.returncode == 0, result.stderr
    assert "min |b_tau| = 2.36" in result.stdout and result.stdout.count("b at y =") == 12


# ---------------------------------------------------------------- example library


@pytest.mark.parametrize("name", ["hydraulic_manipulator", "ventilation_fan", "higher_order"])
def test_library_examples_pass_verify_and_have_figures(name):
    model = sdpgen.load_model(EXAMPLES / f"{name}.toml")
    verification, _ = verify(model)
    assert verification.passed, verification
    text = (EXAMPLES / f"{name}.toml").read_text()
    assert text.startswith("#") and len([line for line in text.splitlines() if line.startswith("#")]) >= 3
    for figure in (f"{name}.png", f"{name}_sdps.png"):
        assert (FIGURES / figure).stat().st_size > 10_000


def test_the_papers_linear_pip_claim_at_y_1():
    # "a linear PIP algorithm based on an operating condition of y_k = 1 does not yield a
    # stable solution in response to the command input and poles shown here"
    paper = sdpgen.load_model(EXAMPLES / "paper_example.toml")
    u0 = equilibrium_input(paper, 1.0)
    assert u0 == pytest.approx(-0.701315, abs=1e-6)
    linear = linearize(paper, 1.0, u0)
    # the generated linear controller is CAPTAIN's PIP law for these frozen parameters
    a = [compile_numeric(tree)(lambda name, lag: 0.0) for tree in linear.model.a]
    b = compile_numeric(linear.model.b)(lambda name, lag: 0.0)
    v = pip(a, [0.0, 0.0, b], paper.design.poles)
    F, g = nmss(a, [0.0, 0.0, b])
    assert np.sort_complex(np.linalg.eigvals(F - np.outer(g, v))) == pytest.approx(np.sort_complex(np.array(paper.design.poles)), abs=1e-6)
    trace = sdpgen.closed_loop(sdpgen.build(linear), sdpgen.Plant.from_model(linear))
    with np.errstate(all="ignore"):
        assert not np.all(np.isfinite(trace.y)) or np.nanmax(np.abs(trace.y)) > 1e3  # not stable
    nonlinear = sdpgen.closed_loop(sdpgen.build(paper), sdpgen.Plant.from_model(paper))
    assert np.max(np.abs(nonlinear.y - nonlinear.y_design)) < 1e-9  # while the SDP design follows its design
