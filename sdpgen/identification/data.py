"""Logged plant data: the CSV format ``sdpgen identify`` and ``sdpgen validate`` read.

One header row names the columns; ``u`` (the input) and ``y`` (the output)
are required, the measured signals are the columns the caller names, and
every other column (``k``, ``t``, ...) is ignored: its cells are not read as
numbers (only their size, at most :data:`~sdpgen.spec.schema.MAX_CELL`
characters, is checked). Lines whose first non-blank character is ``#`` and
blank lines are skipped; the text is UTF-8 (a byte-order mark is allowed);
cells are separated by commas, with spaces around them tolerated, and may be
quoted (:mod:`sdpgen.spec.cells`).

The file is read as a stream, a chunk at a time: what stays in memory is the
used columns (8 bytes a value) and the row numbers, whatever the file's
other columns hold, and the time is linear in the file's size.

Missing values: an empty cell or ``nan`` (any case) in a column that is used
makes its row missing. Missing rows are dropped at the start and the end of
the record only; a missing row inside the record is an error, because
dropping it would shift every lag after it (the samples must stay equally
spaced). Infinities are an error. At least :data:`MIN_SAMPLES` samples must
remain, and the input must take at least two distinct values (a constant
input does not excite the plant).

Every error is one :class:`~sdpgen.errors.SpecError` line,
``FILE: FIELD: what is wrong (expected ..., got ...)``, quoting at most a
short excerpt of one bad cell; nothing in the file is evaluated as code.
"""

from __future__ import annotations

import codecs
import math
from array import array
from itertools import repeat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator, Mapping, Sequence

import numpy as np

from ..errors import SpecError, located
from ..expr.numbers import DECIMAL, NUMBER_FORM, decimal
from ..expr.parse import SHORT, excerpt, short
from ..spec.cells import SPACES, CellTooLong, split_cells
from ..spec.files import FileRefused, limited_chunks
from ..spec.schema import MAX_CELL, MAX_DATA_FILE

__all__ = ["Log", "read_log", "log_from_arrays", "float_vector", "MIN_SAMPLES", "MAX_DATA_FILE"]

#: The fewest samples a record may have (after missing rows at its ends are dropped);
#: identification asks for more (:data:`sdpgen.identification.identify.MIN_IDENTIFICATION_SAMPLES`).
MIN_SAMPLES = 20

_MISSING = {"", "nan", "+nan", "-nan"}
_INFINITE = {"inf", "+inf", "-inf", "infinity", "+infinity", "-infinity"}
_SHOWN_NAMES = 12  # header names listed in a message, at most


@dataclass(frozen=True, eq=False)
class Log:
    """A logged record: the input u, the output y and the measured signals, equally spaced.

    ``rows`` holds, for each kept sample, its 1-based line number in the file
    (for a log made from arrays, its 0-based index there). The arrays are
    read-only.
    """

    source: str
    u: np.ndarray
    y: np.ndarray
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    rows: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

    @property
    def samples(self) -> int:
        """The number of samples N."""
        return len(self.y)

    def __len__(self) -> int:
        return len(self.y)

    def series(self, name: str) -> np.ndarray:
        """The samples of one logged quantity: ``"y"``, ``"u"`` or a measured signal's name."""
        if name == "y":
            return self.y
        if name == "u":
            return self.u
        return self.signals[name]

    def head(self, samples: int) -> Log:
        """The record's first ``samples`` samples (a fit on part of the record), the same source."""
        return Log(source=self.source, u=self.u[:samples], y=self.y[:samples],
                   signals={name: values[:samples] for name, values in self.signals.items()}, rows=self.rows[:samples])


def read_log(path: str | Path, signals: Sequence[str] = ()) -> Log:
    """Read a CSV log: the columns ``u``, ``y`` and the measured ``signals``, in the order asked.

    The file must be a regular file of at most ``MAX_DATA_FILE`` bytes
    (64 MiB). See the module docstring (and docs/identification.md) for
    the format and the rules.

    Raises
    ------
    SpecError
        One line naming the file, the row or column, and what is wrong.
    """
    source = str(path)
    names = _requested(source, signals)
    try:
        with limited_chunks(Path(path), MAX_DATA_FILE) as chunks:
            columns, rows = _read_columns(source, names, _text_blocks(source, chunks)).arrays()
    except FileRefused as exc:
        reason = f"data file {exc}" if str(exc).startswith("too large") else f"cannot read the data file: {exc}"
        raise SpecError(located(source, "", reason)) from None
    return _checked_log(source, names, columns, rows, "row")


def _text_blocks(source: str, chunks: Iterable[bytes]) -> Iterator[tuple[int, str]]:
    """(1-based number of its first line, text) of each block of whole lines, a chunk's worth at a time.

    Only one chunk (and the start of a line it does not end) is held at a
    time; a b"\\n" never lies inside a UTF-8 sequence, so each block decodes
    on its own. A byte-order mark at the start is skipped.
    """
    pending: list[bytes] = []  # the start of a line no chunk has ended yet
    offset = 0  # bytes of the file before the pending ones
    number = 1
    for chunk in chunks:
        end = chunk.rfind(b"\n")
        if end < 0:
            pending.append(chunk)
            continue
        pending.append(chunk[:end])
        block = b"".join(pending)
        pending = [chunk[end + 1:]]
        text = _decoded(source, block, offset)
        yield number, text
        number += text.count("\n") + 1
        offset += len(block) + 1
    block = b"".join(pending)
    if block:
        yield number, _decoded(source, block, offset)


def _decoded(source: str, block: bytes, offset: int) -> str:
    """``block`` (at byte ``offset`` of the file) as text; a UTF-8 byte-order mark is allowed at the start."""
    skip = 3 if offset == 0 and block.startswith(codecs.BOM_UTF8) else 0
    try:
        return block[skip:].decode("utf-8") if skip else block.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError(located(source, "", f"not UTF-8 text (byte {offset + skip + exc.start})")) from None


def _read_columns(source: str, names: tuple[str, ...], blocks: Iterator[tuple[int, str]]) -> _LogColumns:
    """The used columns (doubles) and the line number of each row, one block of lines in memory at a time."""
    columns = None
    for first, text in blocks:
        if columns is not None:
            columns.add(first, text)
            continue
        lines = text.split("\n")
        index = next((index for index, line in enumerate(lines) if _is_data(line)), None)
        if index is not None:
            columns = _LogColumns(source, names, first + index, lines[index])
            columns.add(first + index + 1, "\n".join(lines[index + 1:]))
    if columns is None:
        raise SpecError(located(source, "header", f"no header row (expected a row naming the columns {', '.join(names)}, got an empty file)"))
    return columns


class _LogColumns:
    """The used columns of a log being read (doubles) and the line number of each row.

    A block of lines in which every line is a row of plain cells (no quote,
    no comment, no blank line, every count right, every cell a finite
    number) is taken whole, column by column; any other block line by line,
    which also finds the first bad cell and says what is wrong with it.
    """

    def __init__(self, source: str, names: tuple[str, ...], header_row: int, header_line: str):
        self.source, self.names = source, names
        self.header = [cell.strip(SPACES) for cell in _split(source, f"header (row {header_row})", header_line)]
        self.positions = _positions(source, header_row, self.header, names)
        self.width, self.needed = len(self.header), max(self.positions) + 1
        # growing in place (an array's realloc does not copy a large block), 8 bytes a value
        self.values, self.rows = [array("d") for _ in names], array("q")

    def add(self, first: int, text: str) -> None:
        if not text:
            return
        lines = text.split("\n")
        if '"' not in text and "#" not in text and self._plain(first, lines):
            return
        for number, line in enumerate(lines, start=first):
            if _is_data(line):
                self._row(number, line)

    def arrays(self) -> tuple[list[np.ndarray], np.ndarray]:
        """The columns and the row numbers as numpy arrays (on the same memory, not copied)."""
        return [_as_array(values, np.float64) for values in self.values], _as_array(self.rows, np.int64)

    def _plain(self, first: int, lines: list[str]) -> bool:
        """Take a block of plain rows whole; False (nothing taken) when it is not one."""
        if set(map(str.count, lines, repeat(","))) != {self.width - 1} or max(map(len, lines)) > MAX_CELL:
            return False
        cells = ",".join(lines).split(",")
        block = []
        for position in self.positions:
            column = list(map(str.strip, cells[position::self.width], repeat(SPACES)))
            if not all(map(DECIMAL.fullmatch, column)):
                return False
            parsed = array("d", map(float, column))
            if not np.isfinite(np.frombuffer(parsed)).all():
                return False
            block.append(parsed)
        for values, parsed in zip(self.values, block):
            values.extend(parsed)
        self.rows.extend(range(first, first + len(lines)))
        return True

    def _row(self, number: int, line: str) -> None:
        if '"' in line:
            cells = _split(self.source, f"row {number}", line, self.header)
            count = len(cells)
        else:  # counted first, then split only as far as the last used column
            count = line.count(",") + 1
            if count == self.width and len(line) > MAX_CELL:
                _split(self.source, f"row {number}", line, self.header)  # a cell over the limit, in any column
            cells = line.split(",", self.needed)
        if count != self.width:
            raise SpecError(located(self.source, f"row {number}", f"wrong number of cells (expected {self.width} as in the header, got {count})"))
        for values, position, name in zip(self.values, self.positions, self.names):
            values.append(_cell(self.source, number, name, cells[position].strip(SPACES)))
        self.rows.append(number)


def _is_data(line: str) -> bool:
    """Neither blank nor a ``#`` comment."""
    stripped = line.lstrip(SPACES)
    return bool(stripped) and stripped[0] != "#"


def _split(source: str, where: str, line: str, header: list[str] | None = None) -> list[str]:
    """The cells of one line; a cell over the limit names its row and column (by name when the header has one)."""
    try:
        return split_cells(line)
    except CellTooLong as exc:
        name = header[exc.column] if header is not None and exc.column < len(header) else ""
        column = excerpt(name, SHORT) if name else str(exc.column + 1)
        raise SpecError(located(source, f"{where}, column {column}", str(exc))) from None


def _as_array(values: array, dtype: type) -> np.ndarray:
    """The values of an ``array.array`` as a numpy array on the same memory."""
    return np.frombuffer(values, dtype=dtype) if len(values) else np.zeros(0, dtype=dtype)


def log_from_arrays(u: Iterable[float], y: Iterable[float], signals: Mapping[str, Iterable[float]] | None = None,
                    source: str = "<arrays>") -> Log:
    """A :class:`Log` from arrays, with the rules of :func:`read_log` (missing values are NaN).

    Raises
    ------
    SpecError
        Arrays of different lengths, infinities, missing values inside the
        record, too few samples, a constant input.
    """
    given = dict(signals or {})
    names = _requested(source, tuple(given))
    arrays = [float_vector(source, name, values) for name, values in zip(names, [u, y, *given.values()])]
    if len({len(array) for array in arrays}) > 1:
        lengths = ", ".join(f"{name} {len(array)}" for name, array in zip(names, arrays))
        raise SpecError(located(source, "", f"arrays of different lengths (expected one length, got {lengths})"))
    for name, array in zip(names, arrays):
        if np.isinf(array).any():
            index = int(np.flatnonzero(np.isinf(array))[0])
            raise SpecError(located(source, f"sample {index}", f"{name} is not finite (expected a finite number or NaN for missing, got {array[index]!r})"))
    return _checked_log(source, names, arrays, np.arange(len(arrays[0])), "sample")


def float_vector(source: str, name: str, values: object, length: int | None = None) -> np.ndarray:
    """``values`` as a new 1-D float array (``length`` values when given), or one ``SpecError`` line naming ``name``."""
    try:
        array = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise SpecError(located(source, name, "not numbers (expected a sequence of floats)")) from None
    if array.ndim != 1:
        raise SpecError(located(source, name, f"not a sequence (expected a 1-D array, got {array.ndim} dimensions)"))
    if length is not None and len(array) != length:
        raise SpecError(located(source, name, f"wrong length (expected {length} values, one per sample of u, got {len(array)})"))
    return array


def _requested(source: str, signals: Sequence[str]) -> tuple[str, ...]:
    """``u``, ``y`` and the signal names, checked: distinct, non-empty strings other than u and y."""
    if isinstance(signals, str):
        raise SpecError(located(source, "signals", f"expected a sequence of column names, got the string {excerpt(signals, SHORT)}"))
    names = ["u", "y"]
    for name in signals:
        if not isinstance(name, str) or not name.strip():
            raise SpecError(located(source, "signals", f"not a column name (expected a non-empty string, got {short(repr(name))})"))
        if name in names:
            raise SpecError(located(source, "signals", f"named twice or as u or y (expected distinct measured-signal columns, got {short(repr(name))})"))
        names.append(name)
    return tuple(names)


def _positions(source: str, row: int, header: list[str], names: tuple[str, ...]) -> list[int]:
    """The column of each requested name; duplicates and missing names are errors."""
    seen: dict[str, int] = {}
    for position, name in enumerate(header):
        if name and name in seen:
            raise SpecError(located(source, f"header (row {row})", f"column {excerpt(name, SHORT)} named twice (expected distinct column names, got columns {seen[name] + 1} and {position + 1})"))
        seen.setdefault(name, position)
    missing = [name for name in names if name not in seen]
    if missing:
        shown = ", ".join(excerpt(name, SHORT) for name in header[:_SHOWN_NAMES]) + (", ..." if len(header) > _SHOWN_NAMES else "")
        plural = "s" if len(missing) > 1 else ""
        raise SpecError(located(source, f"header (row {row})", f"missing column{plural} {', '.join(missing)} (expected a header row naming {', '.join(names)}; the header has {shown})"))
    return [seen[name] for name in names]


def _cell(source: str, row: int, name: str, cell: str) -> float:
    """The number in ``cell``; NaN when it is missing (empty or nan)."""
    value = decimal(cell)
    if value is not None:
        if math.isfinite(value):
            return value
        raise SpecError(located(source, f"row {row}, column {name}", f"not finite (expected a finite double, got {excerpt(cell, SHORT)})"))
    lowered = cell.lower()
    if lowered in _MISSING:
        return math.nan
    if lowered in _INFINITE:
        raise SpecError(located(source, f"row {row}, column {name}", f"not finite (expected a finite number, or an empty cell or nan for a missing value, got {excerpt(cell, SHORT)})"))
    raise SpecError(located(source, f"row {row}, column {name}", f"not a number (expected {NUMBER_FORM}, got {excerpt(cell, SHORT)})"))


def _checked_log(source: str, names: tuple[str, ...], columns: list[np.ndarray], rows: np.ndarray, unit: str) -> Log:
    """The record with missing rows at its ends dropped, after the rules on missing values, length and excitation."""
    missing = np.zeros(len(rows), dtype=bool)
    for column in columns:
        missing |= np.isnan(column)
    if missing.all():
        raise SpecError(located(source, "samples", f"too few samples (expected at least {MIN_SAMPLES} {unit}s with {', '.join(names)}, got 0)"))
    first, last = int(np.argmin(missing)), len(missing) - 1 - int(np.argmin(missing[::-1]))  # the first and last present rows
    inside = np.flatnonzero(missing[first:last + 1])
    if len(inside):
        index = first + int(inside[0])
        name = next(name for name, column in zip(names, columns) if np.isnan(column[index]))
        raise SpecError(located(
            source, f"{unit} {rows[index]}, column {name}",
            "missing value inside the record (expected a number: only rows at the start or the end of the record may have "
            "missing values, since dropping a row inside it would shift every lag after it; got an empty cell or nan)",
        ))
    kept = slice(first, last + 1)  # views: the arrays are the reader's own (or float_vector's copies)
    columns = [column[kept] for column in columns]
    rows = rows[kept]
    if len(rows) < MIN_SAMPLES:
        raise SpecError(located(source, "samples", f"too few samples (expected at least {MIN_SAMPLES} {unit}s with {', '.join(names)}, got {len(rows)})"))
    u = columns[0]
    low, high = float(np.min(u)), float(np.max(u))  # two distinct values, without sorting a copy
    if not low < high:
        raise SpecError(located(
            source, "column u",
            f"the input does not excite the plant (expected u to take at least 2 distinct values, got {short(repr(low))} in all {len(u)} samples)",
        ))
    if not np.std(u) > 0.0:
        raise SpecError(located(
            source, "column u",
            f"the input's variation is below the resolution of doubles (expected a standard deviation of u that is not 0 "
            f"in double precision, got values from {short(repr(low))} to {short(repr(high))} whose standard deviation underflows to 0)",
        ))
    for array in (*columns, rows):
        array.setflags(write=False)
    return Log(source=source, u=u, y=columns[1], signals=dict(zip(names[2:], columns[2:])), rows=rows)
