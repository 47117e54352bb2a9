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
