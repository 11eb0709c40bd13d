"""Ground truth of a recording: ``gt.csv``, one row per person per frame.

Columns (header line first)::

    time,person_id,x,y,vx,vy,hits,hits_0,…,hits_{S-1}[,left_x,left_y,right_x,right_y]

``time`` is in seconds of the recording's clock (the frame's stamp, 9
decimals); ``hits`` counts the returns on the person in that frame over all
scanners and ``hits_k`` those of scanner ``k`` (order of ``scanners.toml``);
the foot columns are present in legs mode only.  See ``docs/formats.md``.
"""

from __future__ import annotations

import csv
import io
import math
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import numpy as np

from crowdscan.errors import InputError
from crowdscan.io.atomic import atomic_write
from crowdscan.io.textfile import read_text
from crowdscan.types import NS_PER_S, FloatArray, GroundTruth, IntArray

REQUIRED = ("time", "person_id", "x", "y")
FOOT_COLUMNS = ("left_x", "left_y", "right_x", "right_y")


def _ro(array: np.ndarray) -> np.ndarray:
    out = np.array(array, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class GroundTruthTable:
    """One row per person per frame, columns as arrays, sorted by ``(time, person_id)``.

    Parameters
    ----------
    time : (R,) ndarray of float64
        Frame time in seconds (recording clock).
    person_id : (R,) ndarray of int64
    x, y, vx, vy : (R,) ndarray of float64
        True centre and velocity.
    hits : (R,) ndarray of int64
        Returns on this person in this frame, all scanners.
    hits_per_scanner : (R, S) ndarray of int64
    scanner_names : tuple of str
        The S scanners, in ``scanners.toml`` order.
    left, right : (R, 2) ndarray of float64 or None
        Foot centres (legs mode only).
    """

    time: FloatArray
    person_id: IntArray
    x: FloatArray
    y: FloatArray
    vx: FloatArray
    vy: FloatArray
    hits: IntArray
    hits_per_scanner: IntArray
    scanner_names: tuple[str, ...]
    left: FloatArray | None = None
    right: FloatArray | None = None

    def __post_init__(self) -> None:
        n = np.asarray(self.time).shape[0]
        for name in ("time", "x", "y", "vx", "vy"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != (n,):
                raise InputError(f"ground truth: {name} has shape {value.shape}, expected ({n},)")
            object.__setattr__(self, name, _ro(value))
        for name in ("person_id", "hits"):
            value = np.asarray(getattr(self, name), dtype=np.int64)
            if value.shape != (n,):
                raise InputError(f"ground truth: {name} has shape {value.shape}, expected ({n},)")
            object.__setattr__(self, name, _ro(value))
        hps = np.asarray(self.hits_per_scanner, dtype=np.int64)
        if hps.ndim != 2 or hps.shape[0] != n:
            raise InputError(f"ground truth: hits_per_scanner has shape {hps.shape}, "
                             f"expected ({n}, S)")
        if hps.shape[1] != len(self.scanner_names):
            raise InputError(f"ground truth: {hps.shape[1]} hit columns for "
                             f"{len(self.scanner_names)} scanners")
        object.__setattr__(self, "hits_per_scanner", _ro(hps))
        object.__setattr__(self, "scanner_names", tuple(self.scanner_names))
        for name in ("left", "right"):
            value = getattr(self, name)
            if value is not None:
                arr = np.asarray(value, dtype=np.float64)
                if arr.shape != (n, 2):
                    raise InputError(f"ground truth: {name} has shape {arr.shape}, "
                                     f"expected ({n}, 2)")
                object.__setattr__(self, name, _ro(arr))
        if n and np.any(np.diff(self.time) < 0):
            raise InputError("ground truth: rows are not sorted by time")
        # frame boundaries, computed once so per-frame access is a slice
        if n:
            starts = np.flatnonzero(np.r_[True, self.time[1:] != self.time[:-1]])
        else:
            starts = np.zeros(0, np.int64)
        object.__setattr__(self, "_starts", starts)
        stops = np.r_[starts[1:], n] if n else starts
        object.__setattr__(self, "_stops", stops.astype(np.int64))

    def __len__(self) -> int:
        return int(self.time.shape[0])

    @property
    def has_feet(self) -> bool:
        """True when foot centres are known (legs mode)."""
        return self.left is not None and self.right is not None

    @property
    def frame_times(self) -> FloatArray:
        """(F,) the distinct frame times, ascending."""
        out: FloatArray = self.time[self._starts]  # type: ignore[attr-defined]
        return out

    def frames(self) -> Iterator[tuple[float, slice]]:
        """Yield ``(time, rows)`` per frame; ``rows`` is a slice into every column.

        Example: ``for t, s in gt.frames(): xy = np.c_[gt.x[s], gt.y[s]]``.
        """
        starts: IntArray = self._starts  # type: ignore[attr-defined]
        stops: IntArray = self._stops  # type: ignore[attr-defined]
        for a, b in zip(starts.tolist(), stops.tolist(), strict=True):
            yield float(self.time[a]), slice(a, b)

    def xy(self, rows: slice | IntArray | None = None) -> FloatArray:
        """(k, 2) centres of ``rows`` (all rows when ``None``)."""
        sel = slice(None) if rows is None else rows
        out: FloatArray = np.stack((self.x[sel], self.y[sel]), axis=-1)
        return out

    def ground_truth(self) -> Iterator[GroundTruth]:
        """Yield one :class:`crowdscan.types.GroundTruth` per frame."""
        for t, s in self.frames():
            yield GroundTruth(round(t * NS_PER_S), self.person_id[s], self.xy(s))

    def select(self, rows: slice | IntArray) -> GroundTruthTable:
        """A table of only ``rows``."""
        return GroundTruthTable(
            self.time[rows], self.person_id[rows], self.x[rows], self.y[rows],
            self.vx[rows], self.vy[rows], self.hits[rows], self.hits_per_scanner[rows],
            self.scanner_names,
            None if self.left is None else self.left[rows],
            None if self.right is None else self.right[rows])


def _fmt(value: float) -> str:
    return f"{value:.6f}"


def write_gt_csv(path: str | PathLike[str], table: GroundTruthTable) -> None:
    """Write ``table`` to ``path`` atomically (format in the module docstring).

    Times get 9 decimals (nanoseconds), positions and velocities 6 (µm, µm/s).
    """
    s = len(table.scanner_names)
    header = ["time", "person_id", "x", "y", "vx", "vy", "hits"]
    header += [f"hits_{k}" for k in range(s)]
    if table.has_feet:
        header += list(FOOT_COLUMNS)
    lines = [",".join(header)]
    time = [f"{t:.9f}" for t in table.time.tolist()]
    cols: list[list[str]] = [time, [str(v) for v in table.person_id.tolist()]]
    for arr in (table.x, table.y, table.vx, table.vy):
        cols.append([_fmt(v) for v in arr.tolist()])
    cols.append([str(v) for v in table.hits.tolist()])
    for k in range(s):
        cols.append([str(v) for v in table.hits_per_scanner[:, k].tolist()])
    if table.left is not None and table.right is not None:
        for arr in (table.left[:, 0], table.left[:, 1], table.right[:, 0], table.right[:, 1]):
            cols.append([_fmt(v) for v in arr.tolist()])
    lines.extend(",".join(row) for row in zip(*cols, strict=True))
    atomic_write(path, "\n".join(lines) + "\n")


def read_gt_csv(path: str | PathLike[str]) -> GroundTruthTable:
    """Read a ``gt.csv``.

    Only ``time, person_id, x, y`` are required; absent ``vx, vy, hits``
    read as zeros, absent ``hits_k`` as no scanner columns, absent foot
    columns as ``None``.  Rows are re-sorted by ``(time, person_id)``.
    Scanner names come from a ``scanners.toml`` in the same folder when it
    lists as many scanners as there are ``hits_k`` columns (else ``scanner_k``).

    Raises
    ------
    InputError
        Missing file or required column (naming the column), or a line with
        a missing, non-numeric or NaN value (naming the line).
    """
    p = Path(path)
    text = read_text(p)
    reader = csv.reader(io.StringIO(text))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration as err:
        raise InputError(f"{p}: empty file, expected a header line") from err
    for name in REQUIRED:
        if name not in header:
            raise InputError(f"{p}: missing column {name!r} (header: {','.join(header)})")
    col = {name: i for i, name in enumerate(header)}
    hit_cols = []
    k = 0
    while f"hits_{k}" in col:
        hit_cols.append(f"hits_{k}")
        k += 1
    feet = all(c in col for c in FOOT_COLUMNS)
    wanted = [*REQUIRED, *(c for c in ("vx", "vy", "hits") if c in col), *hit_cols,
              *(FOOT_COLUMNS if feet else ())]
    idx = [col[c] for c in wanted]
    values: list[list[float]] = []
    for lineno, row in enumerate(reader, start=2):
        if not row or all(not f.strip() for f in row):
            continue
        if len(row) != len(header):
            raise InputError(f"{p}: line {lineno}: {len(row)} fields, header has {len(header)}")
        try:
            vals = [float(row[i]) for i in idx]
        except ValueError as err:
            raise InputError(f"{p}: line {lineno}: not a number: {','.join(row)!r}") from err
        for name, v in zip(wanted, vals, strict=True):
            if not math.isfinite(v):
                raise InputError(f"{p}: line {lineno}: {name} is {v}")
        values.append(vals)
    data = np.array(values, dtype=np.float64).reshape(-1, len(wanted))
    at = {name: data[:, i] for i, name in enumerate(wanted)}
    n = data.shape[0]
    zeros = np.zeros(n)
    order = np.lexsort((at["person_id"], at["time"]))
    def get(name: str) -> FloatArray:
        out: FloatArray = at.get(name, zeros)[order]
        return out
    hps = (np.stack([get(c) for c in hit_cols], axis=1) if hit_cols else np.zeros((n, 0)))
    left = np.stack((get("left_x"), get("left_y")), axis=1) if feet else None
    right = np.stack((get("right_x"), get("right_y")), axis=1) if feet else None
    return GroundTruthTable(
        get("time"), get("person_id").astype(np.int64), get("x"), get("y"), get("vx"),
        get("vy"), get("hits").astype(np.int64), hps.astype(np.int64),
        _scanner_names(p, len(hit_cols)), left, right)


def _scanner_names(path: Path, n: int) -> tuple[str, ...]:
    """Topics from a ``scanners.toml`` beside ``path`` when it lists ``n``; else ``scanner_k``."""
    toml = path.parent / "scanners.toml"
    if n and toml.is_file():
        try:
            table = tomllib.loads(toml.read_text(encoding="utf-8"))
            topics = [str(s["topic"]) for s in table.get("scanner", [])]
        except (OSError, ValueError, KeyError, TypeError):
            topics = []
        if len(topics) == n:
            return tuple(topics)
    return tuple(f"scanner_{i}" for i in range(n))
