"""``tracks.csv`` / ``counts.csv`` appended as a live run goes, flushed every second, rotated.

The files of ``crowdscan track`` appear whole or not at all
(:mod:`crowdscan.io.atomic`); a live run has no end to wait for, so
``crowdscan live --out DIR`` appends instead, in the same format
(:mod:`crowdscan.io.results`, byte for byte the rows ``track --causal``
writes):

* rows are buffered and written and flushed at most :attr:`LiveCsv.flush_s`
  (1 s) apart and on close, so a crash loses at most the last second;
* the current file is always ``DIR/tracks.csv`` (``counts.csv``) and starts
  with its header; it is *rotated* — renamed ``tracks.N.csv`` with the next
  free ``N`` = 1, 2, … — when it has grown past ``rotate_bytes`` (0 = never)
  or, with ``hourly``, when the wall clock's hour changes; a file already
  there when the run starts is rotated the same way, never overwritten.
"""

from __future__ import annotations

import time
from pathlib import Path
from types import TracebackType
from typing import IO, Self

from crowdscan.io.results import (
    COUNTS_HEADER,
    TRACKS_HEADER,
    CountTable,
    TrackTable,
    count_lines,
    track_lines,
)


def rotated_name(path: Path) -> Path:
    """``tracks.csv`` → the first free ``tracks.N.csv`` beside it (N = 1, 2, …)."""
    n = 1
    while (target := path.with_name(f"{path.stem}.{n}{path.suffix}")).exists():
        n += 1
    return target


class LiveCsv:
    """One appended CSV file (module docstring): buffered, flushed each second, rotated.

    Parameters
    ----------
    path : Path
        The current file (``DIR/tracks.csv``).
    header : tuple of str
    rotate_bytes : int
        Rotate once the file is larger (0 = never).
    hourly : bool
        Also rotate when the wall clock's hour changes.
    flush_s : float
        Largest time between writes to the file, seconds.
    """

    def __init__(self, path: Path, header: tuple[str, ...], *, rotate_bytes: int = 0,
                 hourly: bool = False, flush_s: float = 1.0) -> None:
        self.path = path
        self.header = header
        self.rotate_bytes = rotate_bytes
        self.hourly = hourly
        self.flush_s = flush_s
        self.rows = 0
        self.rotations = 0
        self._buffer: list[str] = []
        self._handle: IO[str] | None = None
        self._flushed = time.monotonic()
        self._hour = self._clock_hour()

    @staticmethod
    def _clock_hour() -> int:
        return int(time.time() // 3600)

    def __enter__(self) -> Self:
        if self.path.exists():
            self.path.rename(rotated_name(self.path))
        self._open()
        return self

    def _open(self) -> None:
        self._handle = self.path.open("w", encoding="utf-8", newline="")
        self._handle.write(",".join(self.header) + "\n")
        self._handle.flush()

    def add(self, lines: list[str]) -> None:
        """Buffer rows; write them when the last write is :attr:`flush_s` old."""
        self._buffer += lines
        self.rows += len(lines)
        if time.monotonic() - self._flushed >= self.flush_s:
            self.flush()

    def flush(self) -> None:
        """Write and flush the buffered rows now; rotate when due."""
        if self._handle is None:
            return
        if self._buffer:
            self._handle.write("\n".join(self._buffer) + "\n")
            self._buffer = []
        self._handle.flush()
        self._flushed = time.monotonic()
        hour = self._clock_hour()
        if ((self.rotate_bytes and self._handle.tell() > self.rotate_bytes)
                or (self.hourly and hour != self._hour)):
            self._hour = hour
            self._handle.close()
            self.path.rename(rotated_name(self.path))
            self.rotations += 1
            self._open()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._handle is not None:
            if self._buffer:
                self._handle.write("\n".join(self._buffer) + "\n")
                self._buffer = []
            self._handle.close()
            self._handle = None


class LiveResults:
    """``tracks.csv`` and ``counts.csv`` of a live run (:class:`LiveCsv` each)."""

    def __init__(self, out_dir: Path, *, rotate_bytes: int = 0, hourly: bool = False) -> None:
        self.tracks = LiveCsv(out_dir / "tracks.csv", TRACKS_HEADER,
                              rotate_bytes=rotate_bytes, hourly=hourly)
        self.counts = LiveCsv(out_dir / "counts.csv", COUNTS_HEADER,
                              rotate_bytes=rotate_bytes, hourly=hourly)

    def __enter__(self) -> Self:
        self.tracks.__enter__()
        try:
            self.counts.__enter__()
        except BaseException:
            self.tracks.__exit__(None, None, None)
            raise
        return self

    def write(self, tracks: TrackTable, counts: CountTable) -> None:
        """One frame's rows."""
        if len(tracks):
            self.tracks.add(track_lines(tracks))
        self.counts.add(count_lines(counts))

    def flush(self) -> None:
        """Write what is buffered (the run calls it at least every second)."""
        self.tracks.flush()
        self.counts.flush()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        try:
            self.tracks.__exit__(exc_type, exc, tb)
        finally:
            self.counts.__exit__(exc_type, exc, tb)
