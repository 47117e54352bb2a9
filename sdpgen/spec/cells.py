"""The cells of one CSV line, as table files and data logs write them, in linear time.

Commas separate cells; a cell whose first non-blank character is ``"`` is
quoted (a comma inside it is text, ``""`` is one quote, and what follows the
closing quote up to the next comma is kept), as the ``csv`` module reads it.
Unlike ``csv``, a cell over :data:`~sdpgen.spec.schema.MAX_CELL` characters
is a stated error naming its column, in every column (an ignored one too),
not a library's exception, and nothing is read across a line end.
"""

from __future__ import annotations

from .schema import MAX_CELL

__all__ = ["CellTooLong", "split_cells", "SPACES"]

SPACES = " \t\r\f\v"  # what may stand around a cell: ASCII spaces only (and the CR of a CRLF line end)
_BLANKS = " \t"  # what may stand before the opening quote of a quoted cell


class CellTooLong(Exception):
    """A cell over the limit: its 0-based ``column`` and its ``length`` in characters."""

    def __init__(self, column: int, length: int):
        super().__init__(f"cell too long (expected at most {MAX_CELL} characters, got {length})")
        self.column = column
        self.length = length


def split_cells(line: str, limit: int = MAX_CELL) -> list[str]:
    """The cells of ``line`` (without its line end), quotes resolved, unstripped.

    Raises
    ------
    CellTooLong
        A cell over ``limit`` characters.
    """
    cells = line.split(",") if '"' not in line else _quoted_cells(line)
    if len(line) > limit and max(map(len, cells)) > limit:  # only a line over the limit can hold such a cell
        column = next(column for column, cell in enumerate(cells) if len(cell) > limit)
        raise CellTooLong(column, len(cells[column]))
    return cells


def _quoted_cells(line: str) -> list[str]:
    """Cells of a line with quotes, by ``str.find`` jumps: each character is looked at a bounded number of times."""
    cells: list[str] = []
    start, end = 0, len(line)
    while True:
        begin = start
        while begin < end and line[begin] in _BLANKS:
            begin += 1
        if begin < end and line[begin] == '"':
            parts, position = [], begin + 1
            while True:
                close = line.find('"', position)
                if close < 0:  # no closing quote: the rest of the line, as csv reads it
                    parts.append(line[position:])
                    position = end
                    break
                parts.append(line[position:close])
                if line.startswith('"', close + 1):
                    parts.append('"')
                    position = close + 2
                else:
                    position = close + 1
                    break
            comma = line.find(",", position)
            stop = end if comma < 0 else comma
            cells.append("".join(parts) + line[position:stop])
        else:
            comma = line.find(",", start)
            cells.append(line[start:end if comma < 0 else comma])
        if comma < 0:
            return cells
        start = comma + 1
