"""Table files: the two-column CSV data of ``table(ARG, file="name.csv")``."""

from __future__ import annotations

import csv
import math
from pathlib import Path

from ..errors import SpecError, located

__all__ = ["read_table_file"]

def read_table_file(source: str, field_name: str, file: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Two columns (x, v) from a CSV file relative to the model file.

    Blank lines and lines starting with ``#`` are skipped, and so is a first
    row that is not numeric (a header). Errors name the CSV row.
    """
    path = Path(source).parent / file

    def bad(what: str) -> SpecError:
        return SpecError(located(source, field_name, f"table file {file!r}: {what}"))

    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise bad(f"not found (expected a CSV file beside the model file, got {str(path)!r})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise bad(f"cannot be read ({getattr(exc, 'strerror', None) or exc})") from None
    x: list[float] = []
    v: list[float] = []
    seen_data = False
    for number, row in enumerate(csv.reader(text.splitlines()), start=1):
        cells = [cell.strip() for cell in row]
        if not any(cells) or cells[0].startswith("#"):
            continue
        if len(cells) != 2:
            raise bad(f"row {number}: expected 2 columns (x, v), got {len(cells)}")
        try:
            values = [float(cell) for cell in cells]
        except ValueError:
            if not seen_data and not x:
                seen_data = True  # a header row
                continue
            raise bad(f"row {number}: not a number (expected x, v as numbers, got {','.join(cells)!r})") from None
        seen_data = True
        for value in values:
            if not math.isfinite(value):
                raise bad(f"row {number}: not finite (expected finite numbers, got {','.join(cells)!r})")
        if x and not values[0] > x[-1]:
            raise bad(f"row {number}: breakpoints must be strictly increasing (expected x > {x[-1]!r}, got {values[0]!r})")
        x.append(values[0])
        v.append(values[1])
    if len(x) < 2:
        raise bad(f"needs at least 2 data rows (expected >= 2, got {len(x)})")
    return tuple(x), tuple(v)
