"""The benchmark's baselines are the same controller: same u_k in their own closed loops."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

import sdpgen
from sdpgen import Controller
from sdpgen.compile import compile_controller
from tests.conftest import ROOT, require

sys.path.insert(0, str(ROOT / "bench"))

from online_solve import online_sources  # noqa: E402


def online_controller(model, workdir):
    spec = replace(model, name=f"{model.name}_online")
    return Controller(spec, compile_controller(online_sources(model), workdir))


@pytest.mark.parametrize("example", ["paper_example", "paper_deadbeat", "short_lag_prediction", "identified_tables", "higher_order"])
def test_online_solve_baseline_gives_the_same_inputs(example, tmp_path):
    model = sdpgen.load_model(ROOT / "examples" / f"{example}.toml")
    generated = sdpgen.closed_loop(sdpgen.build(model), sdpgen.Plant.from_model(model))
    online = sdpgen.closed_loop(online_controller(model, tmp_path), sdpgen.Plant.from_model(model))
    scale = max(1.0, float(np.max(np.abs(generated.u))))
    assert np.max(np.abs(online.u - generated.u)) <= 1e-9 * scale
    source = online_sources(model).source
    assert "Gaussian elimination" in source and "gbar1 =" not in source  # really the numeric solve


def test_hand_written_reference_gives_the_same_inputs(tmp_path):
    gcc = require("gcc")
    model = sdpgen.load_model(ROOT / "examples" / "paper_example.toml")
    controller = sdpgen.build(model)
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(model))
    y = trace.y.copy()
    y[[30, 31]] = [np.nan, np.inf]  # the fault path too
    u_generated = controller.replay(y, trace.r, trace.u)
    recording = tmp_path / "trace.txt"
    recording.write_text("".join(f"{float(a)!r} {float(b)!r} {float(c)!r}\n" for a, b, c in zip(y, trace.r, trace.u)))
    hand = ROOT / "bench" / "handwritten"
    binary = tmp_path / "hand"
    subprocess.run(
        [gcc, "-std=c99", "-O2", "-DMODEL=paper_example_hand", '-DMODEL_HEADER="paper_example_hand.h"', f"-I{hand}",
         str(ROOT / "bench" / "driver.c"), str(hand / "paper_example_hand.c"), "-o", str(binary), "-lm"],
        check=True, capture_output=True, text=True,
    )
    output = subprocess.run([str(binary), str(recording), "print"], check=True, capture_output=True, text=True).stdout
    u_hand = np.array([float(line) for line in output.splitlines()])
    assert np.max(np.abs(u_hand - u_generated)) <= 1e-9 * max(1.0, float(np.max(np.abs(u_generated))))
