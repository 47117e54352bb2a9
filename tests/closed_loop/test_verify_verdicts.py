"""``sdpgen verify``'s verdicts through the C: divergence, excitation warnings, why a run fails, saturation.

Items 9, 10, 11 (and item 7's verify part) of "Hardening"; the judgement
itself is tested without a compiler in tests/unit/test_verify_judgement.py.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from sdpgen.spec import spec_from_mapping
from sdpgen.verify import report_text, verify

from tests.helpers.cli import sdpgen
from tests.helpers.models import _spec

STABLE = """name = "stable"
[model]
n = 1
delay = 1
a = ["-0.7 + 0.1*tanh(y[k-1])"]
b = "0.5 + 0.1*atan(u[k-2])"
[design]
poles = ["0.5+0.3j", "0.5-0.3j"]
"""


def write(tmp_path, text, name="m.toml"):
    path = tmp_path / name
    path.write_text(STABLE + text)
    return str(path)


def test_cli_a_diverging_mismatched_plant_fails(tmp_path):
    spec = write(tmp_path, '[plant]\nn = 1\ndelay = 1\na = ["-0.7 + 0.1*tanh(y[k-1])"]\nb = "-0.5 - 0.1*atan(u[k-2])"\n'
                 '[simulation]\nsteps = 120\nreference = [[0, 0.0], [5, 1.0]]\n')
    result = sdpgen("verify", spec)
    assert result.returncode == 1, result.stdout + result.stderr
    assert result.stdout.splitlines()[0].startswith("stable (double, 120 samples): FAIL (diverged at sample ")
    report = json.loads(sdpgen("verify", spec, "--json").stdout)
    assert report["passed"] is False and report["diverged"] is True
    assert "divergence" in [failure["bound"] for failure in report["failures"]]


def test_cli_warns_when_nothing_is_excited(tmp_path):
    spec = write(tmp_path, "[simulation]\nsteps = 10\n")  # the default reference steps at 10
    result = sdpgen("verify", spec)
    assert result.returncode == 0, result.stdout + result.stderr  # the verdict's exit code
    assert "PASS" in result.stdout.splitlines()[0]
    warnings = [line for line in result.stderr.splitlines() if line.startswith("sdpgen: warning: ")]
    assert warnings and "never changes" in warnings[0], result.stderr
    report = json.loads(sdpgen("verify", spec, "--json").stdout)
    assert report["passed"] is True and any("never changes" in warning for warning in report["warnings"])


def test_cli_warns_when_the_run_ends_before_the_design_settles(tmp_path):
    spec = write(tmp_path, "[simulation]\nsteps = 13\n")
    result = sdpgen("verify", spec)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "sdpgen: warning: " in result.stderr and "settled" in result.stderr


def test_cli_no_warning_on_a_settled_run(tmp_path):
    result = sdpgen("verify", write(tmp_path, ""))
    assert result.returncode == 0 and result.stderr == "", result.stderr


def test_cli_stuck_at_u_max_says_why(tmp_path):
    spec = write(tmp_path, "[codegen]\nu_max = 0.3\n[simulation]\nsteps = 80\nreference = [[0, 0.0], [5, 1.0]]\n")
    result = sdpgen("verify", spec)
    assert result.returncode == 1
    lines = result.stdout.splitlines()
    assert lines[0] == "stable (double, 80 samples): FAIL (out of tolerance: max |y - y_d|)"
    assert any("first at sample" in line and "U_LIMIT" in line for line in lines), result.stdout
    report = json.loads(sdpgen("verify", spec, "--json").stdout)
    assert report["flag_counts"]["U_LIMIT"] > 0 and report["failures"][0]["bound"] == "y"
    assert "U_LIMIT" in report["failures"][0]["flags_at_worst"]
    assert report["saturated"] is False and report["saturated_value"] == ""


def test_a_saturating_fixed_point_run_says_saturated(workdir):
    spec = spec_from_mapping(_spec({"range_u": [-0.25, 0.25], "range_y": [-0.5, 0.5]}), "m.toml")
    verification, trace = verify(spec, workdir)
    assert verification.saturated and not verification.passed
    first = int(np.argmax((trace.status & 32) != 0))
    verdict = report_text(verification).splitlines()[0]
    assert verdict.startswith("fx (fixed, 120 samples): FAIL (saturated: ") and " at sample " in verdict, verdict
    data = verification.as_dict()
    assert data["saturated"] is True and data["saturated_value"] == "u" and data["saturated_sample"] == first  # the value that saturated, by name
    (failure,) = [f for f in data["failures"] if f["bound"] == "saturation"]
    assert failure["first_sample"] == first and "SATURATED" in failure["flags_at_first"]
    assert data["flag_counts"]["SATURATED"] == int(np.sum((trace.status & 32) != 0)) > 0


# ---------------------------------------------------------------- issue 22, item 4: divergence judged relative to the run

FLIPPED = """name = "flip"
[model]
n = 1
delay = 1
a = [-0.5]
b = 1
[design]
poles = [0.5, 0.5]
[plant]
n = 1
delay = 1
a = [-0.5]
b = -0.1
[simulation]
steps = 200
reference = [[0, 0.0], [10, STEP]]
"""


@pytest.mark.parametrize("step", ["1e-300", "0.001", "1.0", "1e6"])
def test_cli_a_sign_reversed_plant_fails_at_any_reference_size(tmp_path, step):
    path = tmp_path / "flip.toml"
    path.write_text(FLIPPED.replace("STEP", step))
    result = sdpgen("verify", str(path))
    assert result.returncode == 1, result.stdout + result.stderr
    assert result.stdout.splitlines()[0] == "flip (double, 200 samples): FAIL (diverged at sample 59)"
    report = json.loads(sdpgen("verify", str(path), "--json").stdout)
    assert report["diverged"] is True and report["diverged_at"] == 59 and report["passed"] is False


@pytest.mark.parametrize("step", [1e-3, 1e-5])
def test_a_16_bit_fixed_point_loop_with_a_small_reference_is_not_divergence(workdir, step):
    # Q formats for a range of 2: quantisation is large against a step of 1e-3 (and hides one of 1e-5
    # entirely, the loop never moves): bounded, so never divergence, and the small step is warned about
    data = _spec({"range_y": [-2.0, 2.0], "range_u": [-4.0, 4.0], "word": 16})
    data["simulation"] = {"steps": 120, "reference": [[0, 0.0], [10, step], [60, -step / 2]]}
    verification, trace = verify(spec_from_mapping(data, "m.toml"), workdir)
    assert np.all(np.isfinite(trace.y)) and np.max(np.abs(trace.y - trace.y_design)) > 0.1 * step
    assert not verification.diverged and verification.passed, verification.failures
    assert any("within the y bound" in warning for warning in verification.warnings), verification.warnings
