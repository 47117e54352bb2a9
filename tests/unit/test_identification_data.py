"""The CSV log reader of identify and validate: the format, and one-line errors for bad data."""

from __future__ import annotations

import csv
import math
import os
import subprocess
import sys
import tracemalloc

import numpy as np
import pytest

from sdpgen.errors import SpecError
from sdpgen.identification.data import MIN_SAMPLES, Log, log_from_arrays, read_log
from sdpgen.spec.schema import MAX_CELL, MAX_DATA_FILE
from tests.conftest import EXAMPLES
from tests.helpers.cli import assert_one_line_error, sdpgen as run_sdpgen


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
    ("u,y\n" + "\n".join(f"{k},{k}" for k in range(5)) + "\n5,abc\n", r"log.csv: row 7, column y: not a number \(expected an ASCII decimal number such as 1.5 or -2e-3, got 'abc'\)"),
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
    ("u,y\n" + "\n".join(f"{k},{FULLWIDTH if k == 3 else k}" for k in range(30)), rf"row 5, column y: not a number \(expected an ASCII decimal number.*got '{FULLWIDTH}'"),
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
    path = _write(tmp_path, text)
    with pytest.raises(SpecError, match=r"got 'xxxxxxxxxxxxxxxxxxxx'\.\.\.\)$") as caught:
        read_log(path)
    assert len(str(caught.value)) - len(str(path)) < 150  # the message past the file name, whatever the temporary folder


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


# Issue 22, "data readers stream": memory proportional to the used columns, one chunk of text at a time.


def _wide_log(path, megabytes: float, unused: int = 40) -> int:
    """A log of ``megabytes`` with ``unused`` ignored columns around u and y; returns its rows."""
    header = "k,t," + ",".join(f"c{index}" for index in range(unused)) + ",u,y\n"
    filler = ",".join("0" for _ in range(unused))
    lines, size, k = [header], len(header), 0
    while size < megabytes * (1 << 20):
        line = f"{k},{k / 100:.2f},{filler},{(-1.0) ** k * 0.5 + 1e-3 * (k % 97):.4f},{0.001 * k:.3f}\n"
        lines.append(line)
        size += len(line)
        k += 1
    path.write_text("".join(lines))
    return k


def _reader_memory(path) -> tuple[int, int, Log]:
    """(peak, retained) bytes that read_log allocates (tracemalloc), and the log."""
    tracemalloc.start()
    try:
        log = read_log(path)
        retained, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak, retained, log


def test_the_reader_streams_memory_is_the_used_columns_and_one_chunk(tmp_path):
    small, large = tmp_path / "small.csv", tmp_path / "large.csv"
    _wide_log(small, 1.0)
    rows = _wide_log(large, 4.0)
    small_peak, small_retained, _ = _reader_memory(small)
    large_peak, large_retained, log = _reader_memory(large)
    assert log.samples == rows
    kept = rows * 3 * 8  # u, y and the row numbers, 8 bytes each
    assert kept <= large_retained < 1.3 * kept + (1 << 16), (large_retained, kept)
    # the work beyond what is kept is one chunk's, whatever the file's size (before: the whole text, several times)
    small_work, large_work = small_peak - small_retained, large_peak - large_retained
    assert large_work < 2 * small_work + (1 << 20), (small_work, large_work)
    assert large_peak < kept + 40 * (1 << 20), (large_peak, kept)


def _reference_read(text: str, names=("u", "y")) -> dict[str, list[float]]:
    """The format of docs/identification.md read the plain way (whole text, csv per line): what the streaming reader must equal."""
    if text.startswith("\ufeff"):
        text = text[1:]
    header, values, rows = None, {name: [] for name in names}, []
    for number, line in enumerate(text.split("\n"), start=1):
        if not line.strip(" \t\r") or line.strip(" \t\r").startswith("#"):
            continue
        cells = [cell.strip(" \t\r") for cell in next(csv.reader([line], skipinitialspace=True))]
        if header is None:
            header = cells
            continue
        for name in names:
            cell = cells[header.index(name)]
            values[name].append(math.nan if cell.lower() in ("", "nan") else float(cell))
        rows.append(number)
    present = [index for index in range(len(rows)) if not any(math.isnan(values[name][index]) for name in names)]
    kept = slice(present[0], present[-1] + 1)
    return {"rows": rows[kept], **{name: column[kept] for name, column in values.items()}}


def _mixed_log(rows: int, plain: bool) -> str:
    """A log over several 1 MiB chunks: a BOM, CRLF ends, multi-byte text in an ignored column; unless plain,
    also comments, blank lines, quoted cells and missing values at the ends."""
    lines = ["\ufeffk,note,u,y"] if plain else ["\ufeff# a log", "k,note,u,y", ""]
    for k in range(rows):
        u, y = f"{(-1.0) ** k * 0.5 + 1e-4 * k:.6g}", f"{math.sin(k / 7):.9g}"
        note = "température ±ü" * (k % 3)
        if not plain and k % 1000 == 7:
            lines.append(f"  # comment {k}")
        if not plain and k % 777 == 3:
            lines.append(f'{k}, "{note}, quoted" ,"{u}", {y}')
        elif not plain and k in (0, rows - 1):
            lines.append(f"{k},{note},,{y}")
        else:
            lines.append(f"{k},{note},{u},{y}")
    return "\r\n".join(lines)  # no line end after the last row


@pytest.mark.parametrize("plain", [True, False], ids=["block path", "line path"])
def test_streaming_reads_what_the_whole_text_says_across_chunks(tmp_path, plain):
    text = _mixed_log(60_000, plain)
    assert len(text.encode()) > 2.5 * (1 << 20)  # several chunks, lines and multi-byte characters across their edges
    path = tmp_path / "log.csv"
    path.write_bytes(text.encode())
    log = read_log(path)
    expected = _reference_read(text)
    assert list(log.rows) == expected["rows"]
    assert np.array_equal(log.u, expected["u"]) and np.array_equal(log.y, expected["y"])
    assert log.u.dtype == np.float64 and log.rows.dtype == np.int64 and not log.u.flags.writeable


def test_a_bad_byte_past_the_first_chunk_is_located_in_the_file(tmp_path):
    good = "u,y\n" + "".join(f"{k % 7},{k}\n" for k in range(300_000))
    path = tmp_path / "log.csv"
    path.write_bytes(good.encode() + b"1,\xff\n")
    with pytest.raises(SpecError, match=rf"log.csv: not UTF-8 text \(byte {len(good) + 2}\)"):
        read_log(path)


# Issue 22 item 5: a quoted cell over csv's 128 KiB field limit (any column, ignored ones too) was
# `field larger than field limit`, an internal error (exit 4); every cell now has that stated limit.


@pytest.mark.parametrize("quoted", [True, False], ids=["quoted", "plain"])
def test_a_cell_over_128_kib_is_one_line_naming_row_and_column(tmp_path, quoted):
    long = "x" * (MAX_CELL + 1)
    rows = [f"{k},note,{k % 3},{k}" for k in range(30)]
    rows[1] = f'1,"{long}",1,1' if quoted else f"1,{long},1,1"
    path = _write(tmp_path, "k,note,u,y\n" + "\n".join(rows) + "\n")
    with pytest.raises(SpecError, match=rf"log.csv: row 3, column 'note': cell too long \(expected at most {MAX_CELL} characters, got {MAX_CELL + 1}\)$"):
        read_log(path)
    result = run_sdpgen("validate", str(EXAMPLES / "paper_example.toml"), str(path))
    assert_one_line_error(result, 2, "sdpgen: error: ", "row 3, column 'note': cell too long")


def test_a_cell_at_the_limit_is_read(tmp_path):
    rows = [f"{k},note,{k % 3},{k}" for k in range(30)]
    rows[1] = f'1,"{"x" * MAX_CELL}",1,1'
    assert read_log(_write(tmp_path, "k,note,u,y\n" + "\n".join(rows) + "\n")).samples == 30


def test_an_input_whose_spread_underflows_is_refused_for_what_it_is(tmp_path):
    """Issue 22 item 8: u of 1e-200 and 2e-200 was 'got 1e-200 in all 30 samples' (std underflows to 0)."""
    rows = "\n".join(f"{1e-200 if k % 2 else 2e-200!r},{k}" for k in range(30))
    with pytest.raises(SpecError, match=r"log.csv: column u: the input's variation is below the resolution of doubles "
                                        r"\(.*got values from 1e-200 to 2e-200 whose standard deviation underflows to 0\)$"):
        read_log(_write(tmp_path, "u,y\n" + rows + "\n"))
    with pytest.raises(SpecError, match=r"the input does not excite the plant .*got 1e-200 in all 30 samples"):
        read_log(_write(tmp_path, "u,y\n" + "\n".join(f"1e-200,{k}" for k in range(30)) + "\n"))
