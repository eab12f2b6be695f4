"""Writing ``results.csv`` and ``sweep.json``.

``results.csv`` has one row per design of the grid, in grid order, with a header of column names
(:func:`vinedesign.sweep.evaluate.columns`). Numbers are written with Python's shortest
round-trip ``repr``, so reading a cell back gives the model's float exactly; booleans as
``true``/``false``; a missing value (a geometry column of a design that was not built, a NaN) as
an empty cell; text is quoted as RFC 4180 says (``csv.reader`` reads it back). Columns that are
the same on every row of a block are formatted once: in a typical sweep most check columns do
not depend on the varied keys.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Mapping, Sequence, TextIO

import numpy as np


def _quote(text: str) -> str:
    """One CSV cell (RFC 4180 quoting when the text holds a comma, quote or line break)."""
    if any(ch in text for ch in ',"\n\r'):
        return '"' + text.replace('"', '""') + '"'
    return text


def _cell_text(x) -> str:
    """The CSV text of one Python value."""
    if x is None:
        return ""
    if isinstance(x, (bool, np.bool_)):
        return "true" if x else "false"
    if isinstance(x, (float, np.floating)):
        return "" if math.isnan(x) else repr(float(x))
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    return _quote(str(x))


def _constant(col: np.ndarray) -> bool:
    if len(col) == 0 or col.strides == (0,):
        return True
    first = col[0]
    if col.dtype.kind == "f" and math.isnan(first):
        return bool(np.isnan(col).all())
    return bool((col == first).all())


def format_chunk(chunk: Mapping[str, np.ndarray], columns: Sequence[str]) -> str:
    """CSV lines of a chunk of columns (``\n``-terminated).

    One ``%``-format string per chunk: a column with one value in the whole chunk is written into
    the format once; floats go through ``%r`` (shortest round-trip repr), the rest through
    pre-formatted text. About 1 us a varying float cell on this project's CI machine.
    """
    pieces, values = [], []
    n = None
    for c in columns:
        col = np.asarray(chunk[c])
        n = len(col) if n is None else n
        if _constant(col):
            pieces.append(_cell_text(col[0] if len(col) else "").replace("%", "%%"))
        elif col.dtype.kind == "f":
            if np.isnan(col).any():
                pieces.append("%s")
                values.append(["" if math.isnan(x) else repr(x) for x in col.tolist()])
            else:
                pieces.append("%r")
                values.append(col.tolist())
        elif col.dtype == bool:
            pieces.append("%s")
            values.append(np.where(col, "true", "false").tolist())
        elif col.dtype.kind in "iu":
            pieces.append("%d")
            values.append(col.tolist())
        else:
            cache: dict = {}
            cells = []
            for x in col.tolist():
                t = cache.get(x)
                if t is None:
                    t = cache[x] = _cell_text(x)
                cells.append(t)
            pieces.append("%s")
            values.append(cells)
    fmt = ",".join(pieces)
    if not n:
        return ""
    if not values:
        return (fmt % ()+ "\n") * n
    return "\n".join([fmt % row for row in zip(*values)]) + "\n"


class CsvWriter:
    """Streams chunks of columns to ``results.csv``."""

    def __init__(self, path: Path, columns: Sequence[str]):
        self.path = path
        self.columns = list(columns)
        self._file: TextIO = open(path, "w", newline="", encoding="utf-8")
        self._file.write(",".join(_quote(c) for c in self.columns) + "\n")
        self.rows = 0

    def write(self, chunk: Mapping[str, np.ndarray], block_rows: int = 1 << 15) -> None:
        """Append a chunk's rows, formatted in blocks of ``block_rows`` (bounded memory)."""
        n = len(chunk[self.columns[0]])
        for start in range(0, n, block_rows):
            block = {c: chunk[c][start:start + block_rows] for c in self.columns}
            self._file.write(format_chunk(block, self.columns))
        self.rows += n

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> "CsvWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def write_json(path: Path, record: Mapping) -> None:
    """The sweep's record (design hash, axes, counts, timings, versions) as indented JSON."""
    path.write_text(json.dumps(record, indent=2, default=str) + "\n", encoding="utf-8")
