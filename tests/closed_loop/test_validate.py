"""Validation of a model file against a record: the free run, the one-step prediction, the figures, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

import sdpgen
import sdpgen.cli
from sdpgen.errors import SpecError
from sdpgen.identification.data import log_from_arrays, read_log
from sdpgen.identification.validate import initial_samples, predict_one_step, simulate_open_loop, validate
from sdpgen.writer import write_csv
from tests.helpers.cli import assert_one_line_error, sdpgen as run_sdpgen

# Stable for every y and w: a_1 in [-1.5, -0.9] with a_2 = 0.6 keeps both poles inside the unit circle.
SYNTHETIC = """\
name = "synthetic"

[model]
n = 2
delay = 1
a = ["-1.2 + 0.3*tanh(y[k-1])", "0.6"]
b = "0.5 + 0.2*tanh(w[k-1]) + 0.1*exp(-u[k-4]**2)"
signals = ["w"]

[design]
poles = [0.5, 0.5, 0.4]
"""

STEPS = 600


def _model(tmp_path, text: str = SYNTHETIC, name: str = "model.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return sdpgen.load_model(path)


def _plant_output(spec, u, signals=None):
    """The record the model file's plant gives for the input u (sdpgen's own, independent plant code)."""
    plant = sdpgen.Plant.from_model(spec, signals=signals)
    plant.reset()
    y = []
    for k, value in enumerate(u):
        y.append(plant.measure(k))
        plant.apply(k, value)
    return np.array(y)


@pytest.fixture
def record(tmp_path):
    """(spec, u, w, y): the synthetic model driven by a random input and a random signal, noise-free."""
    spec = _model(tmp_path)
    rng = np.random.default_rng(7)
    u = rng.uniform(-1.0, 1.0, STEPS)
    w = rng.uniform(-2.0, 2.0, STEPS)
    return spec, u, w, _plant_output(spec, u, {"w": w})


def _csv(tmp_path, u, w, y, name="log.csv"):
    path = tmp_path / name
    write_csv(path, ["k", "u", "w", "y"], np.column_stack([np.arange(len(u)), u, w, y]))
    return path


def test_initial_samples_is_the_largest_lag_n_and_the_delay(tmp_path, record):
    assert initial_samples(record[0]) == 4  # u[k-4]
    short = _model(tmp_path, SYNTHETIC.replace("u[k-4]", "u[k-2]").replace('"0.6"', '"0.6 + 0*y[k-2]"'), "short.toml")
    assert initial_samples(short) == 2  # n = 2
    delayed = SYNTHETIC.replace("delay = 1", "delay = 5").replace("y[k-1])", "y[k-6])").replace("u[k-4]", "u[k-6]").replace("w[k-1]", "w[k-5]")
    delayed = delayed.replace("[0.5, 0.5, 0.4]", "[0.5, 0.5, 0.4, 0.4, 0.3, 0.3, 0.2]")
    assert initial_samples(_model(tmp_path, delayed, "delayed.toml")) == 6


def test_the_free_run_reproduces_the_plant(record):
    spec, u, w, y = record
    simulated = simulate_open_loop(spec, u, y[:4], {"w": w})
    assert simulated.shape == (STEPS,)
    assert np.array_equal(simulated[:4], y[:4])
    assert np.max(np.abs(simulated - y)) <= 1e-12 * max(1.0, np.max(np.abs(y)))
    # a longer start is allowed: the measured values are kept, the rest simulated
    assert np.max(np.abs(simulate_open_loop(spec, u, y[:50], {"w": w}) - y)) <= 1e-12 * np.max(np.abs(y))


def test_the_free_run_uses_only_its_own_outputs(record):
    spec, u, w, y = record
    wrong_start = y[:4] + 1.0
    simulated = simulate_open_loop(spec, u, wrong_start, {"w": w})
    assert abs(simulated[4] - y[4]) > 1e-3  # the start's error propagates: nothing measured after L is used
    assert np.max(np.abs(simulated[-100:] - y[-100:])) < 1e-6  # and dies out in a stable model


def test_noise_free_validation(tmp_path, record):
    spec, u, w, y = record
    result = validate(spec, read_log(_csv(tmp_path, u, w, y), ["w"]))
    assert result.initial == 4 and result.samples == STEPS - 4
    assert result.simulation_rmse < 1e-12 and result.prediction_rmse < 1e-12
    assert result.rt2 == pytest.approx(1.0, abs=1e-12) and result.prediction_rt2 == pytest.approx(1.0, abs=1e-12)
    assert result.y_std == pytest.approx(np.std(y[4:]))
    assert not result.diverged and result.first_nonfinite is None
    figures = result.as_dict()
    assert figures["samples"] == STEPS - 4 and figures["model"] == "synthetic" and figures["data"].endswith("log.csv")
    assert figures["model_file"].endswith("model.toml")
    json.dumps(figures, allow_nan=False)


def test_paths_are_accepted(tmp_path, record):
    spec, u, w, y = record
    result = validate(spec.source, _csv(tmp_path, u, w, y))  # the log is read with the model's signals
    assert result.simulation_rmse < 1e-12


def test_output_noise_shows_in_the_simulation_error(record):
    spec, u, w, y = record
    sigma = 0.05
    noise = np.random.default_rng(1).normal(0.0, sigma, STEPS)
    result = validate(spec, log_from_arrays(u, y + noise, {"w": w}))
    # the free run does not see the noise after the start: its error is the noise (and the start's transient)
    assert result.simulation_rmse == pytest.approx(sigma, rel=0.15)
    expected_rt2 = 1.0 - np.var(noise[4:]) / np.var((y + noise)[4:])
    assert result.rt2 == pytest.approx(expected_rt2, abs=2e-3)
    assert result.prediction_rmse > result.simulation_rmse  # noisy regressors hurt the one-step prediction


def test_equation_noise_shows_in_the_prediction_error(record):
    spec, u, w, _ = record
    sigma = 0.02
    noise = np.random.default_rng(2).normal(0.0, sigma, STEPS)
    # y_k = model(measured past) + e_k, the synthetic model written out by hand: the one-step prediction error is e_k
    y = np.zeros(STEPS)
    for k in range(4, STEPS):
        a1 = -1.2 + 0.3 * np.tanh(y[k - 1])
        b = 0.5 + 0.2 * np.tanh(w[k - 1]) + 0.1 * np.exp(-u[k - 4] ** 2)
        y[k] = -a1 * y[k - 1] - 0.6 * y[k - 2] + b * u[k - 1] + noise[k]
    assert np.allclose(predict_one_step(spec, u, y, {"w": w})[4:], y[4:] - noise[4:], atol=1e-12)
    result = validate(spec, log_from_arrays(u, y, {"w": w}))
    assert np.allclose(result.measured[4:] - result.predicted[4:], noise[4:], atol=1e-12)
    assert result.prediction_rmse == pytest.approx(np.sqrt(np.mean(noise[4:] ** 2)), rel=1e-9)
    assert result.prediction_rmse == pytest.approx(sigma, rel=0.15)
    assert result.simulation_rmse > result.prediction_rmse  # the noise accumulates in the free run
    assert np.isnan(result.predicted[:4]).all()


def test_the_model_not_the_plant_is_validated(tmp_path, record):
    _, u, w, y = record
    with_plant = _model(tmp_path, SYNTHETIC + '\n[plant]\nn = 1\ndelay = 1\na = ["-0.2"]\nb = "3.0"\n', "plant.toml")
    assert validate(with_plant, log_from_arrays(u, y, {"w": w})).simulation_rmse < 1e-12


def test_tables_and_predicted_outputs(tmp_path):
    text = """\
name = "tabled"
[model]
n = 1
delay = 3
a = ["table(y[k-1], x=[-2, 0, 2], v=[-0.5, -0.8, -0.6])"]
b = "0.4 + 0.1*table(u[k-5], x=[-1, 1], v=[0, 1])"
[design]
poles = [0.5, 0.5, 0.4, 0.4]
future_outputs = "model"
"""
    spec = _model(tmp_path, text, "tabled.toml")
    u = np.random.default_rng(3).uniform(-1.5, 1.5, 300)
    y = _plant_output(spec, u)
    result = validate(spec, log_from_arrays(u, y))
    assert result.initial == 5 and result.simulation_rmse < 1e-12


def test_the_L_rule_and_the_arguments(record):
    spec, u, w, y = record
    with pytest.raises(SpecError, match=r"model.toml: y_init: too few initial outputs \(expected at least L = 4: the largest lag of y, u or a signal in the model, n = 2 and delay = 1; got 3\)"):
        simulate_open_loop(spec, u, y[:3], {"w": w})
    with pytest.raises(SpecError, match=r"y_init: longer than the input \(expected at most len\(u\) = 3 values, got 4\)"):
        simulate_open_loop(spec, u[:3], y[:4], {"w": w[:3]})
    with pytest.raises(SpecError, match=r"signals: expected exactly the model's measured signals \(w\), got none"):
        simulate_open_loop(spec, u, y[:4])
    with pytest.raises(SpecError, match=r"signals: expected exactly the model's measured signals \(w\), got w, v"):
        simulate_open_loop(spec, u, y[:4], {"w": w, "v": w})
    with pytest.raises(SpecError, match=r"signals\[w\]: wrong length \(expected 600 values, one per sample of u, got 599\)"):
        simulate_open_loop(spec, u, y[:4], {"w": w[:-1]})
    with pytest.raises(SpecError, match=r"u: not a sequence \(expected a 1-D array, got 2 dimensions\)"):
        simulate_open_loop(spec, np.zeros((3, 3)), y[:4], {"w": w})
    with pytest.raises(SpecError, match=r"u: not numbers"):
        simulate_open_loop(spec, ["a", "b"], y[:4], {"w": w})


def test_too_short_a_record_for_the_model(tmp_path):
    spec = _model(tmp_path, SYNTHETIC.replace("u[k-4]", "u[k-25]"), "long.toml")
    u = np.sin(np.arange(26.0))
    log = log_from_arrays(u, np.zeros(26), {"w": np.zeros(26)})
    with pytest.raises(SpecError, match=r"<arrays>: samples: too few samples for the model synthetic \(expected at least L \+ 2 = 27: the first L = 25 start the free run and at least 2 are compared; got 26\)"):
        validate(spec, log)


def test_a_log_without_the_models_signals(record):
    spec, u, _, y = record
    with pytest.raises(SpecError, match=r"<arrays>: signals: the model synthetic needs the measured signals w \(expected them in the log, got none\)"):
        validate(spec, log_from_arrays(u, y))


UNSTABLE = """\
name = "unstable"
[model]
n = 1
delay = 1
a = ["-1.5"]
b = "1.0"
[design]
poles = [0.5, 0.5]
"""


def test_a_diverging_free_run_is_reported_not_raised(tmp_path):
    spec = _model(tmp_path, UNSTABLE, "unstable.toml")
    u = np.random.default_rng(4).uniform(-1.0, 1.0, 3000)
    y = np.random.default_rng(5).normal(0.0, 1.0, 3000)  # a record the model cannot follow
    result = validate(spec, log_from_arrays(u, y))
    assert result.diverged and result.nonfinite > 0 and result.first_nonfinite >= 1000
    assert not np.isfinite(result.simulated[-1])
    figures = result.as_dict()
    assert figures["simulation_rmse"] is None and figures["rt2"] is None
    assert figures["prediction_rmse"] == pytest.approx(result.prediction_rmse)
    json.dumps(figures, allow_nan=False)


# --- the command line: add_validate registered the way sdpgen/cli/__init__.py will (SUBCOMMANDS)


@pytest.fixture
def cli(monkeypatch):
    from sdpgen.cli.identification_commands import add_validate

    if add_validate not in sdpgen.cli.SUBCOMMANDS:
        monkeypatch.setattr(sdpgen.cli, "SUBCOMMANDS", (*sdpgen.cli.SUBCOMMANDS, add_validate))
    return run_sdpgen


def test_cli_json(tmp_path, record, cli):
    spec, u, w, y = record
    result = cli("validate", spec.source, str(_csv(tmp_path, u, w, y)), "--json")
    assert result.returncode == 0, result.stderr
    figures = json.loads(result.stdout)
    assert {"simulation_rmse", "prediction_rmse", "rt2", "samples", "model", "data"} <= set(figures)
    assert figures["samples"] == STEPS - 4 and figures["simulation_rmse"] < 1e-12 and figures["rt2"] == pytest.approx(1.0)


def test_cli_text_and_plot(tmp_path, record, cli):
    spec, u, w, y = record
    figure = tmp_path / "validation.png"
    result = cli("validate", spec.source, str(_csv(tmp_path, u, w, y + 0.01)), "--plot", str(figure))
    assert result.returncode == 0, result.stderr
    assert "simulation RMSE" in result.stdout and "R_T^2" in result.stdout and "596 compared" in result.stdout
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_diverging_run_warns_and_succeeds(tmp_path, cli):
    spec = _model(tmp_path, UNSTABLE, "unstable.toml")
    rng = np.random.default_rng(6)
    data = tmp_path / "noise.csv"
    write_csv(data, ["u", "y"], np.column_stack([rng.uniform(-1, 1, 2000), rng.normal(0, 1, 2000)]))
    result = cli("validate", spec.source, str(data), "--json", "--plot", str(tmp_path / "diverged.svg"))
    assert result.returncode == 0
    assert "sdpgen: warning:" in result.stderr and "diverges" in result.stderr
    assert json.loads(result.stdout)["simulation_rmse"] is None
    assert (tmp_path / "diverged.svg").read_text().startswith("<?xml")


def test_cli_bad_input_is_one_line_exit_2(tmp_path, record, cli):
    spec, u, w, y = record
    data = _csv(tmp_path, u, w, y)
    assert_one_line_error(cli("validate", spec.source, str(data), "--plot", str(tmp_path / "v.jpg")), 2, "unsupported figure format")
    assert not (tmp_path / "v.jpg").exists()
    without_w = tmp_path / "no_w.csv"
    write_csv(without_w, ["u", "y"], np.column_stack([u, y]))
    assert_one_line_error(cli("validate", spec.source, str(without_w)), 2, "no_w.csv: header (row 1): missing column w")
    bad = tmp_path / "bad.csv"
    bad.write_text("u,w,y\n" + "\n".join(f"{k},0,{'oops' if k == 30 else k}" for k in range(40)))
    assert_one_line_error(cli("validate", spec.source, str(bad)), 2, "bad.csv: row 32, column y: not a number", "'oops'")
    assert_one_line_error(cli("validate", spec.source, str(tmp_path / "absent.csv")), 2, "absent.csv: cannot read the data file: not found")
    assert_one_line_error(cli("validate", str(tmp_path / "absent.toml"), str(data)), 2, "absent.toml")
