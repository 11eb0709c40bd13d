"""The offline stage's input: every confirmed track-frame of a causal run, kept compactly.

:class:`TrackletCollector` is fed each frame's :class:`~crowdscan.types.TrackEstimate`
tuple (what :meth:`Tracker.step <crowdscan.tracking.tracker.Tracker.step>`
returns and ``tracks.csv`` is written from) and gives :class:`CausalRows`: one
row per track per frame, grouped by track id and in frame order within a
track, with the filtered mean and covariance the causal filter reported.

Memory: a row is 8 (frame) + 8 (id) + 32 (mean) + 40 (the covariance's 10
distinct entries as float32) + 8 (existence) = 96 bytes; a one-hour, 30 Hz
recording of 45 people on average (4.9 M rows) holds 470 MB.  The
covariances are kept for the smoother, which needs the filtered one of every
row (:mod:`.smoothing`); float32 keeps 7 significant digits of entries that
are themselves rounded filter outputs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crowdscan.types import NS_PER_S, BoolArray, FloatArray, IntArray, TrackEstimate

_IU = np.triu_indices(4)
_FULL = np.zeros((4, 4), np.int64)
_FULL[_IU] = np.arange(10)
_FULL = np.maximum(_FULL, _FULL.T)     # flat index of entry (i, j) in the packed 10
_FULL.setflags(write=False)


Packed = NDArray[np.float32]
"""Covariances as their 10 distinct entries (:func:`pack_cov`)."""


def pack_cov(cov: FloatArray) -> Packed:
    """(..., 4, 4) symmetric covariances → (..., 10) float32 (upper triangle, row-major)."""
    out: Packed = np.asarray(cov)[..., _IU[0], _IU[1]].astype(np.float32)
    return out


def unpack_cov(packed: Packed) -> FloatArray:
    """Inverse of :func:`pack_cov`, as float64."""
    out: FloatArray = np.asarray(packed, np.float64)[..., _FULL]
    return out


@dataclass(frozen=True, eq=False)
class CausalRows:
    """Every reported track-frame of a causal run, grouped by track id.

    Parameters
    ----------
    stamp_ns : (F,) ndarray of int64
        Every frame's stamp, in processing order (frames without tracks too).
    frame : (N,) ndarray of int64
        The row's frame (index into ``stamp_ns``).
    track_id : (N,) ndarray of int64
        Causal track id; rows sorted by ``(track_id, frame)``.
    mean : (N, 4) ndarray
        Filtered person state ``[x, y, vx, vy]`` as reported.
    cov : (N, 10) ndarray of float32
        Its covariance, packed (:func:`pack_cov`).
    existence : (N,) ndarray
    """

    stamp_ns: IntArray
    frame: IntArray
    track_id: IntArray
    mean: FloatArray
    cov: Packed
    existence: FloatArray

    def __len__(self) -> int:
        return int(self.frame.size)

    @staticmethod
    def build(stamp_ns: IntArray, frame: IntArray, track_id: IntArray, mean: FloatArray,
              cov: FloatArray | Packed, existence: FloatArray) -> CausalRows:
        """Rows in any order → sorted by ``(track_id, frame)``; ``cov`` (N, 4, 4) or packed."""
        c = np.asarray(cov)
        packed: Packed = (pack_cov(c.astype(np.float64)) if c.ndim == 3
                          else c.astype(np.float32, copy=False))
        order = np.lexsort((frame, track_id))
        return CausalRows(np.asarray(stamp_ns, np.int64), np.asarray(frame, np.int64)[order],
                          np.asarray(track_id, np.int64)[order],
                          np.asarray(mean, np.float64).reshape(-1, 4)[order],
                          packed.reshape(-1, 10)[order],
                          np.asarray(existence, np.float64)[order])

    def select(self, keep: BoolArray) -> CausalRows:
        """The rows ``keep`` (the frames stay)."""
        return CausalRows(self.stamp_ns, self.frame[keep], self.track_id[keep], self.mean[keep],
                          self.cov[keep], self.existence[keep])

    def track_starts(self) -> IntArray:
        """(T + 1,) the first row of each track id, and ``N``."""
        if not len(self):
            return np.zeros(1, np.int64)
        new = np.flatnonzero(np.diff(self.track_id)) + 1
        return np.concatenate(([0], new, [len(self)])).astype(np.int64)


_Part = tuple[IntArray, IntArray, FloatArray, Packed, FloatArray]
"""One block of rows: frame, track id, mean, packed covariance, existence."""


class TrackletCollector:
    """Keeps every frame's confirmed tracks of a causal run (the offline stage's input).

    Call :meth:`add` once per frame, in processing order, with what the
    tracker reported (an observer of :func:`crowdscan.app.track` does it);
    :meth:`rows` gives them grouped by track.  A frame costs one pass over
    its estimates (their arrays are kept as they are); every :attr:`BLOCK`
    frames they are stacked into arrays and the covariances packed.
    """

    BLOCK = 2048

    def __init__(self) -> None:
        self._stamps: list[int] = []
        self._frame: list[int] = []         # the pending frames that have tracks
        self._rows: list[int] = []          # and their numbers of tracks
        # one flat list per field, not a tuple per track: tuples are objects the
        # garbage collector tracks and rescans, which doubled the cost of collecting
        self._ids: list[int] = []
        self._states: list[FloatArray] = []
        self._covs: list[FloatArray] = []
        self._ex: list[float] = []
        self._blocks: list[_Part] = []

    @property
    def frames(self) -> int:
        """Frames added so far."""
        return len(self._stamps)

    def add(self, stamp_ns: int, tracks: Sequence[TrackEstimate]) -> None:
        """One frame: its stamp and its reported tracks (possibly none)."""
        k = len(self._stamps)
        self._stamps.append(int(stamp_ns))
        if not tracks:
            return
        self._frame.append(k)
        self._rows.append(len(tracks))
        for t in tracks:
            self._ids.append(t.id)
            self._states.append(t.state)
            self._covs.append(t.cov)
            self._ex.append(t.existence)
        if len(self._frame) >= self.BLOCK:
            self._merge()

    def _merge(self) -> None:
        if not self._ids:
            return
        frame = np.repeat(np.array(self._frame, np.int64), self._rows)
        n = frame.size
        # np.array stacks the small arrays in one pass (concatenating them is twice as slow)
        self._blocks.append((frame, np.array(self._ids, np.int64),
                             np.array(self._states, np.float64).reshape(n, 4),
                             pack_cov(np.array(self._covs, np.float64).reshape(n, 4, 4)),
                             np.array(self._ex, np.float64)))
        self._frame, self._rows, self._ids = [], [], []
        self._states, self._covs, self._ex = [], [], []

    def rows(self) -> CausalRows:
        """Every row so far, grouped by track id (see :class:`CausalRows`)."""
        self._merge()
        # one block from here on (the per-block arrays go: one copy less at the peak)
        self._blocks = [_concat(self._blocks)]
        frame, ids, mean, cov, ex = self._blocks[0]
        return CausalRows.build(np.array(self._stamps, np.int64), frame, ids, mean, cov, ex)


def _concat(parts: list[_Part]) -> _Part:
    if not parts:
        return (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 4)),
                np.zeros((0, 10), np.float32), np.zeros(0))
    frame: IntArray = np.concatenate([p[0] for p in parts])
    ids: IntArray = np.concatenate([p[1] for p in parts])
    mean: FloatArray = np.concatenate([p[2] for p in parts])
    cov: Packed = np.concatenate([p[3] for p in parts])
    ex: FloatArray = np.concatenate([p[4] for p in parts])
    return frame, ids, mean, cov, ex


def frame_clock(stamp_ns: IntArray, backward_tolerance: float) -> tuple[FloatArray, IntArray]:
    """Each frame's time on the tracker's clock, seconds, and its epoch.

    The tracker processes a stamp at most ``backward_tolerance`` seconds
    before its last at its current time (so its clock never runs back) and
    restarts on a larger jump back: a new *epoch*, whose tracks are never
    linked to the previous one's (:mod:`crowdscan.tracking.tracker.motion`).

    Returns
    -------
    clock : (F,) ndarray
        Seconds from the first frame (the running maximum of the stamps
        within the epoch).
    epoch : (F,) ndarray of int64
    """
    s = np.asarray(stamp_ns, np.int64)
    clock = np.empty(s.size)
    epoch = np.zeros(s.size, np.int64)
    tol = round(backward_tolerance * NS_PER_S)
    now: int | None = None
    e = 0
    first = int(s[0]) if s.size else 0
    # a loop over frames (a few per second of the recording, cheap)
    for k, t in enumerate(s.tolist()):
        if now is not None and now - t > tol:
            e += 1
            now = None
        now = t if now is None else max(now, t)
        clock[k] = (now - first) / NS_PER_S
        epoch[k] = e
    return clock, epoch


def supported(rows: CausalRows, time: FloatArray) -> BoolArray:
    """Which rows the causal filter updated (measured), not only predicted.

    A prediction only grows the covariance (``P = A P' Aᵀ + Q``, ``Q`` ⪰ 0),
    an update shrinks it: a row is supported when its position variance
    (the trace of the 2 × 2 block) is below the noise-free prediction of
    the row before, ``tr(A P' Aᵀ)``.  A track's first row counts as
    supported.  Exact for any process noise and for the tracker's lead
    (moving the state back along the velocity commutes with ``A``).

    Parameters
    ----------
    rows : CausalRows
    time : (N,) ndarray
        Each row's time, seconds.
    """
    n = len(rows)
    out = np.ones(n, bool)
    if n < 2:
        return out
    same = rows.track_id[1:] == rows.track_id[:-1]
    dt = np.maximum(time[1:] - time[:-1], 0.0)
    prev, cur = rows.cov[:-1].astype(np.float64), rows.cov[1:].astype(np.float64)
    # packed order (upper triangle, row-major): 0 P00, 2 P02, 4 P11, 6 P13, 7 P22, 9 P33
    predicted = (prev[:, 0] + prev[:, 4] + 2.0 * dt * (prev[:, 2] + prev[:, 6])
                 + dt * dt * (prev[:, 7] + prev[:, 9]))
    out[1:] = ~same | (cur[:, 0] + cur[:, 4] < predicted)
    return out


def trailing_coast(rows: CausalRows, time: FloatArray) -> BoolArray:
    """The rows after each track's last supported one (:func:`supported`).

    A track that loses its person is still reported for a while (the
    tracker's ``report_coast``), predicted: no later data confirms it, and
    most of those rows are off the person.
    """
    n = len(rows)
    if not n:
        return np.zeros(0, bool)
    bounds = rows.track_starts()
    index = np.where(supported(rows, time), np.arange(n), -1)
    last = np.maximum.reduceat(index, bounds[:-1])
    out: BoolArray = np.arange(n) > np.repeat(last, np.diff(bounds))
    return out
