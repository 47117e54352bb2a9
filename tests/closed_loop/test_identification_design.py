"""Every model file identify writes passes its own verify (issue 22 item 8): long delays, slow plants,
records in other units. The plants are simulated here; the files are checked by ``sdpgen verify``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sdpgen.identification.identify import identify
from tests.helpers.cli import sdpgen


def delayed_plant(delay: int, N: int = 1500, pole: float = 0.8, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """y_k = pole y_{k-1} + 0.5 u_{k-delay}, u held for 20 samples, 40 dB output noise."""
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(0.0, 2.0, N // 20 + 1), 20)[:N]
    y = np.zeros(N)
    for k in range(delay, N):
        y[k] = pole * y[k - 1] + 0.5 * u[k - delay]
    return u, y + 0.01 * np.std(y) * rng.standard_normal(N)


def verified(tmp_path, text: str) -> dict:
    path = tmp_path / "identified.toml"
    path.write_text(text)
    result = sdpgen("verify", str(path), "--json")
    assert result.returncode == 0, (result.stdout[-2000:], result.stderr)
    assert "sdpgen: warning" not in result.stderr, result.stderr  # every step's response settles inside the run
    return json.loads(result.stdout)


@pytest.mark.parametrize("delay", [1, 10, pytest.param(50, marks=pytest.mark.slow), pytest.param(150, marks=pytest.mark.slow)])
def test_the_file_of_a_long_delay_passes_its_own_verify(tmp_path, delay):
    # before: --delay 50 and 150 put all n + delay poles at 0.5 and diverged in their own verify
    # (delay 150: |y - y_d| 1.6e280 at sample 599), and 150-sample steps did not settle
    u, y = delayed_plant(delay)
    result = identify(u, y, delay=delay)
    assert result.structure.delay == delay
    figures = verified(tmp_path, result.text)
    assert figures["max_abs_y_error"] < 1e-10  # far inside the double tolerance, not at its edge


def test_a_slow_plant_with_a_delay_keeps_its_design_well_conditioned(tmp_path):
    # before: 5 poles at 0.9479 (the rounding bound 7e7): verify's |y - y_d| 1.9e-9 against a bound of 2e-9
    u, y = delayed_plant(4, N=3000, pole=0.99)
    result = identify(u, y, n=1, delay=4, sdp={"a1": None, "b": None})
    poles = [p for p in result.poles if p != 0]
    assert len(poles) < 5 and len(result.poles) == 5
    figures = verified(tmp_path, result.text)
    assert figures["max_abs_y_error"] < 1e-10


def test_a_record_in_micro_units_writes_a_b_min_below_its_b_and_verifies(tmp_path):
    # before: b about 5e-7 is below the default b_min of 1e-6, the controller held its gains everywhere
    # and verify failed out of tolerance
    u, y = delayed_plant(1, N=600)
    result = identify(u * 1e6, y, n=1, delay=1)
    b = result.sdps[-1].v
    assert np.max(np.abs(b)) < 1e-6
    assert "b_min" in result.text
    verified(tmp_path, result.text)
    assert "b_min" not in identify(u, y, n=1, delay=1).text  # a b of ordinary size keeps the default
