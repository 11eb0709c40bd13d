"""The ``detections.csv`` file: one row per detection per frame.

Written by ``crowdscan detect``::

    time,x,y,intensity,new

``time`` is the frame's time in seconds of the recording's clock (9
decimals), ``x, y`` the world-frame position (metres), ``intensity`` the
normalised density in (0, 1] (1 for clusters) and ``new`` 1 for a newly
appeared maximum — a measurement for the tracker — or 0 for a persisting one.
The file is written atomically; :func:`read_detections_csv` validates every
row (see ``docs/formats.md``).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import numpy as np

from crowdscan.errors import InputError
from crowdscan.io.atomic import atomic_write
from crowdscan.io.textfile import read_text
from crowdscan.types import NS_PER_S, BoolArray, Detections, FloatArray

HEADER = ("time", "x", "y", "intensity", "new")


@dataclass(frozen=True, eq=False)
class DetectionTable:
    """All rows of a ``detections.csv``, sorted by time.

    Parameters
    ----------
    time : (D,) ndarray
        Frame time, seconds.
    xy : (D, 2) ndarray
    intensity : (D,) ndarray
    new : (D,) ndarray of bool
    """

    time: FloatArray
    xy: FloatArray
    intensity: FloatArray
    new: BoolArray

    def __len__(self) -> int:
        return int(self.time.shape[0])

    @staticmethod
    def from_detections(frames: list[Detections]) -> DetectionTable:
        """Stack per-frame :class:`Detections` into one table."""
        if not frames:
            return DetectionTable(np.zeros(0), np.zeros((0, 2)), np.zeros(0), np.zeros(0, bool))
        return DetectionTable(
            np.concatenate([np.full(len(d), d.stamp_ns / NS_PER_S) for d in frames]),
            np.concatenate([d.xy for d in frames]).reshape(-1, 2),
            np.concatenate([d.intensity for d in frames]),
            np.concatenate([d.new for d in frames]).astype(bool))


def format_detections(frames: list[Detections]) -> str:
    """The CSV text of ``frames`` (header first; times 9 decimals, metres 6)."""
    out = io.StringIO()
    out.write(",".join(HEADER) + "\n")
    for d in frames:
        if not len(d):
            continue
        t = f"{d.stamp_ns // NS_PER_S}.{d.stamp_ns % NS_PER_S:09d}"
        for (x, y), inten, new in zip(d.xy.tolist(), d.intensity.tolist(), d.new.tolist(),
                                      strict=True):
            out.write(f"{t},{x:.6f},{y:.6f},{inten:.6f},{int(new)}\n")
    return out.getvalue()


def write_detections_csv(path: str | PathLike[str], frames: list[Detections]) -> None:
    """Write ``detections.csv`` atomically (format in the module docstring)."""
    atomic_write(path, format_detections(frames))


def read_detections_csv(path: str | PathLike[str]) -> DetectionTable:
    """Read a ``detections.csv``.

    Raises
    ------
    InputError
        Missing file, wrong header, a row that does not parse, a non-finite
        value, ``new`` not 0/1, intensity outside (0, 1], or rows out of time
        order — naming the file, line and value.
    """
    p = Path(path)
    text = read_text(p)
    rows = list(csv.reader(io.StringIO(text)))
    if not rows or tuple(c.strip() for c in rows[0]) != HEADER:
        got = ",".join(rows[0]) if rows else "an empty file"
        raise InputError(f"{p}: line 1: expected header {','.join(HEADER)!r}, got {got!r}")
    values = np.zeros((len(rows) - 1, 5))
    for k, row in enumerate(rows[1:]):
        line = k + 2
        if len(row) != 5:
            raise InputError(f"{p}: line {line}: expected 5 columns, got {len(row)}")
        try:
            vals = [float(c) for c in row]
        except ValueError as err:
            raise InputError(f"{p}: line {line}: {err}") from err
        if not all(math.isfinite(v) for v in vals):
            raise InputError(f"{p}: line {line}: non-finite value in {','.join(row)!r}")
        if vals[4] not in (0.0, 1.0):
            raise InputError(f"{p}: line {line}: new = {row[4]!r}, expected 0 or 1")
        if not 0.0 < vals[3] <= 1.0:
            raise InputError(f"{p}: line {line}: intensity = {row[3]!r}, expected (0, 1]")
        values[k] = vals
    if values.shape[0] > 1 and np.any(np.diff(values[:, 0]) < 0):
        bad = int(np.flatnonzero(np.diff(values[:, 0]) < 0)[0]) + 3
        raise InputError(f"{p}: line {bad}: time goes backwards")
    return DetectionTable(values[:, 0], values[:, 1:3], values[:, 3], values[:, 4] == 1.0)
