"""The command line's verify and simulate: reports, JSON, exit codes, output permissions."""

from __future__ import annotations

import json
import os

import pytest

from tests.conftest import EXAMPLES
from tests.helpers.cli import assert_one_line_error, sdpgen


def test_verify_passes_and_reports(tmp_path):
    result = sdpgen("verify", str(EXAMPLES / "paper_example.toml"))
    assert result.returncode == 0, result.stderr
    assert "PASS" in result.stdout and "max |y - y_d|" in result.stdout and "min |b_tau|" in result.stdout


def test_verify_json(tmp_path):
    result = sdpgen("verify", str(EXAMPLES / "paper_example.toml"), "--real", "float", "--json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["real"] == "float" and report["passed"] is True
    assert report["max_abs_y_error"] <= report["y_bound"] == pytest.approx(2e-4)
    assert report["min_abs_b_tau"] > 2.3
    assert set(report) == {
        "name", "real", "steps", "max_abs_y_error", "y_bound", "max_abs_u_error", "u_bound", "min_abs_b_tau", "max_abs_u", "theorem2", "passed",
            "min_headroom_bits", "saturated", "relative_y_error",
            # added by "Hardening" items 9-11 (the keys above are kept as they were)
            "diverged", "diverged_at", "failures", "flag_counts", "warnings", "saturated_value", "saturated_sample", "verdict",
            # added by issue 15: the model file's sample time (null when not given)
            "sample_time",
    }
    assert report["sample_time"] is None
    assert report["failures"] == [] and report["warnings"] == [] and report["diverged"] is False
    assert report["flag_counts"] == {"U_LIMIT": 0, "RATE_LIMIT": 0, "GAINS_HELD": 0, "INPUT_FAULT": 0, "NUMERIC_FAULT": 0}


def test_verify_prints_the_sample_time_and_no_progress_off_a_terminal():
    result = sdpgen("verify", str(EXAMPLES / "hydraulic_manipulator.toml"))
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines()[1] == "  sample time      = 0.01 s   (200 samples = 2 s)"
    assert "sdpgen: verify:" not in result.stderr  # stderr is a pipe here: no progress line
    report = json.loads(sdpgen("verify", str(EXAMPLES / "hydraulic_manipulator.toml"), "--json").stdout)
    assert report["sample_time"] == 0.01


def test_verify_out_of_tolerance_exits_1(tmp_path):
    spec = tmp_path / "breaks.toml"
    spec.write_text(
        'name = "breaks"\n[model]\nn = 1\ndelay = 1\na = [-0.5]\nb = "1 - y[k-1]"\n[design]\npoles = [0, 0]\n'
    )
    result = sdpgen("verify", str(spec), "--json")
    assert result.returncode == 1, result.stderr
    report = json.loads(result.stdout)  # strict JSON even for a diverged run
    assert report["passed"] is False


@pytest.mark.slow
def test_verify_fixed_point_reports_the_twin_and_headroom(tmp_path):
    result = sdpgen("verify", str(EXAMPLES / "paper_example_q.toml"))
    assert result.returncode == 0, result.stdout + result.stderr
    assert "paper_example_q (fixed, 200 samples): PASS" in result.stdout
    assert "C = Python twin  : bit for bit" in result.stdout
    assert "min headroom     = 1.00 bits" in result.stdout and "saturated        = no" in result.stdout
    report = json.loads(sdpgen("verify", str(EXAMPLES / "paper_example_q.toml"), "--json").stdout)
    assert report["real"] == "fixed" and report["max_abs_u_error"] == 0.0 and report["relative_y_error"] <= 1e-3
    generated = sdpgen("generate", str(EXAMPLES / "paper_example.toml"), "--real", "fixed", "-o", str(tmp_path))
    assert generated.returncode == 0, generated.stderr
    assert "typedef int32_t paper_example_int;" in (tmp_path / "paper_example.h").read_text()


@pytest.mark.slow
def test_outputs_get_ordinary_permissions_and_unwritable_plots_exit_2(tmp_path):
    result = sdpgen("generate", str(EXAMPLES / "paper_example.toml"), "-o", str(tmp_path))
    assert result.returncode == 0
    mask = os.umask(0)
    os.umask(mask)
    assert (tmp_path / "paper_example.c").stat().st_mode & 0o777 == 0o666 & ~mask
    result = sdpgen("simulate", str(EXAMPLES / "paper_example.toml"), "--plot", str(tmp_path / "missing" / "fig.png"))
    assert_one_line_error(result, 2, "fig.png", "cannot write")
