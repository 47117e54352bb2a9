"""identify on a plant whose output saturates: the saturation is detected from the record,
written into the model file and honoured by validate; an unclipped record gives none.

Plant: the recovery study's SDP plant (a1{y} = -0.5 - 0.3 tanh(y), b{u} = 0.5 + 0.2 sin(u),
n = delay = 1) whose output overflows at Y_MAX (the state itself is clipped, as a tank that
overflows), measured with 40 dB noise by a sensor whose range ends at the same level.
"""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

import sdpgen
from sdpgen.identification.data import Log
from sdpgen.identification.identify import identify, output_limits
from sdpgen.spec import spec_from_mapping
from sdpgen.verify import verify

N = 1000
SDP = {"a1": "y[k-1]", "b": "u[k-2]"}
Y_MAX = 1.2


def plant(u: np.ndarray, y_max: float | None) -> np.ndarray:
    y = np.zeros(len(u))
    for k in range(2, len(u)):
        value = (0.5 + 0.3 * np.tanh(y[k - 1])) * y[k - 1] + (0.5 + 0.2 * np.sin(u[k - 2])) * u[k - 1]
        y[k] = value if y_max is None else min(value, y_max)
    return y


def record(seed: int, y_max: float | None, noise: bool = True) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(-2.0, 2.0, N // 5 + 1), 5)[:N]
    y = plant(u, y_max)
    if noise:
        y = y + rng.normal(0.0, 0.01 * np.std(y), N)
    return u, (y if y_max is None else np.minimum(y, y_max))  # the sensor's range ends at the overflow


def load(text: str):
    return spec_from_mapping(tomllib.loads(text), source="identified.toml")


@pytest.fixture(scope="module")
def saturated():
    u, y = record(1, Y_MAX)
    with_limits = identify(u, y, n=1, delay=1, sdp=SDP, name="overflow")
    without = identify(u, y, n=1, delay=1, sdp=SDP, name="overflow", detect_limits=False)
    return u, y, with_limits, without


def test_the_record_saturates_often_enough_for_the_rule():
    _, y = record(1, Y_MAX)
    assert 0.01 * N <= np.count_nonzero(y == Y_MAX) <= 0.3 * N


def test_saturation_is_detected_and_written(saturated):
    _, y, result, without = saturated
    assert result.limits == (None, Y_MAX)
    assert result.figures["y_max"] == Y_MAX and result.figures["samples_at_y_max"] == np.count_nonzero(y == Y_MAX)
    model = load(result.text)
    assert model.model.y_max == Y_MAX and model.model.y_min is None
    assert "output saturation: y_max = 1.2" in result.text
    assert without.limits == (None, None) and load(without.text).model.y_max is None
    assert without.figures["y_max_detected"] is None and result.figures["y_max_detected"] == Y_MAX


def test_the_limited_model_simulates_a_fresh_record_better(saturated):
    _, _, result, without = saturated
    u, y = record(7, Y_MAX, noise=False)
    log = Log(source="fresh", u=u, y=y, signals={})
    limited = sdpgen.validate(load(result.text), log)
    unlimited = sdpgen.validate(load(without.text), log)
    assert np.max(limited.simulated) <= Y_MAX
    assert limited.simulation_rmse < 0.8 * unlimited.simulation_rmse, (limited.simulation_rmse, unlimited.simulation_rmse)
    assert limited.simulation_rmse <= 0.05 * float(np.std(y))


def test_the_written_file_passes_verify_inside_its_limits(saturated):
    _, _, result, _ = saturated
    model = load(result.text)
    assert max(value for _, value in model.simulation.reference) < Y_MAX
    verification, trace = verify(model)
    assert verification.passed and np.max(trace.y) < Y_MAX


def test_an_unclipped_noisy_record_shows_no_saturation():
    u, y = record(2, None)
    assert output_limits(y) == (None, None)
    result = identify(u, y, n=1, delay=1, sdp=SDP)
    assert result.limits == (None, None) and "y_max" not in result.text.split("[design]")[0]


def test_forced_limits_and_their_errors():
    u, y = record(2, None)
    top = float(np.max(y))
    result = identify(u, y, n=1, delay=1, sdp=SDP, y_max=top + 1.0, y_min=float(np.min(y)) - 1.0)
    assert result.limits == (float(np.min(y)) - 1.0, top + 1.0)
    with pytest.raises(sdpgen.SdpgenError, match=r"^--y-max: the record passes it \(expected >= max\(y\)"):
        identify(u, y, n=1, delay=1, sdp=SDP, y_max=top - 0.1)
    with pytest.raises(sdpgen.SdpgenError, match=r"^--y-min: expected a finite number"):
        identify(u, y, n=1, delay=1, sdp=SDP, y_min=float("nan"))


@pytest.mark.parametrize("reference, saturates", [("[[0, 0.0], [5, 1.0]]", False), ("[[0, 0.0], [5, 3.0]]", True)])
def test_verify_at_the_limit_warns_and_fails_theorem_2(reference, saturates):
    text = ('name = "lim"\n[model]\nn = 1\ndelay = 1\na = [-0.9]\nb = 1.0\ny_max = 2.0\n[design]\npoles = [0.5, 0.5]\n'
            f'[simulation]\nsteps = 40\nreference = {reference}\n')
    model = spec_from_mapping(tomllib.loads(text), source="lim.toml")
    verification, trace = verify(model)
    assert verification.passed is not saturates
    assert any("model.y_max = 2.0" in warning for warning in verification.warnings) is saturates
    if saturates:
        assert np.max(trace.y) == 2.0 and any(failure.bound == "y" for failure in verification.failures)


def test_cli_options_and_json_keys(tmp_path):
    import json

    from tests.helpers.cli import assert_one_line_error, sdpgen as run_sdpgen

    u, y = record(1, Y_MAX)
    data = tmp_path / "log.csv"
    data.write_text("k,u,y\n" + "".join(f"{k},{a:.17g},{b:.17g}\n" for k, (a, b) in enumerate(zip(u, y))))
    common = [str(data), "--n", "1", "--delay", "1", "--sdp", "a1=y[k-1]", "--sdp", "b=u[k-2]"]
    out = tmp_path / "detected.toml"
    result = run_sdpgen("identify", *common, "-o", str(out), "--json")
    assert result.returncode == 0, result.stderr
    figures = json.loads(result.stdout)
    assert figures["y_max"] == Y_MAX and figures["y_min"] is None and figures["samples_at_y_max"] > 0
    assert sdpgen.load_model(out).model.y_max == Y_MAX
    off = tmp_path / "off.toml"
    result = run_sdpgen("identify", *common, "-o", str(off), "--no-output-limits", "--y-min", "-5")
    assert result.returncode == 0, result.stderr
    assert "y_max" not in result.stdout and (sdpgen.load_model(off).model.y_min, sdpgen.load_model(off).model.y_max) == (-5.0, None)
    refused = tmp_path / "refused.toml"
    result = run_sdpgen("identify", *common, "-o", str(refused), "--y-max", "1.0")
    assert_one_line_error(result, 2, "--y-max: the record passes it")
    assert not refused.exists()
