"""Every command's outputs under the output rule (docs/cli.md, "Output files"), through the command line.

``identify -o``, ``linearize -o`` and ``simulate --csv`` once replaced a
character device, a FIFO or a symbolic link to ``/proc/self/fd/1`` with a
regular file (as root ``-o /dev/null`` replaced the system's /dev/null),
``identify log.csv -o log.csv`` overwrote the log it read, and
``identify --plot nodir/x.png`` exited 2 with the model file written.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import EXAMPLES
from tests.helpers.cli import assert_one_line_error, sdpgen, sdpgen_process
from tests.helpers.special_files import special_files

PAPER = str(EXAMPLES / "paper_example.toml")


@pytest.fixture(scope="module")
def log(tmp_path_factory) -> Path:
    """A record of a first-order plant that identify fits with --n 1 --delay 1."""
    rng = np.random.default_rng(3)
    u = np.repeat(rng.uniform(-1.0, 1.0, 31), 10)[:300]
    y = np.zeros(300)
    for k in range(1, 300):
        y[k] = 0.8 * y[k - 1] + 0.5 * u[k - 1] + 0.001 * rng.standard_normal()
    path = tmp_path_factory.mktemp("log") / "log.csv"
    path.write_text("u,y\n" + "".join(f"{a:.17g},{b:.17g}\n" for a, b in zip(u, y)))
    return path


def _writers(log: Path):
    """Each command with a single output: (option, arguments before the target)."""
    return {
        "identify -o": ("-o", ["identify", str(log), "--n", "1", "--delay", "1", "-o"]),
        "linearize -o": ("-o", ["linearize", PAPER, "--at", "y=0.5", "-o"]),
        "simulate --csv": ("--csv", ["simulate", PAPER, "--csv"]),
    }


@pytest.mark.parametrize("command", ["identify -o", "linearize -o", "simulate --csv"])
def test_an_output_never_replaces_a_device_fifo_socket_folder_or_what_a_link_names(command, log, tmp_path):
    option, arguments = _writers(log)[command]
    for kind, target in special_files(tmp_path).items():
        before = os.lstat(target)
        result = sdpgen(*arguments, str(target))
        assert_one_line_error(result, 2, f"{target}: {option}: cannot write the file (expected a regular file or a new name, got {kind})")
        after = os.lstat(target)
        assert (after.st_ino, after.st_mode, after.st_rdev) == (before.st_ino, before.st_mode, before.st_rdev), kind
    assert not [name for name in os.listdir(tmp_path) if name.startswith(".")]


def test_a_link_to_standard_output_is_not_replaced(tmp_path):
    link = tmp_path / "out.toml"
    link.symlink_to("/proc/self/fd/1")
    result = sdpgen_process("linearize", PAPER, "--at", "y=0.5", "-o", str(link))  # stdout a pipe
    assert_one_line_error(result, 2, f"{link}: -o: cannot write the file (expected a regular file or a new name, got a symbolic link to a FIFO)")
    assert link.is_symlink() and os.readlink(link) == "/proc/self/fd/1"


def test_identify_never_writes_over_the_log_it_reads(log, tmp_path):
    copy = tmp_path / "log.csv"
    shutil.copy(log, copy)
    (tmp_path / "same.csv").hardlink_to(copy)
    (tmp_path / "link.csv").symlink_to(copy)
    for target in (copy, tmp_path / "same.csv", tmp_path / "link.csv"):
        result = sdpgen("identify", str(copy), "--n", "1", "--delay", "1", "-o", str(target))
        assert_one_line_error(result, 2, f"{target}: -o: cannot write over an input of this run (expected a file the command does not read, got {copy}")
    assert copy.read_bytes() == log.read_bytes()
    (tmp_path / "plot.png").hardlink_to(copy)
    result = sdpgen("identify", str(copy), "--n", "1", "--delay", "1", "-o", str(tmp_path / "m.toml"), "--plot", str(tmp_path / "plot.png"))
    assert_one_line_error(result, 2, "plot.png: --plot: cannot write over an input of this run")
    assert sorted(os.listdir(tmp_path)) == ["link.csv", "log.csv", "plot.png", "same.csv"]


def test_no_command_writes_over_its_model_or_table_files(tmp_path):
    assert sdpgen("examples", "identified_tables", "-o", str(tmp_path)).returncode == 0
    model, table = tmp_path / "identified_tables.toml", tmp_path / "identified_a1.csv"
    before = {path: path.read_bytes() for path in (model, table)}
    assert_one_line_error(sdpgen("linearize", str(model), "--at", "y=0.5", "-o", str(model)), 2,
                          f"{model}: -o: cannot write over an input of this run")
    assert_one_line_error(sdpgen("simulate", str(model), "--csv", str(table)), 2, f"{table}: --csv: cannot write over an input of this run")
    assert_one_line_error(sdpgen("simulate", PAPER, "--compare", str(model), "--csv", str(table)), 2, "--csv: cannot write over an input")
    out = tmp_path / "out"
    out.mkdir()
    (out / "identified_tables.c").symlink_to(table)
    assert_one_line_error(sdpgen("generate", str(model), "-o", str(out)), 2, "identified_tables.c: cannot write over an input of this run")
    assert {path: path.read_bytes() for path in (model, table)} == before
    assert sorted(os.listdir(out)) == ["identified_tables.c"]


def test_identify_writes_its_model_and_plot_both_or_neither(log, tmp_path):
    result = sdpgen("identify", str(log), "--n", "1", "--delay", "1", "-o", str(tmp_path / "m.toml"), "--plot", str(tmp_path / "nodir" / "x.png"))
    assert_one_line_error(result, 2, f"{tmp_path / 'nodir' / 'x.png'}: --plot: cannot write the file (expected an existing folder, got no folder")
    os.mkfifo(tmp_path / "x.png")
    result = sdpgen("identify", str(log), "--n", "1", "--delay", "1", "-o", str(tmp_path / "m.toml"), "--plot", str(tmp_path / "x.png"))
    assert_one_line_error(result, 2, "x.png: --plot: cannot write the file (expected a regular file or a new name, got a FIFO)")
    assert os.listdir(tmp_path) == ["x.png"]
    result = sdpgen("identify", str(log), "--n", "1", "--delay", "1", "-o", str(tmp_path / "m.toml"), "--plot", str(tmp_path / "m.png"))
    assert result.returncode == 0, result.stderr
    assert sorted(os.listdir(tmp_path)) == ["m.png", "m.toml", "x.png"]


def test_simulate_writes_its_plots_and_trace_all_or_nothing(tmp_path):
    (tmp_path / "trace.csv").mkdir()
    result = sdpgen("simulate", PAPER, "--plot", str(tmp_path / "a.png"), "--csv", str(tmp_path / "trace.csv"))
    assert_one_line_error(result, 2, "trace.csv: --csv: cannot write the file (expected a regular file or a new name, got a directory)")
    result = sdpgen("simulate", PAPER, "--plot", str(tmp_path / "a.png"), "--sdp-plot", str(tmp_path / "a.png"))
    assert_one_line_error(result, 2, "a.png: --sdp-plot: cannot write one file twice (expected a file of its own, got the file of --plot)")
    assert os.listdir(tmp_path) == ["trace.csv"]


def test_init_over_an_existing_empty_folder_keeps_it_and_adds_the_files(tmp_path):
    project = tmp_path / "fan"
    project.mkdir()
    project.chmod(0o2770)  # a group-shared folder, set-group-ID
    before = project.stat()
    assert sdpgen("init", str(project), "--name", "fan").returncode == 0
    after = project.stat()
    assert (after.st_ino, after.st_mode, after.st_uid, after.st_gid) == (before.st_ino, before.st_mode, before.st_uid, before.st_gid)
    assert (project / "fan.toml").is_file() and (project / "tests" / "test_fan.py").is_file()
    assert os.listdir(tmp_path) == ["fan"]


def test_list_files_refuses_a_path_it_cannot_put_on_one_line(tmp_path):
    shutil.copy(EXAMPLES / "identified_a1.csv", tmp_path / "a\nb.csv")
    text = (EXAMPLES / "identified_tables.toml").read_text().replace('file=\\"identified_a1.csv\\"', 'file=\\"a\\\\nb.csv\\"')
    assert "a\\\\nb.csv" in text
    (tmp_path / "m.toml").write_text(text)
    assert sdpgen("show", str(tmp_path / "m.toml")).returncode == 0  # the model itself is fine
    result = sdpgen("generate", str(tmp_path / "m.toml"), "--list-files")
    assert_one_line_error(result, 2, "m.toml: --list-files: a listed path holds a line break (expected one path per line, got")
    assert result.stdout == ""
