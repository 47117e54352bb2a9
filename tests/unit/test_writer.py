"""The output rule of ``sdpgen.writer``: what a target may be, never an input, groups all or nothing, concurrent writers.

Every file sdpgen writes goes through :func:`sdpgen.writer.write_files`; these
tests hold it to the rule of docs/cli.md ("Output files") directly, and
tests/unit/test_cli_outputs.py holds each command to it.
"""

from __future__ import annotations

import os
import stat
import threading
from pathlib import Path

import pytest

from sdpgen import writer
from sdpgen.codegen import GeneratedSources
from sdpgen.errors import OutputError
from tests.helpers.special_files import special_files


def test_a_target_that_is_not_a_regular_file_is_refused_and_stays_as_it_was(tmp_path):
    for kind, path in special_files(tmp_path).items():
        before = os.lstat(path)
        with pytest.raises(OutputError, match=rf"^{path}: cannot write the file \(expected a regular file or a new name, got {kind}\)$"):
            writer.write_text(path, "new\n")
        after = os.lstat(path)
        assert (after.st_ino, after.st_mode, after.st_rdev) == (before.st_ino, before.st_mode, before.st_rdev), kind
    assert not [name for name in os.listdir(tmp_path) if name.startswith(".")]  # no temporary left


def test_one_refused_file_of_a_group_writes_none_of_it(tmp_path):
    os.mkfifo(tmp_path / "m.c")
    with pytest.raises(OutputError, match="m.c: cannot write the file .*got a FIFO"):
        writer.write_sources(GeneratedSources("m", "m.h", "h", "m.c", "c", ""), tmp_path)
    assert sorted(os.listdir(tmp_path)) == ["m.c"]


def test_a_symbolic_link_to_a_regular_file_is_followed_and_stays(tmp_path):
    (tmp_path / "shared").mkdir()
    real = tmp_path / "shared" / "m.h"
    real.write_text("old")
    real.chmod(0o640)
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "m.h").symlink_to(real)
    writer.write_sources(GeneratedSources("m", "m.h", "new h", "m.c", "new c", ""), tmp_path / "out")
    assert (tmp_path / "out" / "m.h").is_symlink() and real.read_text() == "new h"
    assert stat.S_IMODE(real.stat().st_mode) == 0o640  # a replaced file keeps its permissions
    assert sorted(os.listdir(tmp_path / "shared")) == ["m.h"] and sorted(os.listdir(tmp_path / "out")) == ["m.c", "m.h"]


def test_an_input_of_the_run_is_never_written_by_any_name(tmp_path):
    log = tmp_path / "log.csv"
    log.write_text("u,y\n")
    (tmp_path / "hard.csv").hardlink_to(log)
    (tmp_path / "soft.csv").symlink_to(log)
    (tmp_path / "sub").mkdir()
    for target in (log, tmp_path / "hard.csv", tmp_path / "soft.csv", tmp_path / "sub" / ".." / "log.csv"):
        with pytest.raises(OutputError, match=rf"cannot write over an input of this run \(expected a file the command does not read, got {log}, which this run reads\)"):
            writer.write_text(target, "model\n", inputs=[log])
    assert log.read_text() == "u,y\n"
    writer.write_text(tmp_path / "other.csv", "fine\n", inputs=[log])  # anything else is written


def test_a_missing_folder_is_refused_before_anything_is_written(tmp_path):
    with pytest.raises(OutputError, match=r"nodir/x.png: --plot: cannot write the file \(expected an existing folder, got no folder .*nodir\)"):
        with writer.output_group(outputs={"-o": tmp_path / "m.toml", "--plot": tmp_path / "nodir" / "x.png"}):
            pytest.fail("the block must not run")
    assert os.listdir(tmp_path) == []


def test_a_group_is_written_when_its_block_ends_and_not_at_all_after_an_error(tmp_path):
    with writer.output_group(outputs={"-o": tmp_path / "m.toml"}):
        writer.write_text(tmp_path / "m.toml", "model\n")
        writer.write_bytes(tmp_path / "p.png", b"png")
        assert os.listdir(tmp_path) == []  # held back until the block ends
    assert sorted(os.listdir(tmp_path)) == ["m.toml", "p.png"]
    with pytest.raises(RuntimeError):
        with writer.output_group():
            writer.write_text(tmp_path / "new.toml", "model\n")
            raise RuntimeError("the plot failed")
    assert sorted(os.listdir(tmp_path)) == ["m.toml", "p.png"]


def test_one_file_named_twice_in_a_run_is_refused(tmp_path):
    with pytest.raises(OutputError, match=r"a.png: --sdp-plot: cannot write one file twice \(expected a file of its own, got the file of --plot\)"):
        with writer.output_group(outputs={"--plot": tmp_path / "a.png", "--sdp-plot": tmp_path / "." / "a.png"}):
            pass
    with pytest.raises(OutputError, match="cannot write one file twice"):
        writer.write_files({tmp_path / "x": b"1", tmp_path / "y" / ".." / "x": b"2"}, make_folders=True)
    assert os.listdir(tmp_path) == []


def test_a_failure_at_the_last_rename_puts_every_old_file_back(tmp_path, monkeypatch):
    for name in ("m.toml", "m.png", "m.csv"):
        (tmp_path / name).write_text(f"old {name}")
    real_replace = os.replace

    def failing(source, target):
        if Path(target).name == "m.csv" and ".new." in Path(source).name:
            raise KeyboardInterrupt  # an interrupt as well as an OSError: the old group comes back
        return real_replace(source, target)

    monkeypatch.setattr(writer.os, "replace", failing)
    with pytest.raises(KeyboardInterrupt):
        writer.write_files({tmp_path / name: b"new" for name in ("m.toml", "m.png", "m.csv")})
    assert {name: (tmp_path / name).read_text() for name in os.listdir(tmp_path)} == {
        "m.toml": "old m.toml", "m.png": "old m.png", "m.csv": "old m.csv"}


def test_folders_made_for_a_group_that_fails_are_removed(tmp_path):
    os.mkfifo(tmp_path / "fifo")
    with pytest.raises(OutputError):
        writer.write_files({tmp_path / "a" / "b" / "x.h": b"x", tmp_path / "fifo": b"y"}, make_folders=True)
    assert os.listdir(tmp_path) == ["fifo"]


def test_new_only_never_replaces_a_file_that_appears_meanwhile(tmp_path, monkeypatch):
    real_link = os.link

    def racing(source, target):  # another program creates the target just before sdpgen's rename
        if Path(target).name == "b.txt":
            Path(target).write_text("theirs")
        return real_link(source, target)

    monkeypatch.setattr(writer.os, "link", racing)
    with pytest.raises(OutputError, match=r"b.txt: cannot write the file \(expected a new file, got one that exists\)"):
        writer.write_files({tmp_path / "a.txt": b"mine", tmp_path / "b.txt": b"mine"}, new_only=True)
    assert sorted(os.listdir(tmp_path)) == ["b.txt"] and (tmp_path / "b.txt").read_text() == "theirs"


def test_two_names_of_one_folder_in_a_group_do_not_lock_it_twice(tmp_path):
    # two descriptors of one folder: a second flock would wait for the first until the timeout
    writer.write_files({tmp_path / "a": b"1", tmp_path / "." / "b": b"2"})
    assert sorted(os.listdir(tmp_path)) == ["a", "b"]


def test_a_writer_that_starts_during_another_ones_renames_waits_for_its_whole_group(tmp_path, monkeypatch):
    # Writer A has renamed its NAME.h and not yet its NAME.c when writer B runs entirely: without
    # the folder lock the folder ends with B's header and A's source.
    writer.write_sources(GeneratedSources("m", "m.h", "old h", "m.c", "old c", ""), tmp_path)
    real_replace = os.replace
    other = threading.Thread(target=writer.write_sources, args=(GeneratedSources("m", "m.h", "B h", "m.c", "B c", ""), tmp_path))

    def paused(source, target):
        if threading.current_thread() is threading.main_thread() and Path(target).name == "m.c" and not other.is_alive() and other.ident is None:
            other.start()
            other.join(timeout=1.0)  # B either finishes (no lock) or waits on A's lock
        return real_replace(source, target)

    monkeypatch.setattr(writer.os, "replace", paused)
    writer.write_sources(GeneratedSources("m", "m.h", "A h", "m.c", "A c", ""), tmp_path)
    other.join(timeout=30)
    pair = ((tmp_path / "m.h").read_text(), (tmp_path / "m.c").read_text())
    assert pair in {("A h", "A c"), ("B h", "B c")}, pair
    assert pair == ("B h", "B c")  # B waited and wrote after A
    assert sorted(os.listdir(tmp_path)) == ["m.c", "m.h"]


def test_init_keeps_an_existing_empty_folder_as_it_is(tmp_path):
    folder = tmp_path / "project"
    folder.mkdir()
    folder.chmod(0o2750)
    before = folder.stat()
    writer.write_project(folder, {"a.toml": b"a", "tests/test_a.py": b"t"})
    after = folder.stat()
    assert (after.st_ino, after.st_mode, after.st_uid, after.st_gid) == (before.st_ino, before.st_mode, before.st_uid, before.st_gid)
    assert sorted(str(path.relative_to(folder)) for path in folder.rglob("*")) == ["a.toml", "tests", "tests/test_a.py"]
