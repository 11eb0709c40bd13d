"""``tracks.csv`` and ``gt.csv`` as :class:`~crowdscan.analytics.samples.Samples`, quickly.

The measures need float seconds, not the exact nanosecond stamps, so a
well-formed file is parsed by numpy in one call (``np.loadtxt``, about ten
times faster than the row-by-row readers for the hundred thousand rows of a
minute of ``hall``).  Anything it does not take — a wrong header, a
malformed or non-finite value, an empty file — goes to the strict reader
(:func:`crowdscan.io.results.read_tracks_csv`,
:func:`crowdscan.io.groundtruth.read_gt_csv`), which gives the one-line error
naming the line, or reads what the fast path would not.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from os import PathLike
from pathlib import Path

import numpy as np

from crowdscan.analytics.samples import Samples
from crowdscan.io.groundtruth import REQUIRED, read_gt_csv
from crowdscan.io.results import TRACKS_HEADER, read_tracks_csv
from crowdscan.types import FloatArray


def _fast_columns(path: Path, names: Sequence[str], optional: Sequence[str] = (),
                  exact_header: Sequence[str] | None = None) -> dict[str, FloatArray] | None:
    """The named columns as float64, or None when the file needs the strict reader."""
    try:
        with path.open(encoding="utf-8") as f:
            header = [h.strip() for h in f.readline().rstrip("\r\n").split(",")]
    except (OSError, UnicodeDecodeError):
        return None
    if exact_header is not None and tuple(header) != tuple(exact_header):
        return None
    wanted = [*names, *(c for c in optional if c in header)]
    if any(c not in header for c in names):
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")      # "input contained no data" → strict reader
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, dtype=np.float64,
                              usecols=[header.index(c) for c in wanted], encoding="utf-8")
    except (ValueError, UserWarning, OSError):
        return None
    if not np.isfinite(data).all():
        return None
    return {c: data[:, i] for i, c in enumerate(wanted)}


def tracks_samples(path: str | PathLike[str]) -> Samples:
    """The rows of a ``tracks.csv`` (errors: :func:`~crowdscan.io.results.read_tracks_csv`'s)."""
    cols = _fast_columns(Path(path), TRACKS_HEADER, exact_header=TRACKS_HEADER)
    if cols is None:
        t = read_tracks_csv(path)
        return Samples.of(t.track_id, t.time, t.x, t.y, t.vx, t.vy)
    return Samples.of(cols["track_id"].astype(np.int64), cols["time"], cols["x"], cols["y"],
                      cols["vx"], cols["vy"])


def truth_samples(path: str | PathLike[str]) -> Samples:
    """The rows of a ``gt.csv`` (absent ``vx, vy``: zeros; errors: ``read_gt_csv``'s)."""
    cols = _fast_columns(Path(path), REQUIRED, optional=("vx", "vy"))
    if cols is None:
        g = read_gt_csv(path)
        return Samples.of(g.person_id, g.time, g.x, g.y, g.vx, g.vy)
    zeros = np.zeros_like(cols["x"])
    return Samples.of(cols["person_id"].astype(np.int64), cols["time"], cols["x"], cols["y"],
                      cols.get("vx", zeros), cols.get("vy", zeros))
