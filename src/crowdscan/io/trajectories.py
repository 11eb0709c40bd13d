"""Readers for the ETH / UCY pedestrian trajectory files (OpenTraj layout).

Two layouts exist:

- ``obsmat.txt`` (ETH ``eth``, ``hotel``; UCY ``zara01``, ``zara02``,
  ``students03``): 8 whitespace-separated columns
  ``frame, id, x, z, y, vx, vz, vy`` (z = vz = 0);
- ``students001.txt`` (UCY ``students01``): 4 columns ``frame, id, x, y``.

In every file one row step is 0.4 s; the frame number steps by a constant per
row step (6 in ``eth``, 10 in the others), which the reader infers.

Sources: Pellegrini et al., "You'll never walk alone", ICCV 2009 (ETH);
Lerner, Chrysanthou & Lischinski, "Crowds by example", Eurographics 2007 (UCY),
as collected by OpenTraj (Amirian et al. 2020).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import numpy as np

from crowdscan.errors import InputError
from crowdscan.io.textfile import read_text
from crowdscan.types import FloatArray, IntArray

ROW_PERIOD = 0.4
"""Seconds between two consecutive annotation rows of one person."""


@dataclass(frozen=True, eq=False)
class Trajectories:
    """Annotated pedestrian positions, one row per person per sample.

    Parameters
    ----------
    time : (R,) ndarray of float64
        Seconds since the file's first frame.
    person_id : (R,) ndarray of int64
    x, y : (R,) ndarray of float64
        Positions in metres (the data set's world frame).
    source : str
        The file they came from.

    Rows are sorted by ``(person_id, time)``.
    """

    time: FloatArray
    person_id: IntArray
    x: FloatArray
    y: FloatArray
    source: str = ""

    def __len__(self) -> int:
        return int(self.time.shape[0])

    @property
    def ids(self) -> IntArray:
        """(P,) the distinct person ids, ascending."""
        out: IntArray = np.unique(self.person_id)
        return out

    def peak_count(self) -> int:
        """Largest number of people annotated at one sample time."""
        _, counts = np.unique(np.round(self.time / ROW_PERIOD).astype(np.int64),
                              return_counts=True)
        return int(counts.max()) if counts.size else 0


def _parse(path: Path) -> list[list[float]]:
    text = read_text(path)
    rows: list[list[float]] = []
    width: int | None = None
    for lineno, line in enumerate(text.splitlines(), start=1):
        fields = line.split()
        if not fields:
            continue
        if width is None:
            if len(fields) not in (4, 8):
                raise InputError(
                    f"{path}: line {lineno}: {len(fields)} columns; expected 8 "
                    "(frame,id,x,z,y,vx,vz,vy) or 4 (frame,id,x,y)")
            width = len(fields)
        if len(fields) != width:
            raise InputError(f"{path}: line {lineno}: {len(fields)} columns, expected {width}")
        try:
            values = [float(f) for f in fields]
        except ValueError as err:
            raise InputError(f"{path}: line {lineno}: not a number: {line.strip()!r}") from err
        if not all(math.isfinite(v) for v in values):
            raise InputError(f"{path}: line {lineno}: non-finite value: {line.strip()!r}")
        rows.append(values)
    if not rows:
        raise InputError(f"{path}: no trajectory rows")
    return rows


def read_trajectories(path: str | PathLike[str]) -> Trajectories:
    """Read an ETH/UCY ``obsmat.txt`` or ``students001.txt`` file.

    Parameters
    ----------
    path
        The file.

    Returns
    -------
    Trajectories
        Times in seconds from the first frame (row step 0.4 s).

    Raises
    ------
    InputError
        Missing file, wrong number of columns, non-numeric or non-finite
        values (naming file and line), non-integer frame/id, or a frame
        numbering without a constant step.
    """
    p = Path(path)
    data = np.array(_parse(p), dtype=np.float64)
    frame, pid = data[:, 0], data[:, 1]
    if data.shape[1] == 8:
        x, y = data[:, 2], data[:, 4]
    else:
        x, y = data[:, 2], data[:, 3]
    for name, col in (("frame", frame), ("id", pid)):
        bad = np.flatnonzero(col != np.round(col))
        if bad.size:
            raise InputError(f"{p}: line {bad[0] + 1}: {name} {col[bad[0]]} is not an integer")
    frames = np.unique(frame)
    steps = np.diff(frames)
    # the annotation step is the smallest gap between distinct frames; gaps
    # where nobody is annotated are multiples of it
    step = float(steps.min()) if steps.size else 1.0
    if steps.size and np.any(np.abs(steps / step - np.round(steps / step)) > 1e-6):
        raise InputError(f"{p}: frame numbers do not advance by a constant step {step:g}")
    time = (frame - frames[0]) / step * ROW_PERIOD
    ids = pid.astype(np.int64)
    order = np.lexsort((time, ids))
    return Trajectories(time[order], ids[order], x[order].copy(), y[order].copy(), str(p))
