"""verify() reports its stages and the closed loop's samples to a progress callback."""

from __future__ import annotations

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
    assert [call for call in calls if call[0] == "closed loop"] == [("closed loop", 1024, 3000), ("closed loop", 2048, 3000), ("closed loop", 3000, 3000)]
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
