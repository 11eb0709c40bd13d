"""Column tables as CSV, and as Parquet when pyarrow is installed (``crowdscan[parquet]``).

A table is a mapping of column name → (N,) array or list of strings, every
column as long.  CSV: a header line, then one line per row; integers and
booleans (``1``/``0``) as integers, floats as the shortest text that reads
back to the float rounded to 9 significant decimals after the point
(``nan`` for none), strings as they are (names are checked to need no
quoting where they are made).  Parquet: the same columns, typed (int64,
float64, bool, string), one row group.  Both are written atomically.
"""

from __future__ import annotations

import csv
import importlib.util
import io
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from crowdscan.errors import InputError
from crowdscan.io.atomic import atomic_write

DECIMALS = 9
"""Floats are rounded to this many decimals before they are written to CSV."""


def have_parquet() -> bool:
    """Whether pyarrow can be imported (Parquet files are written beside the CSV ones)."""
    return importlib.util.find_spec("pyarrow") is not None


def _length(columns: Mapping[str, Any]) -> int:
    lengths = {name: len(col) for name, col in columns.items()}
    if len(set(lengths.values())) > 1:
        raise InputError(f"table columns differ in length: {lengths}")
    return next(iter(lengths.values()), 0)


def _text(col: Any) -> list[str]:
    """One column's cells as text."""
    if isinstance(col, np.ndarray):
        if col.dtype == bool:
            return ["1" if v else "0" for v in col.tolist()]
        if np.issubdtype(col.dtype, np.integer):
            return [str(v) for v in col.tolist()]
        if np.issubdtype(col.dtype, np.floating):
            return [repr(v) if v == v else "nan"
                    for v in np.round(col.astype(np.float64), DECIMALS).tolist()]
    return [str(v) for v in col]


def csv_text(columns: Mapping[str, Any]) -> str:
    """The table as CSV text (module docstring)."""
    n = _length(columns)
    cells = [_text(c) for c in columns.values()]
    lines = [",".join(columns)]
    lines += [",".join(row) for row in zip(*cells, strict=True)] if n else []
    return "\n".join(lines) + "\n"


def write_parquet(path: str | os.PathLike[str], columns: Mapping[str, Any]) -> Path:
    """Write the table as Parquet, atomically (needs pyarrow)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    target = Path(path)
    _length(columns)
    data = {name: (col if isinstance(col, np.ndarray) else pa.array(list(col), pa.string()))
            for name, col in columns.items()}
    buf = io.BytesIO()
    pq.write_table(pa.table(data), buf)
    atomic_write(target, buf.getvalue())
    return target


def write_table(path: str | os.PathLike[str], columns: Mapping[str, Any], *,
                parquet: bool | None = None) -> list[Path]:
    """Write ``path`` (``….csv``) and, with pyarrow, ``….parquet`` beside it.

    ``parquet``: None = when pyarrow is installed.  Returns the files written.
    """
    target = Path(path)
    atomic_write(target, csv_text(columns))
    out = [target]
    if have_parquet() if parquet is None else parquet:
        out.append(write_parquet(target.with_suffix(".parquet"), columns))
    return out


def read_csv_table(path: str | os.PathLike[str],
                   required: Sequence[str] = ()) -> dict[str, list[str]]:
    """Read a CSV table back as columns of text (missing file or column → InputError)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError as err:
        raise InputError(f"{p}: no such file") from err
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{p}: cannot read: {err}") from err
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise InputError(f"{p}: empty file (expected a header line)")
    header = rows[0]
    for name in required:
        if name not in header:
            raise InputError(f"{p}: line 1: no column {name!r} (columns: {','.join(header)})")
    for k, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise InputError(f"{p}: line {k + 2}: expected {len(header)} columns, got {len(row)}")
    return {name: [r[i] for r in rows[1:]] for i, name in enumerate(header)}
