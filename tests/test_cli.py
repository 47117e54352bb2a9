"""The command line as a user runs it: exit codes, one-line errors, both-or-neither output."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"


def sdpgen(*arguments: str, env: dict | None = None, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sdpgen.cli", *arguments],
        capture_output=True, text=True, env=env, cwd=cwd,
    )


def assert_one_line_error(result: subprocess.CompletedProcess, code: int, *fragments: str) -> None:
    assert result.returncode == code, (result.stdout, result.stderr)
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]


def test_generate_writes_both_files(tmp_path):
    result = sdpgen("generate", str(EXAMPLES / "paper_example.toml"), "-o", str(tmp_path / "out"))
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["paper_example.c", "paper_example.h"]


def test_generate_real_override(tmp_path):
    result = sdpgen("generate", str(EXAMPLES / "paper_example.toml"), "-o", str(tmp_path), "--real", "float")
    assert result.returncode == 0, result.stderr
    assert "typedef float paper_example_real;" in (tmp_path / "paper_example.h").read_text()


def test_generate_default_output_is_generated_folder(tmp_path):
    result = sdpgen("generate", str(EXAMPLES / "paper_deadbeat.toml"), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "generated" / "paper_deadbeat.h").exists()
    assert (tmp_path / "generated" / "paper_deadbeat.c").exists()


def test_bad_spec_exits_2_with_one_line_and_writes_nothing(tmp_path):
    spec = tmp_path / "bad.toml"
    spec.write_text((EXAMPLES / "paper_example.toml").read_text().replace("poles = [0.2, 0.2,", "poles = [0.2,"))
    out = tmp_path / "out"
    result = sdpgen("generate", str(spec), "-o", str(out))
    assert_one_line_error(result, 2, f"{spec}: design.poles: wrong number of poles (expected n + delay = 6, got 5)")
    assert not out.exists()


def test_missing_file_exits_2(tmp_path):
    result = sdpgen("verify", str(tmp_path / "nope.toml"))
    assert_one_line_error(result, 2, "nope.toml", "cannot read")


def test_output_path_that_is_a_file_exits_2(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    result = sdpgen("generate", str(EXAMPLES / "paper_example.toml"), "-o", str(blocker))
    assert_one_line_error(result, 2, str(blocker))


def test_failed_write_leaves_neither_file(tmp_path):
    # The source name is taken by a directory: the header must not be written either.
    out = tmp_path / "out"
    (out / "paper_example.c").mkdir(parents=True)
    result = sdpgen("generate", str(EXAMPLES / "paper_example.toml"), "-o", str(out))
    assert_one_line_error(result, 2, str(out))
    assert sorted(p.name for p in out.iterdir()) == ["paper_example.c"]
    assert (out / "paper_example.c").is_dir()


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
    }


def test_verify_out_of_tolerance_exits_1(tmp_path):
    spec = tmp_path / "breaks.toml"
    spec.write_text(
        'name = "breaks"\n[model]\nn = 1\ndelay = 1\na = [-0.5]\nb = "1 - y[k-1]"\n[design]\npoles = [0, 0]\n'
    )
    result = sdpgen("verify", str(spec), "--json")
    assert result.returncode == 1, result.stderr
    report = json.loads(result.stdout)  # strict JSON even for a diverged run
    assert report["passed"] is False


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


def test_bad_fixed_point_option_exits_2_and_writes_nothing(tmp_path):
    spec = tmp_path / "m.toml"
    text = (EXAMPLES / "paper_example_q.toml").read_text().replace("headroom = 2.0", "headroom = 0.5")
    spec.write_text(text)
    result = sdpgen("generate", str(spec), "-o", str(tmp_path / "out"))
    assert_one_line_error(result, 2, f"{spec}: codegen.fixed.headroom: wrong value (expected a finite number in 1..1e6, got float 0.5)")
    assert not (tmp_path / "out").exists()


def test_compiler_failure_exits_3_quoting_the_command():
    environment = dict(os.environ, CC="false")
    result = sdpgen("verify", str(EXAMPLES / "paper_example.toml"), env=environment)
    assert_one_line_error(result, 3, "false -std=c99", "exit code 1")


def test_show_prints_the_algebraic_solution():
    result = sdpgen("show", str(EXAMPLES / "paper_example.toml"))
    assert result.returncode == 0, result.stderr
    assert "gbar1 = -a_1(3) + d_1 + 1" in result.stdout
    assert "gbar1 = d_1 - 0.2*y[k] + 1.7" in result.stdout
    assert "k_I = D(1) / b(3)" in result.stdout
    assert "b(tau) = b{chi_(k+3)} = 0.1*atan(u[k-1]) + 2.5" in result.stdout


@pytest.mark.parametrize("command", [[], ["generate"], ["verify"], ["show"]])
def test_help(command):
    result = sdpgen(*command, "--help")
    assert result.returncode == 0
    assert "usage: sdpgen" in result.stdout


def test_usage_error_exits_2():
    result = sdpgen("generate")
    assert result.returncode == 2
    assert "Traceback" not in result.stderr


def test_writer_rolls_back_when_the_second_rename_fails(tmp_path, monkeypatch):
    # Old files in place; the rename of the new source fails: the old header comes back.
    from sdpgen import writer
    from sdpgen.errors import OutputError
    from sdpgen.pipeline import generate
    from sdpgen.spec import load_spec

    sources = generate(load_spec(EXAMPLES / "paper_example.toml"))
    (tmp_path / "paper_example.h").write_text("old header")
    (tmp_path / "paper_example.c").write_text("old source")
    real_replace = os.replace

    def failing_replace(source, target):
        if Path(target).name == "paper_example.c" and ".paper_example.c." in Path(source).name and ".old." not in Path(source).name:
            raise PermissionError(13, "Permission denied")
        return real_replace(source, target)

    monkeypatch.setattr(writer.os, "replace", failing_replace)
    with pytest.raises(OutputError, match="cannot write the generated files"):
        writer.write_sources(sources, tmp_path)
    assert (tmp_path / "paper_example.h").read_text() == "old header"
    assert (tmp_path / "paper_example.c").read_text() == "old source"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["paper_example.c", "paper_example.h"]


def test_outputs_get_ordinary_permissions_and_unwritable_plots_exit_2(tmp_path):
    result = sdpgen("generate", str(EXAMPLES / "paper_example.toml"), "-o", str(tmp_path))
    assert result.returncode == 0
    mask = os.umask(0)
    os.umask(mask)
    assert (tmp_path / "paper_example.c").stat().st_mode & 0o777 == 0o666 & ~mask
    result = sdpgen("simulate", str(EXAMPLES / "paper_example.toml"), "--plot", str(tmp_path / "missing" / "fig.png"))
    assert_one_line_error(result, 2, "fig.png", "cannot write")
