"""Stage (a), (b), the search and the model text of ``sdpgen identify`` (Python only)."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from sdpgen.errors import SpecError, UsageError
from sdpgen.identification.backfitting import INTEGRATED_RANDOM_WALK, RANDOM_WALK, Backfitting, _inverse_diagonal, _penalty, smooth
from sdpgen.identification.data import log_from_arrays
from sdpgen.identification.fit import SdpCurve
from sdpgen.identification.identify import identify, parse_poles, parse_sdp
from sdpgen.identification.search import candidates
from sdpgen.identification.structure import Structure
from sdpgen.identification.tables import TableSdp, choose_knots, free_run
from sdpgen.spec import spec_from_mapping


def _kalman_rw(z, h, nvr, p0=1e10):
    """A scalar random-walk Kalman filter and RTS smoother, written out: the reference for the banded form."""
    N = len(z)
    xf, pf, xp, pp = np.zeros(N), np.zeros(N), np.zeros(N), np.zeros(N)
    x, p = 0.0, p0
    logdet, ssq = 0.0, 0.0
    for t in range(N):
        if t:
            p = p + nvr
        xp[t], pp[t] = x, p
        f = h[t] * h[t] * p + 1.0
        v = z[t] - h[t] * x
        if t:  # the first innovation is diffuse
            logdet += np.log(f)
            ssq += v * v / f
        gain = p * h[t] / f
        x, p = x + gain * v, p - gain * h[t] * p
        xf[t], pf[t] = x, p
    xs, ps = xf.copy(), pf.copy()
    for t in range(N - 2, -1, -1):
        c = pf[t] / pp[t + 1]
        xs[t] = xf[t] + c * (xs[t + 1] - xp[t + 1])
        ps[t] = pf[t] + c * c * (ps[t + 1] - pp[t + 1])
    return xs, ps, (N - 1) * np.log(ssq / (N - 1)) + logdet


def test_banded_smoother_equals_the_kalman_filter_and_rts_smoother():
    rng = np.random.default_rng(0)
    N = 300
    h = rng.uniform(0.5, 2.0, N)
    p_true = np.cumsum(rng.normal(0, 0.05, N))
    z = h * p_true + rng.normal(0, 0.2, N)
    penalty = _penalty(N, 1)
    nll = []
    for nvr in (0.01, 0.3):
        banded = smooth(z, h, nvr, 1, penalty)
        xs, ps, reference = _kalman_rw(z, h, nvr)
        assert np.max(np.abs(banded.p - xs)) < 1e-6
        assert np.max(np.abs(_inverse_diagonal(banded.factor) - ps)) < 1e-6
        nll.append((banded.nll, reference))
    # the prediction-error decomposition and the banded likelihood differ by a constant only
    assert abs((nll[0][0] - nll[1][0]) - (nll[0][1] - nll[1][1])) < 1e-4


def test_inverse_diagonal_of_the_irw_system():
    N = 60
    bands = 3.0 * _penalty(N, 2)
    bands[-1] += 1.0 + 0.1 * np.arange(N)
    from scipy.linalg import cholesky_banded

    full = np.zeros((N, N))
    for j in range(3):
        idx = np.arange(N - j)
        full[idx, idx + j] = full[idx + j, idx] = bands[2 - j, j:]
    assert np.max(np.abs(_inverse_diagonal(cholesky_banded(bands)) - np.diag(np.linalg.inv(full)))) < 1e-12


def _plant(u):
    y = np.zeros(len(u))
    for k in range(2, len(u)):
        y[k] = (0.5 + 0.3 * np.tanh(y[k - 1])) * y[k - 1] + (0.5 + 0.2 * np.sin(u[k - 2])) * u[k - 1]
    return y


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(3)
    u = np.repeat(rng.uniform(-2, 2, 101), 5)[:500]
    return u, _plant(u)


@pytest.mark.parametrize("order", [RANDOM_WALK, INTEGRATED_RANDOM_WALK])
def test_backfitting_recovers_sdps_at_60_db(data, order):
    u, y = data
    y = y + np.random.default_rng(4).normal(0.0, 1e-3 * np.std(y), len(y))
    fit = Backfitting(order=order)(log_from_arrays(u, y), Structure(1, 1, (("y", 1), ("u", 2))))
    a1, b = fit.curves
    interior = slice(len(a1.x) // 10, -len(a1.x) // 10)  # the ends carry few samples
    informative = np.abs(a1.x[interior]) > 0.25  # a1 multiplies y[k-1]: near y = 0 the data say little about it
    error_a1 = (a1.value - (-0.5 - 0.3 * np.tanh(a1.x)))[interior][informative]
    error_b = (b.value - (0.5 + 0.2 * np.sin(b.x)))[interior]
    assert np.sqrt(np.mean(error_a1 ** 2)) < 0.03 and np.sqrt(np.mean(error_b ** 2)) < 0.03
    assert fit.prediction_rmse < 1e-2 * np.std(y)


def test_knots_follow_the_band():
    x = np.linspace(0, 1, 200)
    straight = SdpCurve("a1", ("y", 1), x, 2 * x, np.full(200, 0.01), 1.0, 2.0)
    assert len(choose_knots(straight).v) == 2
    bent = SdpCurve("a1", ("y", 1), x, np.sin(6 * x), np.full(200, 0.01), 1.0, 2.0)
    assert len(choose_knots(bent).v) > 3
    flat = SdpCurve("b", ("u", 2), x, np.full(200, 0.7), np.full(200, 0.01), 1.0, 2.0)
    assert choose_knots(flat).x is None


def test_free_run_equals_a_plain_loop(data):
    u, y = data
    structure = Structure(1, 1, (("y", 1), ("u", 2)))
    sdps = [TableSdp("a1", ("y", 1), np.array([-1.0, 0.5, 2.0]), np.array([-0.3, -0.5, -0.8])),
            TableSdp("b", ("u", 2), np.array([-2.0, 2.0]), np.array([0.4, 0.6]))]
    simulated = free_run(structure, sdps, [t.v[None, :] for t in sdps], log_from_arrays(u, y), segments=(1, len(y)))[0, 0]
    expected = y.copy()
    for k in range(2, len(y)):
        a1 = np.interp(expected[k - 1], sdps[0].x, sdps[0].v)
        expected[k] = -a1 * expected[k - 1] + np.interp(u[k - 2], sdps[1].x, sdps[1].v) * u[k - 1]
    assert np.max(np.abs(simulated - expected)) < 1e-12


def test_candidates_keep_the_controller_causal():
    for delay in (1, 3):
        for option in candidates(delay, ("w",)):
            if option is None:
                continue
            name, lag = option
            assert lag >= (delay + 1 if name == "u" else delay)


def test_identify_writes_a_model_file_that_reads_back(data):
    u, y = data
    result = identify(u, y, n=1, delay=1, sdp={"a1": "y[k-1]", "b": "u[k-2]"}, name="fan", source="log.csv")
    spec = spec_from_mapping(tomllib.loads(result.text), source="fan.toml")
    assert spec.name == "fan" and spec.model.n == 1 and spec.model.delay == 1
    assert len(spec.design.poles) == 2
    assert result.text.startswith("# identified by sdpgen identify from log.csv: 500 samples")
    assert "table(y[k-1]" in result.text and "u_min" not in result.text
    assert result.figures["simulation_rmse"] < 0.05 * np.std(y)
    poles = identify(u, y, n=1, delay=1, sdp={"a1": "y[k-1]", "b": "u[k-2]"}, poles="0.5+0.1j,0.5-0.1j")
    assert '"0.5+0.1j"' in poles.text


def test_parse_sdp_and_poles_never_evaluate():
    assert parse_sdp("a1=y[k-1]") == ("a1", ("y", 1))
    assert parse_sdp("b = w[k-3]", ("w",)) == ("b", ("w", 3))
    for bad in ("a1=__import__('os')", "a1=y[k-1]+1", "c=y[k-1]", "a1", "a0=y[k-1]"):
        with pytest.raises((SpecError, UsageError)):
            parse_sdp(bad)
    assert parse_poles("0.5+0.4j, 0.5-0.4j,0.7") == [0.5 + 0.4j, 0.5 - 0.4j, 0.7]
    with pytest.raises(UsageError):
        parse_poles("0.5,exit()")


def test_bad_data_is_one_line_errors(data):
    u, y = data
    with pytest.raises(SpecError, match="too few samples"):
        identify(u[:10], y[:10])
    with pytest.raises(SpecError, match="does not excite"):
        identify(np.ones(500), y)
    bad = y.copy()
    bad[7] = np.nan
    with pytest.raises(SpecError, match="sample 7"):
        identify(u, bad)
    with pytest.raises(UsageError, match="not causal"):
        identify(u, y, n=1, delay=2, sdp={"b": "u[k-2]"})


def test_identify_command_writes_the_model(data, tmp_path, capsys):
    u, y = data
    path = tmp_path / "log.csv"
    path.write_text("k,u,y\n" + "".join(f"{k},{a:.17g},{b:.17g}\n" for k, (a, b) in enumerate(zip(u, y))))
    import argparse

    from sdpgen.cli.identification_commands import add_identify

    parser = argparse.ArgumentParser()
    add_identify(parser.add_subparsers())
    out = tmp_path / "model.toml"
    arguments = parser.parse_args(["identify", str(path), "-o", str(out), "--n", "1", "--delay", "1",
                                   "--sdp", "a1=y[k-1]", "--sdp", "b=u[k-2]", "--name", "fan", "--plot", str(tmp_path / "s.png")])
    assert arguments.needs_spec is False
    assert arguments.run(arguments, None) == 0
    assert "wrote" in capsys.readouterr().out
    spec_from_mapping(tomllib.loads(out.read_text()), source="model.toml")
    assert (tmp_path / "s.png").read_bytes().startswith(b"\x89PNG")


def test_a_measured_signal_schedules_b_and_is_declared():
    rng = np.random.default_rng(5)
    N = 600
    u = np.repeat(rng.uniform(0.5, 2.0, N // 6 + 1), 6)[:N]
    w = np.repeat(rng.uniform(-1.0, 1.0, N // 10 + 1), 10)[:N]
    y = np.zeros(N)
    for k in range(1, N):
        y[k] = 0.6 * y[k - 1] + (0.8 + 0.3 * w[k - 1]) * u[k - 1]
    result = identify(u, y, signals={"w": w}, n=1, delay=1, sdp={"a1": None, "b": "w[k-1]"}, name="fan")
    spec = spec_from_mapping(tomllib.loads(result.text), source="fan.toml")
    assert spec.model.signals == ("w",)
    b = result.curves[1]
    assert np.sqrt(np.mean((b.value - (0.8 + 0.3 * b.x)) ** 2)) < 0.02
    assert result.figures["simulation_rmse"] < 0.02 * np.std(y)


@pytest.mark.parametrize("a, n, delay, at_origin", [
    ((-1.92, 0.9267), 2, 2, 0), ((-0.8,), 1, 1, 0), ((-1.2, 0.35), 2, 3, 0),
    ((-0.99,), 1, 4, 2),  # 5 poles at 0.9479 bound the rounding by 7e7 (verify passed at 1.9e-9 against 2e-9)
    ((-0.8,), 1, 150, 148),  # 151 poles at 0.5: a bound of 1e71 (the closed loop diverged)
])
def test_default_poles_settle_twice_as_fast_as_the_dominant_mode(a, n, delay, at_origin):
    from sdpgen.design.assignment import characteristic_polynomial
    from sdpgen.identification.model_file import AMPLIFICATION_MAX, POLE_MAX, POLE_MIN, amplification, default_poles
    from sdpgen.sim.profiles import settling_samples

    sdps = [TableSdp(f"a{m + 1}", None, None, np.array([value])) for m, value in enumerate(a)] + [TableSdp("b", None, None, np.array([0.1]))]
    poles = default_poles(Structure(n, delay, (None,) * (n + 1)), sdps, {})
    placed = [p for p in poles if p != 0]
    assert len(poles) == n + delay and len(set(placed)) == 1 and placed[0].imag == 0
    assert len(poles) - len(placed) == at_origin  # the rest at the origin only when the bound demands it
    pole, count = placed[0].real, len(placed)
    dominant = float(np.max(np.abs(np.roots([1.0, *a]))))
    target = delay + np.ceil(np.log(0.02) / np.log(dominant) / 2)

    def settle(p, m=count):
        return settling_samples(characteristic_polynomial([p] * m), delay, 0.02, 10_000)

    assert POLE_MIN <= pole <= POLE_MAX
    assert amplification(pole, count) <= AMPLIFICATION_MAX
    if pole > POLE_MIN:
        assert settle(pole) <= target < settle(round(pole + 1e-4, 4))  # the slowest that settles in time
    assert settle(pole) <= settle(dominant)  # never slower than the plant's own dominant mode
    if at_origin:  # one more pole at p: none settles in time, or the slowest that does breaks the bound
        in_time = [p / 1000 for p in range(500, 981) if (settle(p / 1000, count + 1) or 10**9) <= target]
        assert not in_time or amplification(max(in_time), count + 1) > AMPLIFICATION_MAX
