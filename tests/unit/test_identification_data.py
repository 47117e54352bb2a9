"""The CSV log reader of identify and validate: the format, and one-line errors for bad data."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from sdpgen.errors import SpecError
from sdpgen.identification.data import MIN_SAMPLES, Log, log_from_arrays, read_log
from sdpgen.spec.schema import MAX_DATA_FILE


def _rows(count: int = 30, signals: bool = False) -> list[str]:
    rows = []
    for k in range(count):
        u = (-1.0) ** k * 0.5 + 0.01 * k
        cells = [str(k), f"{0.1 * k:.2f}", repr(u), repr(0.2 * k)] + ([repr(1.0 + k)] if signals else [])
        rows.append(",".join(cells))
    return rows


def _write(tmp_path, text: str, name: str = "log.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _good(tmp_path, signals: bool = False, count: int = 30):
    header = "k,t,u,y" + (",w" if signals else "")
    return _write(tmp_path, "\n".join([header, *_rows(count, signals)]) + "\n")


def test_reads_u_y_and_ignores_other_columns(tmp_path):
    log = read_log(_good(tmp_path))
    assert isinstance(log, Log) and log.samples == len(log) == 30
    assert log.u[1] == pytest.approx(-0.49) and log.y[3] == pytest.approx(0.6)
    assert log.signals == {} and log.source.endswith("log.csv")
    assert list(log.rows) == list(range(2, 32))  # 1-based file lines: the header is line 1
    assert not log.u.flags.writeable


def test_signals_in_the_order_asked_comments_blank_lines_bom_crlf_and_spaces(tmp_path):
    lines = ["\ufeff# logged on the rig", "", " k , w , y , u ", "# a comment between"]
    lines += [f"{k}, {1.0 + k} ,{0.2 * k}, {(-1.0) ** k}" for k in range(25)]
    lines.insert(10, "   ")
    path = tmp_path / "log.csv"
    path.write_bytes("\r\n".join(lines).encode("utf-8"))
    log = read_log(path, signals=["w"])
    assert list(log.signals) == ["w"] and log.samples == 25
    assert log.signals["w"][0] == 1.0 and log.u[1] == -1.0
    assert log.rows[0] == 5  # the line of the first sample


def test_quoted_cells(tmp_path):
    text = '"k","u","y"\n' + "\n".join(f'"{k}","{(-1) ** k}","{k}"' for k in range(20))
    assert read_log(_write(tmp_path, text)).samples == 20


def test_missing_rows_at_the_ends_are_dropped(tmp_path):
    rows = _rows(30)
    rows[0] = "0,0.0,,0.0"  # empty u
    rows[1] = "1,0.1,NaN,0.2"
    rows[-1] = "29,2.9,0.5,nan"
    log = read_log(_write(tmp_path, "\n".join(["k,t,u,y", *rows])))
    assert log.samples == 27
    assert list(log.rows[[0, -1]]) == [4, 30]
    assert np.isfinite(log.u).all() and np.isfinite(log.y).all()


def test_missing_in_an_ignored_column_is_no_matter(tmp_path):
    rows = [f"{'' if k == 5 else k},x{k},{(-1) ** k},{k}" for k in range(20)]
    assert read_log(_write(tmp_path, "\n".join(["k,t,u,y", *rows]))).samples == 20


def test_from_arrays_follows_the_same_rules():
    u = np.r_[np.nan, np.sin(np.arange(30.0))]
    log = log_from_arrays(u, np.arange(31.0), {"w": np.ones(31)})
    assert log.samples == 30 and list(log.rows[:2]) == [1, 2] and list(log.signals) == ["w"]
    with pytest.raises(SpecError, match=r"<arrays>: sample 3, column y: missing value inside the record"):
        log_from_arrays(np.sin(np.arange(30.0)), np.r_[0.0, 1.0, 2.0, np.nan, np.arange(26.0)])
    with pytest.raises(SpecError, match=r"<arrays>: sample 2: u is not finite"):
        log_from_arrays(np.r_[0.0, 1.0, np.inf, np.arange(27.0)], np.arange(30.0))
    with pytest.raises(SpecError, match=r"arrays of different lengths \(expected one length, got u 30, y 29\)"):
        log_from_arrays(np.sin(np.arange(30.0)), np.arange(29.0))
    with pytest.raises(SpecError, match=r"<arrays>: y: not a sequence \(expected a 1-D array"):
        log_from_arrays(np.arange(30.0), np.zeros((30, 2)))


FULLWIDTH = "\uff11.\uff15"  # float() reads 1.5
ARABIC_INDIC = "\u0663\u0665"  # float() reads 35.0
NBSP_AROUND = "\u00a01\u00a0"  # only ASCII spaces around a cell are spaces

BAD = [
    # (file text, the message's pattern)
    ("k,u\n" + "\n".join(f"{k},{k}" for k in range(30)), r"log.csv: header \(row 1\): missing column y \(expected a header row naming u, y; the header has 'k', 'u'\)"),
    ("k,t\n" + "\n".join(f"{k},{k}" for k in range(30)), r"missing columns u, y \(expected"),
    ("0.5,1.5\n" + "\n".join(f"{k},{k}" for k in range(30)), r"missing columns u, y .*the header has '0.5', '1.5'"),
    ("u,y,u\n" + "\n".join(f"{k},{k},{k}" for k in range(30)), r"header \(row 1\): column 'u' named twice \(expected distinct column names, got columns 1 and 3\)"),
    ("u,y\n" + "\n".join(f"{k},{k}" for k in range(5)) + "\n5,abc\n", r"log.csv: row 7, column y: not a number \(expected a decimal number in ASCII digits, such as 1.5 or -2e-3, got 'abc'\)"),
    ("u,y\n1,2\n3,4,5\n", r"row 3: wrong number of cells \(expected 2 as in the header, got 3\)"),
    ("u,y\n1,2\n3\n", r"row 3: wrong number of cells \(expected 2 as in the header, got 1\)"),
    ("u,y\n" + "\n".join(f"{k},{k}" for k in range(19)), rf"log.csv: samples: too few samples \(expected at least {MIN_SAMPLES} rows with u, y, got 19\)"),
    ("u,y\n" + "\n".join(f",{k}" for k in range(30)), r"samples: too few samples \(expected at least 20 rows with u, y, got 0\)"),
    ("u,y\n" + "\n".join(f"1.5,{k}" for k in range(30)), r"log.csv: column u: the input does not excite the plant \(expected u to take at least 2 distinct values, got 1.5 in all 30 samples\)"),
    ("u,y\n" + "\n".join(f"{k},{'' if k == 12 else k}" for k in range(30)), r"log.csv: row 14, column y: missing value inside the record \(expected a number: only rows at the start or the end"),
    ("u,y\n" + "\n".join(f"{k},{'nan' if k == 12 else k}" for k in range(30)), r"row 14, column y: missing value inside the record"),
    ("u,y\n" + "\n".join(f"{'inf' if k == 3 else k},{k}" for k in range(30)), r"log.csv: row 5, column u: not finite \(expected a finite number, or an empty cell or nan for a missing value, got 'inf'\)"),
    ("u,y\n" + "\n".join(f"{k},{'-Infinity' if k == 3 else k}" for k in range(30)), r"row 5, column y: not finite .*got '-Infinity'"),
    ("u,y\n" + "\n".join(f"{k},{'1e999' if k == 3 else k}" for k in range(30)), r"row 5, column y: not finite \(expected a finite double, got '1e999'\)"),
    ("u,y\n" + "\n".join(f"{k},{'1_000' if k == 3 else k}" for k in range(30)), r"row 5, column y: not a number .*got '1_000'"),
    ("u,y\n" + "\n".join(f"{k},{'0x10' if k == 3 else k}" for k in range(30)), r"row 5, column y: not a number .*got '0x10'"),
    # issue 22 item 8: only ASCII digits are digits (float() reads fullwidth and Arabic-Indic ones)
    ("u,y\n" + "\n".join(f"{k},{FULLWIDTH if k == 3 else k}" for k in range(30)), rf"row 5, column y: not a number \(expected a decimal number in ASCII digits.*got '{FULLWIDTH}'"),
    ("u,y\n" + "\n".join(f"{ARABIC_INDIC if k == 3 else k},{k}" for k in range(30)), rf"row 5, column u: not a number .*got '{ARABIC_INDIC}'"),
    ("u,y\n" + "\n".join(f"{k},{NBSP_AROUND if k == 3 else k}" for k in range(30)), r"row 5, column y: not a number"),
    ("u,y\n" + "\n".join(f"{k},{'__import__(1)' if k == 3 else k}" for k in range(30)), r"not a number .*got '__import__\(1\)'"),
    ("", r"log.csv: header: no header row \(expected a row naming the columns u, y, got an empty file\)"),
    ("# only a comment\n\n", r"header: no header row"),
]


@pytest.mark.parametrize("text, pattern", BAD, ids=[f"bad{index}" for index in range(len(BAD))])
def test_bad_data_is_one_line(tmp_path, text, pattern):
    with pytest.raises(SpecError, match=pattern) as caught:
        read_log(_write(tmp_path, text))
    assert "\n" not in str(caught.value)
    assert isinstance(caught.value, ValueError)


def test_a_long_bad_cell_is_quoted_short(tmp_path):
    text = "u,y\n" + "\n".join(f"{k},{'x' * 5000 if k == 3 else k}" for k in range(30))
    with pytest.raises(SpecError, match=r"got 'xxxxxxxxxxxxxxxxxxxx'\.\.\.\)$") as caught:
        read_log(_write(tmp_path, text))
    assert len(str(caught.value)) < 200


def test_missing_signal_column_is_named(tmp_path):
    with pytest.raises(SpecError, match=r"missing column w \(expected a header row naming u, y, w; the header has 'k', 't', 'u', 'y'\)"):
        read_log(_good(tmp_path), signals=("w",))
    with pytest.raises(SpecError, match=r"missing columns v, w"):
        read_log(_good(tmp_path), signals=("v", "w"))


def test_signal_names_are_checked(tmp_path):
    path = _good(tmp_path, signals=True)
    with pytest.raises(SpecError, match=r"signals: named twice or as u or y .*got 'u'"):
        read_log(path, signals=("u",))
    with pytest.raises(SpecError, match=r"signals: named twice or as u or y .*got 'w'"):
        read_log(path, signals=("w", "w"))
    with pytest.raises(SpecError, match=r"signals: expected a sequence of column names, got the string 'w'"):
        read_log(path, signals="w")
    with pytest.raises(SpecError, match=r"signals: not a column name"):
        read_log(path, signals=("",))
    assert list(read_log(path, signals=("w",)).signals["w"][:2]) == [1.0, 2.0]


def test_the_header_listing_is_cut(tmp_path):
    header = ",".join(f"c{index}" for index in range(40))
    with pytest.raises(SpecError, match=r"the header has 'c0', .*'c11', \.\.\.\)$"):
        read_log(_write(tmp_path, header + "\n"))


def test_files_go_through_the_safe_reader(tmp_path):
    with pytest.raises(SpecError, match=r"nothere.csv: cannot read the data file: not found"):
        read_log(tmp_path / "nothere.csv")
    with pytest.raises(SpecError, match=r"cannot read the data file: not a regular file"):
        read_log(tmp_path)
    fifo = tmp_path / "fifo.csv"
    os.mkfifo(fifo)
    with pytest.raises(SpecError, match=r"fifo.csv: cannot read the data file: not a regular file"):
        read_log(fifo)  # never blocks: opened without waiting for a writer
    big = tmp_path / "big.csv"
    with open(big, "wb") as stream:
        stream.truncate(MAX_DATA_FILE + 1)
    with pytest.raises(SpecError, match=rf"big.csv: data file too large \(expected at most {MAX_DATA_FILE} bytes, got more\)"):
        read_log(big)
    assert MAX_DATA_FILE == 64 << 20


def test_not_utf8(tmp_path):
    path = tmp_path / "latin.csv"
    path.write_bytes(b"u,y\n1,2\n\xe9,3\n")
    with pytest.raises(SpecError, match=r"latin.csv: not UTF-8 text \(byte 8\)"):
        read_log(path)


def test_a_long_digit_run_that_is_not_a_number_is_refused_at_once(tmp_path):
    """Issue 22 item 2: the number pattern was quadratic on digits that do not end as a number
    (100 000 digits then x: over 120 s in identify and validate)."""
    rows = [f"{k},{k}" for k in range(30)]
    rows[5] = "5," + "1" * 100_000 + "x"
    path = _write(tmp_path, "u,y\n" + "\n".join(rows) + "\n")
    code = "import sys; from sdpgen.identification.data import read_log; read_log(sys.argv[1])"
    try:
        result = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=30)
    except subprocess.TimeoutExpired:
        pytest.fail("a 100 000-digit cell hangs the data reader")
    assert "log.csv: row 7, column y: not a number" in result.stderr and "got '11111111111111111111'..." in result.stderr
