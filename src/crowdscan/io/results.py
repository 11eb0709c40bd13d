"""Result files: ``tracks.csv``, ``counts.csv`` and the ``config.toml`` beside them.

Formats (also in ``docs/formats.md``):

``tracks.csv``
    Header ``time,track_id,x,y,vx,vy,existence``; one row per confirmed
    track per frame, in time order.  ``time`` is the frame's stamp in seconds
    of the recording's clock written with 9 decimals (the nanosecond stamp,
    exactly); ``x, y`` metres and ``vx, vy`` m/s in the world frame;
    ``existence`` in [0, 1].  Floats are written with ``repr`` (shortest
    text that reads back to the same float64).  The offline stage's files
    (``crowdscan track`` without ``--causal``) add an eighth column,
    ``interpolated``: ``1`` on a row filled in through an occlusion, ``0``
    elsewhere; readers take either header.
``counts.csv``
    Header ``time,scanner,count``; ``scanner`` is the scanner's LaserScan
    topic, or ``fused`` for an estimate over all scanners; a per-scanner row
    carries that scan's own stamp; ``count`` is the (possibly fractional)
    estimated number of people.

Both are written atomically (temp file + rename): a reader never sees half a
file.  Rows are handed over as columns (:class:`TrackTable`,
:class:`CountTable`) so a tracker produces them with a few array operations per
frame; :class:`TracksWriter` / :class:`CountsWriter` stream them frame by frame.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Self

import numpy as np

from crowdscan.errors import InputError
from crowdscan.io.atomic import atomic_open, atomic_write, ensure_dir
from crowdscan.io.textfile import read_text
from crowdscan.tomlio import dumps_toml
from crowdscan.types import NS_PER_S, BoolArray, FloatArray, IntArray, TrackEstimate

TRACKS_HEADER = ("time", "track_id", "x", "y", "vx", "vy", "existence")
TRACKS_HEADER_INTERPOLATED = (*TRACKS_HEADER, "interpolated")
_TRACK_COLUMNS = ("stamp_ns", "track_id", "x", "y", "vx", "vy", "existence")
COUNTS_HEADER = ("time", "scanner", "count")
FUSED = "fused"


def format_time(stamp_ns: int) -> str:
    """Seconds with exactly 9 decimals, e.g. ``1403201183.698857000`` (exact for int ns)."""
    sign = "-" if stamp_ns < 0 else ""
    sec, ns = divmod(abs(int(stamp_ns)), NS_PER_S)
    return f"{sign}{sec}.{ns:09d}"


def parse_time(text: str) -> int:
    """Inverse of :func:`format_time`; also accepts fewer decimals or an exponent form."""
    t = text.strip()
    neg = t.startswith("-")
    body = t[1:] if neg else t
    if "e" in body.lower() or body.count(".") > 1:
        value = float(t)
        if not math.isfinite(value):
            raise ValueError(f"time {text!r} is not finite")
        return round(value * NS_PER_S)
    sec, _, frac = body.partition(".")
    if (sec and not sec.isdigit()) or (frac and not frac.isdigit()) or not (sec or frac):
        raise ValueError(f"time {text!r} is not a number")
    ns = int(sec or "0") * NS_PER_S + int((frac + "000000000")[:9])
    if len(frac) > 9 and int(frac[9]) >= 5:
        ns += 1
    return -ns if neg else ns


@dataclass(frozen=True, eq=False)
class TrackTable:
    """Rows of ``tracks.csv`` as columns.

    Parameters
    ----------
    stamp_ns : (N,) ndarray of int64
    track_id : (N,) ndarray of int64
    x, y, vx, vy, existence : (N,) ndarray of float64
    interpolated : (N,) ndarray of bool, optional
        The offline stage's flag of rows filled in through an occlusion;
        ``None`` = a file without that column (the causal tracker's).
    """

    stamp_ns: IntArray
    track_id: IntArray
    x: FloatArray
    y: FloatArray
    vx: FloatArray
    vy: FloatArray
    existence: FloatArray
    interpolated: BoolArray | None = None

    def __post_init__(self) -> None:
        n = None
        for name in _TRACK_COLUMNS:
            dtype = np.int64 if name in ("stamp_ns", "track_id") else np.float64
            arr = np.array(getattr(self, name), dtype=dtype).reshape(-1)
            arr.setflags(write=False)
            if n is None:
                n = arr.shape[0]
            elif arr.shape[0] != n:
                raise InputError(f"tracks: column {name} has {arr.shape[0]} rows, expected {n}")
            object.__setattr__(self, name, arr)
        if self.interpolated is not None:
            flag = np.array(self.interpolated, dtype=bool).reshape(-1)
            if flag.shape[0] != n:
                raise InputError(f"tracks: column interpolated has {flag.shape[0]} rows, "
                                 f"expected {n}")
            flag.setflags(write=False)
            object.__setattr__(self, "interpolated", flag)

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])

    @property
    def time(self) -> FloatArray:
        """(N,) seconds."""
        return self.stamp_ns / NS_PER_S

    def take(self, index: IntArray) -> TrackTable:
        """The rows ``index`` (every column, the ``interpolated`` flag included)."""
        flag = None if self.interpolated is None else self.interpolated[index]
        return TrackTable(**{f: getattr(self, f)[index] for f in _TRACK_COLUMNS},
                          interpolated=flag)

    @staticmethod
    def from_estimates(stamp_ns: int, tracks: Sequence[TrackEstimate]) -> TrackTable:
        """The rows of one frame's confirmed tracks."""
        states = np.array([t.state for t in tracks], dtype=np.float64).reshape(-1, 4)
        n = states.shape[0]
        return TrackTable(np.full(n, stamp_ns, np.int64),
                          np.array([t.id for t in tracks], np.int64), states[:, 0],
                          states[:, 1], states[:, 2], states[:, 3],
                          np.array([t.existence for t in tracks], np.float64))

    @staticmethod
    def concat(tables: Iterable[TrackTable]) -> TrackTable:
        """All rows of several tables, in order."""
        ts = list(tables)
        if not ts:
            ints, floats = np.zeros(0, np.int64), np.zeros(0)
            return TrackTable(ints, ints, floats, floats, floats, floats, floats)
        flag = None
        if any(t.interpolated is not None for t in ts):
            flag = np.concatenate([np.zeros(len(t), bool) if t.interpolated is None
                                   else t.interpolated for t in ts])
        return TrackTable(**{f: np.concatenate([getattr(t, f) for t in ts])
                             for f in _TRACK_COLUMNS}, interpolated=flag)


@dataclass(frozen=True, eq=False)
class CountTable:
    """Rows of ``counts.csv`` as columns.

    Parameters
    ----------
    stamp_ns : (N,) ndarray of int64
    scanner : tuple of str, length N
        LaserScan topic, or ``"fused"``.
    count : (N,) ndarray of float64
    """

    stamp_ns: IntArray
    scanner: tuple[str, ...]
    count: FloatArray

    def __post_init__(self) -> None:
        stamps = np.array(self.stamp_ns, dtype=np.int64).reshape(-1)
        count = np.array(self.count, dtype=np.float64).reshape(-1)
        names = (self.scanner,) * stamps.shape[0] if isinstance(self.scanner, str) \
            else tuple(str(s) for s in self.scanner)
        if not stamps.shape[0] == count.shape[0] == len(names):
            raise InputError(f"counts: columns have {stamps.shape[0]}, {len(names)} and "
                             f"{count.shape[0]} rows")
        for name in names:
            if not name or "," in name or "\n" in name:
                raise InputError(f"counts: scanner name {name!r} cannot be written to CSV")
        stamps.setflags(write=False)
        count.setflags(write=False)
        object.__setattr__(self, "stamp_ns", stamps)
        object.__setattr__(self, "scanner", names)
        object.__setattr__(self, "count", count)

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])

    @property
    def time(self) -> FloatArray:
        """(N,) seconds."""
        return self.stamp_ns / NS_PER_S

    @staticmethod
    def concat(tables: Iterable[CountTable]) -> CountTable:
        """All rows of several tables, in order."""
        ts = list(tables)
        return CountTable(np.concatenate([t.stamp_ns for t in ts]) if ts else np.zeros(0, np.int64),
                          tuple(s for t in ts for s in t.scanner),
                          np.concatenate([t.count for t in ts]) if ts else np.zeros(0))


def _times(stamps: list[int]) -> dict[int, str]:
    """Each distinct stamp's text once (a frame's rows share one)."""
    return {s: format_time(s) for s in set(stamps)}


def track_lines(t: TrackTable, interpolated: bool = False) -> list[str]:
    """The ``tracks.csv`` lines of ``t`` (no newline; the ``interpolated`` column optional)."""
    # tolist() gives Python floats; repr is the shortest text that reads back to the
    # same float64
    stamps = t.stamp_ns.tolist()
    time = _times(stamps)
    lines = [f"{time[s]},{i},{x!r},{y!r},{vx!r},{vy!r},{e!r}"
             for s, i, x, y, vx, vy, e in zip(stamps, t.track_id.tolist(),
                                              t.x.tolist(), t.y.tolist(), t.vx.tolist(),
                                              t.vy.tolist(), t.existence.tolist(), strict=True)]
    if not interpolated:
        return lines
    flags = np.zeros(len(t), bool) if t.interpolated is None else t.interpolated
    return [f"{line},{int(f)}" for line, f in zip(lines, flags.tolist(), strict=True)]


def count_lines(t: CountTable) -> list[str]:
    """The ``counts.csv`` lines of ``t`` (no newline)."""
    stamps = t.stamp_ns.tolist()
    time = _times(stamps)
    return [f"{time[s]},{name},{c!r}"
            for s, name, c in zip(stamps, t.scanner, t.count.tolist(), strict=True)]


class _CsvWriter:
    header: tuple[str, ...] = ()

    def __init__(self, path: str | PathLike[str]) -> None:
        self.path = Path(path)
        self.rows = 0
        self._ctx: Any = None
        self._handle: IO[str] | None = None

    def __enter__(self) -> Self:
        self._ctx = atomic_open(self.path, "w")
        self._handle = self._ctx.__enter__()
        self._handle.write(",".join(self.header) + "\n")
        return self

    def _write(self, lines: list[str]) -> None:
        if self._handle is None:
            raise InputError(f"{self.path}: writer is not open (use it in a with block)")
        if lines:
            self._handle.write("\n".join(lines) + "\n")
            self.rows += len(lines)

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        ctx, self._ctx, self._handle = self._ctx, None, None
        ctx.__exit__(exc_type, exc, tb)


class TracksWriter(_CsvWriter):
    """Stream ``tracks.csv`` frame by frame; the file appears complete on leaving ``with``.

    Examples
    --------
    >>> with TracksWriter(out / "tracks.csv") as w:          # doctest: +SKIP
    ...     for result in pipeline.run(recording):
    ...         w.write_estimates(result.frame.stamp_ns, result.tracks)
    """

    header: tuple[str, ...] = TRACKS_HEADER

    def __init__(self, path: str | PathLike[str], *, interpolated: bool = False) -> None:
        super().__init__(path)
        self.interpolated = interpolated
        if interpolated:
            self.header = TRACKS_HEADER_INTERPOLATED

    def write(self, table: TrackTable) -> None:
        """Append rows (with their ``interpolated`` flag when the writer has that column)."""
        self._write(track_lines(table, self.interpolated))

    def write_estimates(self, stamp_ns: int, tracks: Sequence[TrackEstimate]) -> None:
        """Append one frame's confirmed tracks."""
        if tracks:
            self.write(TrackTable.from_estimates(stamp_ns, tracks))


class CountsWriter(_CsvWriter):
    """Stream ``counts.csv``; the file appears complete on leaving ``with``."""

    header = COUNTS_HEADER

    def write(self, table: CountTable) -> None:
        """Append rows."""
        self._write(count_lines(table))

    def write_count(self, stamp_ns: int, scanner: str, count: float) -> None:
        """Append one row (``scanner`` a topic or ``"fused"``)."""
        self.write(CountTable(np.array([stamp_ns]), (scanner,), np.array([count])))


def write_tracks_csv(path: str | PathLike[str], rows: TrackTable | Iterable[TrackTable], *,
                     interpolated: bool = False) -> int:
    """Write ``tracks.csv`` atomically.

    Parameters
    ----------
    path : path-like
    rows : TrackTable or iterable of TrackTable
        E.g. one table per frame (streamed).
    interpolated : bool
        Write the eighth column ``interpolated`` (the offline stage's files;
        a table without the flag writes ``0``).

    Returns
    -------
    int
        Number of rows written.
    """
    with TracksWriter(path, interpolated=interpolated) as w:
        for table in [rows] if isinstance(rows, TrackTable) else rows:
            w.write(table)
    return w.rows


def write_counts_csv(path: str | PathLike[str], rows: CountTable | Iterable[CountTable]) -> int:
    """Write ``counts.csv`` atomically; returns the number of rows."""
    with CountsWriter(path) as w:
        for table in [rows] if isinstance(rows, CountTable) else rows:
            w.write(table)
    return w.rows


def _read_csv(path: str | PathLike[str], header: tuple[str, ...],
              alternative: tuple[str, ...] | None = None) -> list[list[str]]:
    """The rows after the header (``header``, or ``alternative`` when given and found)."""
    p = Path(path)
    text = read_text(p)
    rows = list(csv.reader(text.splitlines()))
    found = tuple(c.strip() for c in rows[0]) if rows else ()
    if alternative is not None and found == alternative:
        header = alternative
    if not rows or found != header:
        got = ",".join(rows[0]) if rows else "an empty file"
        raise InputError(f"{p}: line 1: expected header {','.join(header)}, got {got}")
    out = rows[1:]
    for i, row in enumerate(out):
        if len(row) != len(header):
            raise InputError(f"{p}: line {i + 2}: expected {len(header)} columns, got {len(row)}")
    return out


def read_tracks_csv(path: str | PathLike[str]) -> TrackTable:
    """Read a ``tracks.csv`` back (bad header/row → :class:`InputError` naming the line).

    Either header: the causal tracker's seven columns (``interpolated`` is
    ``None`` then) or the offline stage's eight.
    """
    rows = _read_csv(path, TRACKS_HEADER, TRACKS_HEADER_INTERPOLATED)
    n = len(rows)
    stamps, ids = np.zeros(n, np.int64), np.zeros(n, np.int64)
    vals = np.zeros((n, 5))
    flagged = bool(rows) and len(rows[0]) == len(TRACKS_HEADER_INTERPOLATED)
    flags = np.zeros(n, bool)
    for i, row in enumerate(rows):
        try:
            stamps[i] = parse_time(row[0])
            ids[i] = int(row[1])
            vals[i] = [float(v) for v in row[2:7]]
            if flagged:
                flags[i] = _flag(row[7])
        except ValueError as err:
            raise InputError(f"{path}: line {i + 2}: {err}") from err
    bad = np.argwhere(~np.isfinite(vals))
    if bad.size:
        i, k = (int(v) for v in bad[0])
        raise InputError(f"{path}: line {i + 2}: {TRACKS_HEADER[k + 2]} is {vals[i, k]}")
    return TrackTable(stamps, ids, vals[:, 0], vals[:, 1], vals[:, 2], vals[:, 3], vals[:, 4],
                      interpolated=flags if flagged else None)


def _flag(text: str) -> bool:
    """``0`` / ``1`` of the ``interpolated`` column."""
    t = text.strip()
    if t not in ("0", "1"):
        raise ValueError(f"interpolated {text!r} is not 0 or 1")
    return t == "1"


def read_counts_csv(path: str | PathLike[str]) -> CountTable:
    """Read a ``counts.csv`` back (bad header/row → :class:`InputError` naming the line)."""
    rows = _read_csv(path, COUNTS_HEADER)
    n = len(rows)
    stamps, counts = np.zeros(n, np.int64), np.zeros(n)
    for i, row in enumerate(rows):
        try:
            stamps[i] = parse_time(row[0])
            counts[i] = float(row[2])
        except ValueError as err:
            raise InputError(f"{path}: line {i + 2}: {err}") from err
    return CountTable(stamps, tuple(r[1] for r in rows), counts)


def write_config_toml(out_dir: str | PathLike[str], config: Mapping[str, Any]) -> Path:
    """Write the effective configuration as ``out_dir/config.toml``, atomically.

    Parameters
    ----------
    out_dir : path-like
        Output folder (created if needed).
    config : mapping
        Nested tables of scalars/lists (e.g. :func:`crowdscan.params.params_to_dict`
        of every stage).

    Returns
    -------
    Path
        The file written.
    """
    target = ensure_dir(out_dir) / "config.toml"
    try:
        text = dumps_toml(config)
    except TypeError as err:
        raise InputError(f"{target}: cannot write configuration: {err}") from err
    atomic_write(target, text)
    return target
