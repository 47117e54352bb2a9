"""Fixed-point hardening: min/max/abs in a common format, the saturation report, configured limits honoured."""

from __future__ import annotations

import numpy as np
import pytest

import sdpgen
from sdpgen.fixedpoint import SATURATED, headroom_report, watching_twin
from sdpgen.spec import spec_from_mapping
from sdpgen.verify import verify

from tests.conftest import C_SOURCES, EXAMPLES, require
from tests.helpers.c_harness import run, write
from tests.helpers.models import _spec

# ---------------------------------------------------------------- item 7: min/max/abs alignment


def _paper_q_with(model: dict, poles=(0.5, 0.4)) -> dict:
    """examples/paper_example_q.toml (its [codegen] and [simulation]) with another model."""
    import tomllib

    data = tomllib.loads((EXAMPLES / "paper_example_q.toml").read_text())
    data["model"] = model
    data["design"] = {"poles": list(poles)}
    return data


MIN_MODEL = {"n": 1, "delay": 1, "a": ["-0.5 + 0.1*y[k-1]**2"], "b": "2 + 0.1*min(y[k-1], u[k-2])"}


def test_min_compares_its_operands_in_a_common_format(workdir):
    """min(y, u): y (up to 2) is no longer squeezed into min's result format (u's reach, < 1) before comparing."""
    spec = spec_from_mapping(_paper_q_with(MIN_MODEL), "m.toml")
    verification, trace = verify(spec, workdir)
    assert not verification.saturated, verification
    assert verification.max_u_error == 0.0
    assert verification.passed, verification
    controller = sdpgen.build(spec, workdir=workdir)
    _, flags = controller.replay(trace.y, trace.r, trace.u, with_status=True)
    assert not np.any(flags & SATURATED)


MIN_MAX_ABS = {
    "n": 2,
    "delay": 1,
    "a": ["-0.6 + 0.1*max(y[k-1], 3*u[k-2], -0.5)", "0.05*abs(y[k-2]) - 0.1*min(u[k-3], 0.25*y[k-1])"],
    "b": "1.5 + 0.1*min(y[k-1], u[k-2]) - 0.05*max(abs(u[k-2]), 10*y[k-2])",
}


@pytest.mark.parametrize("word, rounding", [(32, "nearest"), (32, "floor"), (16, "nearest"), (16, "floor")])
def test_min_max_abs_extreme_integers_c_equals_twin(word, rounding, workdir):
    """Saturating and sign-sensitive rounding corners of the aligned min/max: C and twin bit for bit."""
    data = _spec({"word": word, "rounding": rounding, "tolerance": 0.05}, **MIN_MAX_ABS)
    data["design"] = {"poles": [0.5, 0.4, 0.3]}
    spec = spec_from_mapping(data, "m.toml")
    controller = sdpgen.build(spec, workdir=workdir)
    twin = sdpgen.fixed_twin(controller)
    limit = (1 << (word - 1)) - 1
    rng = np.random.default_rng(7 + word)
    picks = [-(limit + 1), limit, 0, 1, -1, 2, -2]
    seen = 0
    for k in range(3000):
        y, r, u = (int(picks[i]) if i < len(picks) else int(rng.integers(-limit, limit + 1)) >> int(rng.integers(0, 14))
                   for i in rng.integers(0, 10, 3))
        if k % 500 == 499:
            controller.init_at_integer(y, u)
            twin.init_at_integer(y, u)
        elif k % 7 == 3:
            controller.track_integer(y, r, u)
            twin.track_integer(y, r, u)
        else:
            assert controller.step_integer(y, r) == twin.step_integer(y, r), k
        assert controller.status == twin.status, k
        seen |= controller.status
    assert seen & SATURATED


def test_min_max_abs_model_verifies_in_closed_loop(workdir):
    data = _spec({"tolerance": 2e-3}, **MIN_MAX_ABS)
    data["design"] = {"poles": [0.5, 0.4, 0.3]}
    verification, _ = verify(spec_from_mapping(data, "m.toml"), workdir)
    assert verification.max_u_error == 0.0 and not verification.saturated, verification
    assert verification.passed, verification


@pytest.mark.slow
@pytest.mark.parametrize("word", [32, 16])
def test_min_max_abs_sanitizers_fuzz(word, tmp_path):
    """UBSan/ASan over the aligned min/max helpers (the harness of tests/compile/test_c_harness.py)."""
    from tests.compile.test_c_harness import SANITIZE

    data = _spec({"word": word}, **MIN_MAX_ABS)
    data["design"] = {"poles": [0.5, 0.4, 0.3]}
    model = spec_from_mapping(data, "m.toml")
    source = write(model, tmp_path, "fixed")
    binary = tmp_path / "fixed_fuzz"
    run([require("gcc"), "-std=c99", *SANITIZE, f"-DMODEL={model.name}", f'-DMODEL_HEADER="{model.name}.h"', f"-DWORD={word}",
         f"-I{tmp_path}", str(C_SOURCES / "fixed_fuzz.c"), source.name, "-o", binary.name], tmp_path)
    result = run([str(binary), "100000", "2024"], tmp_path)
    assert "fuzzed 100000 steps" in result.stdout
    assert "runtime error" not in result.stderr and "Sanitizer" not in result.stderr


# ---------------------------------------------------------------- item 7: which value saturated


def test_saturation_report_names_the_first_value_and_its_sample(workdir):
    spec = spec_from_mapping(_spec({"range_u": [-0.25, 0.25], "range_y": [-0.5, 0.5]}), "m.toml")
    controller = sdpgen.build(spec, workdir=workdir)
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(spec))
    twin = watching_twin(spec, controller.program)
    _, flags = twin.replay(trace.y, trace.r, trace.u, with_status=True)
    report = headroom_report(twin)
    first = int(np.flatnonzero(flags & SATURATED)[0])
    assert report.saturated_sample == first
    assert isinstance(report.saturated_value, str) and report.saturated_value
    assert report.saturated_value in {"y", "r", "applied u", "u"} or report.saturated_value.startswith(("SDP ", "gain ", "intermediate ", "divisor", "design"))


def test_saturation_report_names_an_sdp_and_an_input(workdir):
    # b's own range is given too small: b (1 + 0.2 y, up to 1.2) is what saturates first
    spec = spec_from_mapping(_spec({}), "m.toml")
    controller = sdpgen.build(spec, workdir=workdir)
    twin = watching_twin(spec, controller.program)
    limit = controller.program.limit
    for _ in range(3):
        twin.step_integer(0, 0)
    assert headroom_report(twin).saturated_value == "" and headroom_report(twin).saturated_sample is None
    twin.step_integer(limit + 5, 0)  # past the word: the input y saturates at sample 3
    report = headroom_report(twin)
    assert (report.saturated_value, report.saturated_sample) == ("y", 3)
    # a fresh twin, y inside its word but far beyond what b's format holds
    twin = watching_twin(spec, controller.program)
    twin.step_integer(limit, 0)
    report = headroom_report(twin)
    assert report.saturated_sample == 0
    assert report.saturated_value.startswith(("SDP b at chi[k+1]", "intermediate v")), report.saturated_value


def test_a_run_without_saturation_reports_none(workdir):
    spec = spec_from_mapping(_spec({}), "m.toml")
    controller = sdpgen.build(spec, workdir=workdir)
    trace = sdpgen.closed_loop(controller, sdpgen.Plant.from_model(spec))
    twin = watching_twin(spec, controller.program)
    twin.replay(trace.y, trace.r, trace.u)
    report = headroom_report(twin)
    assert report.saturated_value == "" and report.saturated_sample is None
