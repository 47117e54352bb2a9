"""Hardening items 4 and 14: model and table files are read safely (regular files only, size limits,
table files inside the model file's folder), errors quote one short cell, a UTF-8 BOM is accepted."""

from __future__ import annotations

import json
import os
import re
import threading
from pathlib import Path

import pytest

from sdpgen import SpecError, load_model
from sdpgen.spec.files import FileRefused, read_limited
from sdpgen.spec.schema import MAX_CELL, MAX_MODEL_FILE, MAX_TABLE_FILE
from tests.helpers.cli import assert_one_line_error, sdpgen_cli

BASE = 'name = "t"\n[model]\nn = 1\ndelay = 1\na = [{a}]\nb = 1.0\n[design]\npoles = [0.1, 0.2]\n'


def model_with_table(folder, file, name="model.toml"):
    path = folder / name
    path.write_text(BASE.format(a=json.dumps(f"table(y[k-1], file={json.dumps(file)})")))
    return path


def refused(path, reason):
    with pytest.raises(SpecError, match=re.escape(f"{path}: ") + ".*" + reason) as info:
        load_model(path)
    message = str(info.value)
    assert "\n" not in message and len(message) < 400, message
    return message


def with_timeout(function, seconds=10):
    """Run ``function`` in a thread; fail (instead of hanging the suite) if it blocks."""
    outcome = {}

    def run():
        try:
            outcome["value"] = function()
        except BaseException as exc:  # noqa: BLE001
            outcome["error"] = exc

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), "blocked"
    if "error" in outcome:
        raise outcome["error"]
    return outcome.get("value")




def test_table_file_that_is_a_device_is_refused(tmp_path):
    os.symlink("/dev/zero", tmp_path / "zero.csv")  # a link out of the folder: refused before it is opened
    path = model_with_table(tmp_path, "zero.csv")
    with_timeout(lambda: refused(path, r"model\.a\[0\]: table file 'zero.csv': outside the model file's folder"))
    # and a device is never read, wherever it is
    with pytest.raises(FileRefused, match="not a regular file"):
        with_timeout(lambda: read_limited(Path("/dev/zero"), MAX_TABLE_FILE))


def test_table_file_that_is_a_fifo_does_not_hang(tmp_path):
    os.mkfifo(tmp_path / "pipe.csv")
    path = model_with_table(tmp_path, "pipe.csv")
    with_timeout(lambda: refused(path, r"table file 'pipe.csv': not a regular file"))


def test_model_file_that_is_a_fifo_does_not_hang(tmp_path):
    os.mkfifo(tmp_path / "model.toml")
    with_timeout(lambda: refused(tmp_path / "model.toml", r"not a regular file"))


def test_model_file_device_is_refused():
    with_timeout(lambda: refused("/dev/zero", r"not a regular file"))


def test_model_file_over_the_size_limit_is_refused(tmp_path):
    path = tmp_path / "model.toml"
    path.write_text(BASE.format(a='"0.5"') + "#" * MAX_MODEL_FILE + "\n")
    refused(path, rf"model file too large \(expected at most {MAX_MODEL_FILE} bytes")


def test_table_file_over_the_size_limit_is_refused(tmp_path):
    (tmp_path / "big.csv").write_text("0,1\n1,2\n" + "#" * MAX_TABLE_FILE + "\n")
    refused(model_with_table(tmp_path, "big.csv"), rf"table file 'big.csv': too large \(expected at most {MAX_TABLE_FILE} bytes")


@pytest.mark.parametrize("file", ["/etc/passwd", "../outside.csv", "sub/../../outside.csv", "link.csv"])
def test_table_file_outside_the_model_folder_is_refused(tmp_path, file):
    folder = tmp_path / "models"
    (folder / "sub").mkdir(parents=True)
    (tmp_path / "outside.csv").write_text("0,1\n1,2\n")
    os.symlink(tmp_path / "outside.csv", folder / "link.csv")
    refused(model_with_table(folder, file), r"table file .*: outside the model file's folder")


def test_table_file_in_a_subfolder_and_symlink_inside_are_read(tmp_path):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "a.csv").write_text("0,1\n1,2\n")
    os.symlink(tmp_path / "data" / "a.csv", tmp_path / "b.csv")
    assert load_model(model_with_table(tmp_path, "data/a.csv")).model.a[0].v == (1.0, 2.0)
    assert load_model(model_with_table(tmp_path, "b.csv", "other.toml")).model.a[0].v == (1.0, 2.0)


def test_table_error_quotes_one_short_cell_not_the_row(tmp_path):
    (tmp_path / "a.csv").write_text("x,v\n0,1\n1,alice-the-administrator-with-a-very-long-name,hunter2\n2,hunter2\n")
    message = refused(model_with_table(tmp_path, "a.csv"), r"row 3: expected 2 columns")
    assert "hunter2" not in message and "alice" not in message
    (tmp_path / "b.csv").write_text("x,v\n0,1\nalice,hunter2\n")
    message = refused(model_with_table(tmp_path, "b.csv"), r"table file 'b.csv': row 3: not a number .*got 'alice'\)")
    assert "hunter2" not in message
    (tmp_path / "c.csv").write_text("x,v\n0,1\n1," + "9" * 5000 + "x\n")
    message = refused(model_with_table(tmp_path, "c.csv"), r"row 3: not a number .*got '9{20}'\.\.\.")
    (tmp_path / "d.csv").write_text("x,v\n0,1\n1,inf\n")
    refused(model_with_table(tmp_path, "d.csv"), r"row 3: not finite .*got 'inf'\)")


def test_utf8_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "model.toml"
    path.write_bytes(b"\xef\xbb\xbf" + BASE.format(a='"0.5"').encode())
    assert load_model(path).name == "t"
    (tmp_path / "a.csv").write_bytes(b"\xef\xbb\xbfx,v\n0,1\n1,2\n")
    assert load_model(model_with_table(tmp_path, "a.csv", "tab.toml")).model.a[0].x == (0.0, 1.0)


# Issue 22 item 5: a table cell over csv's 128 KiB field limit and a NUL in a file name were
# internal errors (`field larger than field limit`, `embedded null byte`: exit 4).


@pytest.mark.parametrize("quoted", [True, False], ids=["quoted", "plain"])
def test_a_table_cell_over_128_kib_is_one_line_naming_the_row(tmp_path, quoted):
    long = "1" * (MAX_CELL + 1)
    (tmp_path / "a.csv").write_text("x,v\n0,1\n" + (f'1,"{long}"' if quoted else f"1,{long}") + "\n")
    path = model_with_table(tmp_path, "a.csv")
    refused(path, rf"model\.a\[0\]: table file 'a.csv': row 3, column 2: cell too long \(expected at most {MAX_CELL} characters, got {MAX_CELL + 1}\)$")
    assert_one_line_error(sdpgen_cli("show", str(path)), 2, "sdpgen: error: ", "row 3, column 2: cell too long")


def test_a_nul_in_a_table_file_name_is_a_spec_error(tmp_path):
    path = tmp_path / "model.toml"
    path.write_text(BASE.format(a=json.dumps('table(y[k-1], file="\\u0000.csv")')))
    assert "\\u0000" in path.read_text()  # the expression's own escape: the file name holds a NUL
    refused(path, r"model\.a\[0\]: table file '\\x00.csv': not a valid file name \(expected a name without NUL characters")
    assert_one_line_error(sdpgen_cli("generate", "--list-files", str(path)), 2, "sdpgen: error: ", "not a valid file name")


def test_an_empty_table_file_name_is_called_so(tmp_path):
    refused(model_with_table(tmp_path, ""), r"model\.a\[0\]: table file '': an empty file name \(expected the name of a CSV file")


def test_a_nul_in_a_model_or_data_path_is_a_spec_error(tmp_path):
    with pytest.raises(SpecError, match=r"cannot read the model file: not a valid file name"):
        load_model(str(tmp_path / "a\0.toml"))
    from sdpgen import read_log

    with pytest.raises(SpecError, match=r"cannot read the data file: not a valid file name"):
        read_log(str(tmp_path / "a\0.csv"))


# Issue 22 item 8: float() read other scripts' digits and underscores in table files (fullwidth
# "１.５" was 1.5, and a first row of them was skipped as a header); only ASCII digits are digits.


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("x,v\n0,1\n1,\uff11.\uff15\n", r"row 3: not a number \(expected x, v as an ASCII decimal number such as 1.5 or -2e-3, got '\uff11.\uff15'\)"),
        ("x,v\n0,1\n\u0662,3\n", r"row 3: not a number .*got '\u0662'"),
        ("\uff10,\uff11\n1,2\n2,3\n", r"row 1: not a number .*got '\uff10'"),  # not taken for a header
        ("x,v\n0,1\n1_0,2\n", r"row 3: not a number .*got '1_0'"),
        ("x,v\n0,1\n1,\u00a02\n", r"row 3: not a number"),  # only ASCII spaces around a cell
        ("x,v\n0,1\n1,-Infinity\n", r"row 3: not finite .*got '-Infinity'"),
    ],
)
def test_table_numbers_are_ascii_decimals(tmp_path, text, reason):
    (tmp_path / "a.csv").write_text(text, encoding="utf-8")
    refused(model_with_table(tmp_path, "a.csv"), rf"table file 'a.csv': {reason}")


def test_table_numbers_in_every_ascii_form_are_read(tmp_path):
    (tmp_path / "a.csv").write_text('x,v\n-1.5e0, .5\n0,"3."\n+2E+1,\t-4\n')
    assert load_model(model_with_table(tmp_path, "a.csv")).model.a[0].x == (-1.5, 0.0, 20.0)
