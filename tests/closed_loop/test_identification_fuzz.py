"""identify and validate on hostile records (issue 22 item 5: exit 4 only for bugs): constant, huge,
tiny and extreme scales, short against the delay, duplicated columns, one impulse, steps, quantised.
Whatever the record, the exit code is 0 or 2, never 4, and stderr holds sdpgen's own lines only (no
numpy or scipy warning, no LAPACK message: captured at the file descriptors)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sdpgen.cli import main

KINDS = ("plain", "constant", "huge", "tiny", "scales", "short", "duplicated", "impulse", "steps", "quantised",
         "resolution", "denormal")


def hostile(kind: str, N: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(-2.0, 2.0, N // 5 + 1), 5)[:N]
    y = np.zeros(N)
    for k in range(1, N):
        y[k] = 0.7 * y[k - 1] + 0.5 * u[k - 1]
    y = y + 0.01 * rng.standard_normal(N)
    if kind == "constant":
        y = np.full(N, rng.choice([0.0, 1.0, -3e5, 1e-300, 1e300]))
    elif kind == "huge":
        scale = 10.0 ** rng.uniform(100, 308)
        u, y = u * scale, y * scale * rng.choice([1.0, -1.0, 1e-3])
    elif kind == "tiny":
        scale = 10.0 ** -rng.uniform(100, 320)
        u, y = u * scale, y * scale
    elif kind == "scales":
        u, y = u * 10.0 ** rng.uniform(-160, 160), y * 10.0 ** rng.uniform(-160, 160)
    elif kind == "duplicated":
        y = u.copy() if rng.random() < 0.5 else np.roll(u, int(rng.integers(1, 8)))
    elif kind == "impulse":
        y = np.zeros(N)
        y[rng.integers(0, N)] = rng.uniform(-5.0, 5.0)
    elif kind == "steps":
        y = np.where(np.arange(N) > rng.integers(0, N), 1.0, 0.0)
        u = np.where(np.arange(N) > rng.integers(0, N), 2.0, 1.0)
    elif kind == "quantised":
        step = 10.0 ** rng.uniform(-3, 1)
        u, y = np.round(u / step) * step, np.round(y / step) * step
    elif kind == "resolution":
        y = 1.0 + y * 10.0 ** -rng.uniform(9, 16)
    elif kind == "denormal":
        y = y * 5e-324
    return u, y


def run(capfd, *arguments: str) -> int:
    capfd.readouterr()
    try:
        code = main(list(arguments))
    except SystemExit as exc:  # argparse's own usage errors
        code = exc.code
    out, err = capfd.readouterr()
    lines = [line for line in err.splitlines() if line.strip()]
    assert code in (0, 2), (code, err)
    assert all(line.startswith(("sdpgen: error: ", "sdpgen: warning: ", "usage: ", "sdpgen ")) for line in lines), err
    assert "Traceback" not in err and "Warning" not in err and "DLASCL" not in out + err
    return code


def write_log(path, u, y):
    path.write_text("u,y\n" + "".join(f"{a!r},{b!r}\n" for a, b in zip(u.tolist(), y.tolist())))


def identify_and_validate(tmp_path, capfd, kind: str, N: int, seed: int, options: tuple[str, ...]) -> None:
    u, y = hostile(kind, N, seed)
    data, model = tmp_path / f"{kind}-{seed}.csv", tmp_path / f"{kind}-{seed}.toml"
    write_log(data, u, y)
    model.unlink(missing_ok=True)  # hypothesis reuses tmp_path across its examples
    code = run(capfd, "identify", str(data), "-o", str(model), *options)
    assert model.exists() == (code == 0)
    spare = tmp_path / "model.toml"
    if not spare.exists():
        write_log(tmp_path / "plain.csv", *hostile("plain", 200, 0))
        assert run(capfd, "identify", str(tmp_path / "plain.csv"), "-o", str(spare), "--n", "1", "--delay", "1") == 0
    run(capfd, "validate", str(model if code == 0 else spare), str(data))


@pytest.mark.parametrize("kind", KINDS)
def test_each_kind_of_hostile_record_is_exit_0_or_2_with_sdpgens_lines_only(tmp_path, capfd, kind):
    identify_and_validate(tmp_path, capfd, kind, 120, 1, ())


def test_a_delay_longer_than_the_record_is_exit_2(tmp_path, capfd):
    for rows, delay in ((300, 200), (40, 39), (30, 1000)):
        identify_and_validate(tmp_path, capfd, "plain", rows, rows, ("--n", "1", "--delay", str(delay)))


@pytest.mark.slow
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(kind=st.sampled_from(KINDS), N=st.integers(30, 240), seed=st.integers(0, 2**32 - 1),
       delay=st.one_of(st.none(), st.integers(1, 260)), n=st.one_of(st.none(), st.integers(1, 4)))
def test_hostile_records_never_exit_4_nor_leak_library_text(tmp_path, capfd, kind, N, seed, delay, n):
    options = (*(("--delay", str(delay)) if delay else ()), *(("--n", str(n)) if n else ()))
    identify_and_validate(tmp_path, capfd, kind, N, seed, options)
