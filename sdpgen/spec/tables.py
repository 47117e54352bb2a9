"""Table files: the two-column CSV data of ``table(ARG, file="name.csv")``."""

from __future__ import annotations

import math
from pathlib import Path

from ..errors import SpecError, located
from ..expr.numbers import NUMBER_FORM, decimal_or_word
from ..expr.parse import SHORT, excerpt, parse_expression, short
from .cells import SPACES, CellTooLong, split_cells
from .files import FileRefused, contained_path, read_limited
from .schema import MAX_TABLE_FILE, Spec

__all__ = ["read_table_file", "table_files"]


def table_files(spec: Spec) -> tuple[Path, ...]:
    """The CSV files the tables of a loaded model read, in the order they appear, each once.

    What a build that regenerates the C must depend on besides the model
    file itself (``sdpgen generate --list-files``, the CMake module). The
    expressions of ``[model]`` and ``[plant]`` are parsed again with a
    reader that records each file; a spec that did not come from a file
    reads none.
    """
    found: list[Path] = []

    def recorder(field_name: str):
        def read(file: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
            data = read_table_file(spec.source, field_name, file)
            path = contained_path(Path(spec.source).parent, file).resolve()
            if path not in found:
                found.append(path)
            return data

        return read

    for label, section in (("model", spec.model), ("plant", spec.plant)):
        if section is None:
            continue
        texts = [(f"{label}.a[{i}]", text) for i, text in enumerate(section.a_text)] + [(f"{label}.b", section.b_text)]
        for field_name, text in texts:
            if "table" in text:  # a number, or an expression without a table, reads nothing
                parse_expression(text, spec.source, field_name, ("y", "u") + section.signals, read_table=recorder(field_name))
    return tuple(found)

def read_table_file(source: str, field_name: str, file: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Two columns (x, v) from a CSV file relative to the model file.

    Blank lines and lines starting with ``#`` are skipped, and so is a first
    row that is not numeric (a header). The file must be a regular file of at
    most ``MAX_TABLE_FILE`` bytes in the model file's folder or below. Errors
    name the CSV row and quote at most one short cell.
    """

    def bad(what: str) -> SpecError:
        return SpecError(located(source, field_name, f"table file {short(repr(file))}: {what}"))

    try:
        path = contained_path(Path(source).parent, file)
        raw = read_limited(path, MAX_TABLE_FILE)
    except FileRefused as exc:
        if str(exc) == "not found":
            raise bad(f"not found (expected a CSV file in the model file's folder or below, got {short(repr(file))})") from None
        raise bad(str(exc)) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise bad(f"not UTF-8 text (byte {exc.start})") from None
    x: list[float] = []
    v: list[float] = []
    seen_data = False
    for number, line in enumerate(text.splitlines(), start=1):
        try:
            cells = [cell.strip(SPACES) for cell in split_cells(line)]
        except CellTooLong as exc:
            raise bad(f"row {number}, column {exc.column + 1}: {exc}") from None
        if not any(cells) or cells[0].startswith("#"):
            continue
        if len(cells) != 2:
            raise bad(f"row {number}: expected 2 columns (x, v), got {len(cells)}")
        values = [decimal_or_word(cell) for cell in cells]
        if None in values:
            cell = cells[values.index(None)]
            if not seen_data and not x and not _read_as_number(cell):
                seen_data = True  # a header row
                continue
            raise bad(f"row {number}: not a number (expected x, v as {NUMBER_FORM}, got {excerpt(cell, SHORT)})")
        seen_data = True
        for cell, value in zip(cells, values):
            if not math.isfinite(value):
                raise bad(f"row {number}: not finite (expected finite numbers, got {excerpt(cell, SHORT)})")
        if x and not values[0] > x[-1]:
            raise bad(f"row {number}: breakpoints must be strictly increasing (expected x > {x[-1]!r}, got {values[0]!r})")
        x.append(values[0])
        v.append(values[1])
    if len(x) < 2:
        raise bad(f"needs at least 2 data rows (expected >= 2, got {len(x)})")
    return tuple(x), tuple(v)


def _read_as_number(cell: str) -> bool:
    """Whether Python's ``float()`` reads ``cell`` (``１.５``, ``1_0``, ``inf``): not a header's name, a bad number."""
    try:
        float(cell)
    except ValueError:
        return False
    return True
