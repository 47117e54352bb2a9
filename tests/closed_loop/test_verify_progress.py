"""verify() reports its stages and the closed loop's samples to a progress callback."""

from __future__ import annotations

import pytest

def test_verify_reports_its_stages_and_samples(tmp_path):
    from sdpgen.spec import spec_from_mapping
    from sdpgen.verify import verify

    calls = []
    spec = spec_from_mapping({
        "name": "p", "model": {"n": 1, "delay": 1, "a": [-0.5], "b": 1}, "design": {"poles": [0.1, 0.2]},
        "simulation": {"steps": 3000},
    })
    verify(spec, tmp_path, progress=lambda stage, done=0, total=0: calls.append((stage, done, total)))
    assert calls[0] == ("building the controller", 0, 0)
    loop = [call for call in calls if call[0] == "closed loop"]  # every 64 samples (a slow step still updates), and the end
    assert loop == [("closed loop", done, 3000) for done in range(64, 3000, 64)] + [("closed loop", 3000, 3000)]
    assert calls[-1][0] == "replaying the run on the reference controller"


def test_the_verify_command_shows_progress_on_a_terminal_only(monkeypatch, capsys):
    # a fake terminal check (never a real tty) and no delay: the command's progress line appears on stderr
    from sdpgen.cli import main, progress

    from tests.conftest import EXAMPLES

    model = str(EXAMPLES / "paper_example.toml")
    assert main(["verify", model]) == 0
    assert "sdpgen: verify:" not in capsys.readouterr().err  # capsys is no terminal
    monkeypatch.setattr(progress, "_is_terminal", lambda stream: True)
    monkeypatch.setattr(progress, "PROGRESS_DELAY", 0.0)
    assert main(["verify", model]) == 0
    captured = capsys.readouterr()
    assert "\r\033[Ksdpgen: verify: closed loop 200/200 samples (100 %)" in captured.err and captured.err.endswith("\n")
    assert captured.out.startswith("paper_example (double, 200 samples): PASS\n")  # the report stays on stdout


@pytest.mark.slow
def test_verify_shows_progress_on_a_real_terminal_when_the_run_is_long(tmp_path):
    # the command itself, its stderr a pseudo-terminal, a run of several seconds: the line appears there,
    # ends before the report, and stdout (a pipe) carries the report alone
    import os
    import pty
    import subprocess
    import sys

    model = tmp_path / "lengthy.toml"
    model.write_text('name = "lengthy"\n[model]\nn = 1\ndelay = 1\na = [-0.5]\nb = 1\n[design]\npoles = [0.5, 0.5]\n'
                     "[simulation]\nsteps = 60000\n")
    leader, follower = pty.openpty()
    try:
        process = subprocess.Popen([sys.executable, "-m", "sdpgen.cli", "verify", str(model)], stdout=subprocess.PIPE, stderr=follower)
        os.close(follower)
        seen = b""
        while True:
            try:
                chunk = os.read(leader, 4096)
            except OSError:  # the command ended: the pty has no writer left
                break
            if not chunk:
                break
            seen += chunk
        out, _ = process.communicate(timeout=600)
    finally:
        os.close(leader)
    assert process.returncode == 0, seen
    assert out.decode().startswith("lengthy (double, 60000 samples): PASS\n")
    assert b"\r\x1b[Ksdpgen: verify: " in seen and seen.endswith(b"\n"), seen  # (the pty writes \n as \r\n)
    assert b"PASS" not in seen
