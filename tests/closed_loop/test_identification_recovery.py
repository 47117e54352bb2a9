"""The synthetic recovery study of issue 14 (items 6 and 8): an SDP plant we wrote,
40 dB SNR, 1000 samples; every test checks numbers and can fail.

Plant: y_k = -a1{y_{k-1}} y_{k-1} + b{u_{k-2}} u_{k-1} with
a1{y} = -0.5 - 0.3 tanh(y) and b{u} = 0.5 + 0.2 sin(u); the input holds uniform
levels in [-2, 2] for 5 samples; white noise of std(y)/100 on the measured y (40 dB).
"""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

import sdpgen
from sdpgen.identification.backfitting import Backfitting
from sdpgen.identification.data import log_from_arrays
from sdpgen.identification.identify import identify
from sdpgen.identification.structure import Structure
from sdpgen.identification.tables import free_run
from sdpgen.spec import spec_from_mapping
from sdpgen.verify import verify

N = 1000
SDP = {"a1": ("y", 1), "b": ("u", 2)}


def true_a1(x):
    return -0.5 - 0.3 * np.tanh(x)


def true_b(x):
    return 0.5 + 0.2 * np.sin(x)


def simulate_plant(u: np.ndarray) -> np.ndarray:
    y = np.zeros(len(u))
    for k in range(2, len(u)):
        y[k] = -true_a1(y[k - 1]) * y[k - 1] + true_b(u[k - 2]) * u[k - 1]
    return y


def record(seed: int, noise: bool = True):
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(-2.0, 2.0, N // 5 + 1), 5)[:N]
    y = simulate_plant(u)
    if noise:
        y = y + rng.normal(0.0, 0.01 * np.std(y), N)
    return u, y


@pytest.fixture(scope="module")
def study():
    u, y = record(1)
    stage_a = Backfitting()(log_from_arrays(u, y), Structure(1, 1, (SDP["a1"], SDP["b"])))
    result = identify(u, y, n=1, delay=1, sdp=SDP, name="recovered")
    return u, y, stage_a, result


def _range_coverage(curve, truth) -> float:
    """The fraction of the visited range [min x, max x] where the truth is inside +-2 sigma."""
    inside = (np.abs(truth(curve.x) - curve.value) <= 2.0 * curve.se).astype(float)
    grid = np.linspace(curve.x[0], curve.x[-1], 1001)
    return float(np.mean(np.interp(grid, curve.x, inside) >= 0.5))


def test_true_sdps_inside_the_bands_on_90_percent_of_the_visited_range(study):
    _, _, stage_a, _ = study
    a1, b = stage_a.curves
    assert _range_coverage(a1, true_a1) >= 0.90
    assert _range_coverage(b, true_b) >= 0.90
    # and the band is informative: narrower than a tenth of the SDP's variation
    assert np.median(2 * a1.se) < 0.1 * np.ptp(true_a1(a1.x))
    assert np.median(2 * b.se) < 0.1 * np.ptp(true_b(b.x))


def test_validated_simulation_on_a_fresh_noise_free_record_within_5_percent(study):
    *_, result = study
    u2, y2 = record(99, noise=False)
    simulated = free_run(result.structure, result.sdps, [t.v[None, :] for t in result.sdps], log_from_arrays(u2, y2), segments=(1, N))[0, 0]
    L = result.structure.start
    rmse = float(np.sqrt(np.mean((simulated[L:] - y2[L:]) ** 2)))
    assert rmse <= 0.05 * np.std(y2), rmse / np.std(y2)


def test_search_finds_the_true_structure():
    u, y = record(2)
    result = identify(u, y)
    assert result.structure == Structure(1, 1, (("y", 1), ("u", 2)))
    assert result.ranking[0].structure == result.structure


def test_identified_model_file_verifies_and_its_controller_follows_the_design_on_the_true_plant(study, tmp_path):
    *_, result = study
    spec = spec_from_mapping(tomllib.loads(result.text), source="recovered.toml")
    verification, _ = verify(spec, workdir=tmp_path)
    assert verification.passed
    controller = sdpgen.build(spec, workdir=tmp_path)

    def true_plant(k, y_past, u_past):
        return -true_a1(y_past[0]) * y_past[0] + true_b(u_past[1]) * u_past[0]

    reference = [[0, 0.5], [100, 2.0], [200, 1.0], [300, -0.5]]
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_function(true_plant), reference=reference, steps=400)
    deviation = np.abs(trace.y - trace.y_design)
    assert float(np.max(deviation)) < 0.1 * 1.5  # within 10 % of the largest step throughout
    settled = np.concatenate([np.arange(80, 100), np.arange(180, 200), np.arange(280, 300), np.arange(380, 400)])
    assert float(np.max(np.abs(trace.y[settled] - trace.r[settled]))) < 0.01  # integral action: no offset


def _hat_basis(x: np.ndarray, knots: np.ndarray) -> np.ndarray:
    K = len(knots)
    step = knots[1] - knots[0]
    t = np.clip((x - knots[0]) / step, 0.0, K - 1 - 1e-12)
    j = np.floor(t).astype(int)
    f = t - j
    basis = np.zeros((len(x), K))
    basis[np.arange(len(x)), j] = 1 - f
    basis[np.arange(len(x)), j + 1] += f
    return basis


def test_independent_least_squares_on_table_coefficients_agrees_within_the_bands(study):
    """Item 8: the SDPs as piecewise-linear basis functions, solved at once by numpy.linalg.lstsq."""
    u, y, stage_a, _ = study
    a1, b = stage_a.curves
    ka = np.linspace(a1.x[0], a1.x[-1], 9)
    kb = np.linspace(b.x[0], b.x[-1], 9)
    z = y[2:]
    design = np.hstack([-y[1:-1, None] * _hat_basis(y[1:-1], ka), u[1:-1, None] * _hat_basis(u[:-2], kb)])
    coefficients, *_ = np.linalg.lstsq(design, z, rcond=None)
    for curve, knots, values in ((a1, ka, coefficients[:9]), (b, kb, coefficients[9:])):
        interior = slice(1, -1)  # the end knots carry few samples
        smoothed = np.interp(knots, curve.x, curve.value)[interior]
        band = np.interp(knots, curve.x, curve.se)[interior]
        agree = np.abs(values[interior] - smoothed) <= 2.0 * band
        assert np.mean(agree) >= 0.85, (curve.name, values[interior] - smoothed, band)
