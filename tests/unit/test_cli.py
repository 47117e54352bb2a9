"""The command line as a user runs it: exit codes, one-line errors, both-or-neither output (no C compiler needed)."""

from __future__ import annotations

import re

import os
from pathlib import Path

import pytest

from tests.conftest import EXAMPLES
from tests.helpers.cli import assert_one_line_error, sdpgen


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


def test_show_prints_numbers_in_their_shortest_round_trip_form(tmp_path):
    result = sdpgen("show", str(EXAMPLES / "paper_example.toml"))
    assert "  d_6 = 0.008036\n" in result.stdout and "  d_1 = -2.8\n" in result.stdout
    model = tmp_path / "m.toml"
    model.write_text('name = "m"\n[model]\nn = 1\ndelay = 1\na = ["-0.95"]\nb = "0.5 + 0.25*tanh(y[k-1])"\n[design]\npoles = [0.5, 0.25]\n')
    result = sdpgen("show", str(model))
    assert result.returncode == 0, result.stderr
    assert "a_1{chi_k} = -0.95\n" in result.stdout
    assert "b{chi_k} = 0.25*tanh(y[k-1]) + 0.5\n" in result.stdout
    assert not re.search(r"\d\.\d*0000000", result.stdout)  # no SymPy 15-digit padding anywhere


@pytest.mark.parametrize("command", [[], ["generate"], ["verify"], ["show"]])
def test_help(command):
    result = sdpgen(*command, "--help")
    assert result.returncode == 0
    assert "usage: sdpgen" in result.stdout


def _verify_help() -> str:
    result = sdpgen("verify", "--help")
    assert result.returncode == 0, result.stderr
    return " ".join(result.stdout.split())  # argparse wraps to the terminal's width


def test_verify_help_states_the_tolerances():
    text = _verify_help()
    assert "within 1e-9 (double) or 1e-4 (float) of max(1, max|r|) and max(1, max|u|)" in text
    assert "[codegen.fixed] tolerance, default 1e-3," in text


def test_verify_help_reads_the_tolerances_from_the_contract(monkeypatch):
    from sdpgen import contract

    monkeypatch.setattr(contract, "DOUBLE_TOLERANCE", 2.5e-11)
    monkeypatch.setattr(contract, "FLOAT_TOLERANCE", 3e-5)
    monkeypatch.setattr(contract, "FIXED_TOLERANCE", 0.02)
    text = _verify_help()
    assert "within 2.5e-11 (double) or 3e-5 (float)" in text and "default 2e-2," in text
    assert "1e-9" not in text and "1e-4" not in text and "1e-3" not in text
    assert contract.tolerance("double") == 2.5e-11  # and verify judges by the same value


def test_usage_error_exits_2():
    result = sdpgen("generate")
    assert result.returncode == 2
    assert "Traceback" not in result.stderr


@pytest.mark.parametrize("option", ["O2", "Os"])
def test_verify_target_opt_without_target_is_refused(option):
    # issue 22, item 8: it used to be ignored silently (the host run went ahead, exit 0)
    result = sdpgen("verify", str(EXAMPLES / "paper_example.toml"), "--target-opt", option)
    assert result.returncode == 2 and result.stdout == ""
    assert_one_line_error(result, 2, f"sdpgen: error: --target-opt {option}: only with --target")
    assert "expected --target cortex-m0plus|cortex-m4f|cortex-m7 as well" in result.stderr


def test_writer_rolls_back_when_the_second_rename_fails(tmp_path, monkeypatch):
    # Old files in place; the rename of the new source fails: the old header comes back.
    from sdpgen import OutputError, load_model, writer
    from sdpgen.pipeline import generate

    sources = generate(load_model(EXAMPLES / "paper_example.toml"))
    (tmp_path / "paper_example.h").write_text("old header")
    (tmp_path / "paper_example.c").write_text("old source")
    real_replace = os.replace

    def failing_replace(source, target):
        if Path(target).name == "paper_example.c" and ".paper_example.c." in Path(source).name and ".old." not in Path(source).name:
            raise PermissionError(13, "Permission denied")
        return real_replace(source, target)

    monkeypatch.setattr(writer.os, "replace", failing_replace)
    with pytest.raises(OutputError, match=r"paper_example\.c: cannot write the file \(Permission denied; none of the 2 files of this group was written\)"):
        writer.write_sources(sources, tmp_path)
    assert (tmp_path / "paper_example.h").read_text() == "old header"
    assert (tmp_path / "paper_example.c").read_text() == "old source"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["paper_example.c", "paper_example.h"]
