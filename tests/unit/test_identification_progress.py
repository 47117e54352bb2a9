"""identify and validate report their stages and counts (issue 22 item 8: 10 000 samples ran 57 s silent,
the size limit over 15 minutes); the command line shows them on a terminal only, through cli/progress.py."""

from __future__ import annotations

import numpy as np

from sdpgen.identification.data import log_from_arrays
from sdpgen.identification.identify import identify
from sdpgen.identification.validate import validate
from sdpgen.spec import spec_from_mapping


def record(N: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(-2.0, 2.0, N // 5 + 1), 5)[:N]
    y = np.zeros(N)
    for k in range(1, N):
        y[k] = 0.7 * y[k - 1] + 0.5 * u[k - 1]
    return u, y + 0.01 * np.std(y) * rng.standard_normal(N)


def test_identify_reports_each_stage_with_its_count():
    calls = []
    u, y = record(200)
    identify(u, y, progress=lambda stage, done=0, total=0: calls.append((stage, done, total)))
    stages = list(dict.fromkeys(stage for stage, _, _ in calls))
    assert stages == [
        "checking the record's information about u", "screening the delay (linear models)",
        "structure search (scheduling variables)", "comparing the best structure of each n on held-out data",
        "fitting the chosen structure on the whole record", "refining the tables by the simulation error",
    ]
    screening = [(done, total) for stage, done, total in calls if stage.startswith("screening")]
    assert screening == [(k, 24) for k in range(24)]  # n = 1..4 and delay = 1..6
    search = [(done, total) for stage, done, total in calls if stage.startswith("structure search")]
    assert search[0][0] == 0 and search[-1][0] == search[-1][1] and search[-1][1] > 20
    assert all(b[0] >= a[0] and b[1] == a[1] for a, b in zip(search, search[1:]))  # counts only grow, to one total


def test_validate_reports_the_samples_of_both_runs():
    calls = []
    u, y = record(10_000)
    spec = spec_from_mapping({"name": "m", "model": {"n": 1, "delay": 1, "a": [-0.7], "b": 0.5}, "design": {"poles": [0.5, 0.5]}})
    validate(spec, log_from_arrays(u, y), progress=lambda stage, done=0, total=0: calls.append((stage, done, total)))
    assert calls == [("free run", k, 10_000) for k in (4096, 8192)] + [("one-step prediction", k, 10_000) for k in (4096, 8192)]


def test_the_commands_show_progress_on_a_terminal_only(tmp_path, monkeypatch, capsys):
    from sdpgen.cli import main, progress

    u, y = record(200)
    data = tmp_path / "log.csv"
    data.write_text("u,y\n" + "".join(f"{a!r},{b!r}\n" for a, b in zip(u.tolist(), y.tolist())))
    model = tmp_path / "model.toml"
    assert main(["identify", str(data), "-o", str(model)]) == 0
    assert "sdpgen: identify:" not in capsys.readouterr().err  # capsys is no terminal
    monkeypatch.setattr(progress, "_is_terminal", lambda stream: True)
    monkeypatch.setattr(progress, "PROGRESS_DELAY", 0.0)
    model.unlink()
    assert main(["identify", str(data), "-o", str(model)]) == 0
    err = capsys.readouterr().err
    assert "\r\033[Ksdpgen: identify: structure search (scheduling variables) " in err
    assert "sdpgen: identify: fitting the chosen structure on the whole record, " in err and err.endswith("\n")
    long_u, long_y = record(10_000)
    data.write_text("u,y\n" + "".join(f"{a!r},{b!r}\n" for a, b in zip(long_u.tolist(), long_y.tolist())))
    assert main(["validate", str(model), str(data)]) == 0
    err = capsys.readouterr().err
    assert "sdpgen: validate: free run 4096/10000 samples (41 %)" in err
