"""Where two tracklets touch: the places a causal tracker may have swapped two people.

Two tracks reported closer than ``contact_distance`` in the same frames are
*in contact*; a contact is a run of such frames (holes up to ``bridge``
seconds joined) between one pair of tracks.  A contact no longer than
``max_contact`` seconds, with both tracks going on after it, is a place
where the two may have exchanged their people: both tracklets are cut at the
frame of closest approach, and the four pieces are relinked by the global
assignment (:mod:`.linking`) — straight on, or crossed over.  Longer
contacts (people walking or standing together) are left as the causal
tracker decided: across seconds of contact the motion model cannot tell
two people apart.

A *handover* is a tracklet starting or ending within ``handover_distance``
of another that goes on: the new one may have taken the other's person (and
the other gone on to someone else, or to a ghost), or the ending one may
have lost its person to the other.  The track that goes on is cut at that
frame, and again the assignment decides.

The search is one k-d tree per block of frames over ``(x, y, k · frame)``
with ``k`` larger than the contact distance, so that only rows of one frame
pair up: ``O(N log N)`` for ``N`` rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from crowdscan.tracking.offline.rows import CausalRows
from crowdscan.types import FloatArray, IntArray

_BLOCK_FRAMES = 20_000


@dataclass(frozen=True, eq=False)
class Cuts:
    """Where tracks are cut: one entry per track and cut.

    Parameters
    ----------
    track : (C,) ndarray of int
        The causal track id.
    cut : (C,) ndarray of int
        The frame of its last row before the cut.
    first, last : (C,) ndarray of int
        The frames around the cut that the link states keep clear of (a
        contact's first and last frame; a handover's frame).
    """

    track: IntArray
    cut: IntArray
    first: IntArray
    last: IntArray

    def __len__(self) -> int:
        return int(self.cut.size)

    @staticmethod
    def concat(parts: list[Cuts]) -> Cuts:
        """The cuts of several kinds, each (track, cut) once (the widest window)."""
        track, cut, first, last = (np.concatenate([getattr(p, f) for p in parts])
                                   for f in ("track", "cut", "first", "last"))
        key, inv = np.unique(np.stack([track, cut]), axis=1, return_inverse=True)
        inv = inv.reshape(-1)
        lo = np.full(key.shape[1], np.iinfo(np.int64).max)
        hi = np.full(key.shape[1], np.iinfo(np.int64).min)
        np.minimum.at(lo, inv, first)
        np.maximum.at(hi, inv, last)
        return Cuts(key[0].astype(np.int64), key[1].astype(np.int64), lo, hi)


def _no_cuts() -> Cuts:
    return Cuts(*(np.zeros(0, np.int64) for _ in range(4)))


@dataclass(frozen=True, eq=False)
class ClosePairs:
    """Pairs of rows of one frame (``i < j`` as found) and their distances, metres."""

    i: IntArray
    j: IntArray
    distance: FloatArray

    def within(self, distance: float) -> ClosePairs:
        """The pairs closer than ``distance``."""
        sel = self.distance <= distance
        return ClosePairs(self.i[sel], self.j[sel], self.distance[sel])


def close_rows(rows: CausalRows, distance: float) -> ClosePairs:
    """Pairs of rows of one frame closer than ``distance`` (0 or less: none)."""
    if distance <= 0 or len(rows) < 2:
        return ClosePairs(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0))
    order = np.argsort(rows.frame, kind="stable")
    frames = rows.frame[order]
    spacing = 2.0 * distance + 1.0
    out_i: list[IntArray] = []
    out_j: list[IntArray] = []
    first = int(frames[0]) if frames.size else 0
    last = int(frames[-1]) if frames.size else -1
    # blocks of frames bound the tree's size on long recordings
    for f0 in range(first, last + 1, _BLOCK_FRAMES):
        lo, hi = np.searchsorted(frames, [f0, f0 + _BLOCK_FRAMES])
        idx = order[lo:hi]
        if idx.size < 2:
            continue
        pts = np.column_stack((rows.mean[idx, 0], rows.mean[idx, 1],
                               (rows.frame[idx] - f0) * spacing))
        pairs = cKDTree(pts).query_pairs(distance, output_type="ndarray")
        out_i.append(idx[pairs[:, 0]])
        out_j.append(idx[pairs[:, 1]])
    if not out_i:
        return ClosePairs(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0))
    i, j = np.concatenate(out_i), np.concatenate(out_j)
    d = np.hypot(*(rows.mean[i, :2] - rows.mean[j, :2]).T)
    return ClosePairs(i.astype(np.int64), j.astype(np.int64), d)


def find_contacts(rows: CausalRows, clock: FloatArray, pairs: ClosePairs, distance: float,
                  bridge: float, max_contact: float) -> Cuts:
    """The cuts at contacts (see the module docstring): two per contact.

    Parameters
    ----------
    rows : CausalRows
    clock : (F,) ndarray
        Each frame's time, seconds (:func:`~.rows.frame_clock`).
    pairs : ClosePairs
        Rows of one frame at least this close (:func:`close_rows`).
    distance : float
        Contact distance, metres (0 = no contacts).
    bridge : float
        Holes in a contact up to this long are joined, seconds.
    max_contact : float
        Longest contact that is cut, seconds.
    """
    if distance <= 0 or len(rows) < 2:
        return _no_cuts()
    close = pairs.within(distance)
    i, j, d = close.i, close.j, close.distance
    a, b = rows.track_id[i], rows.track_id[j]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    frame = rows.frame[i]
    order = np.lexsort((frame, hi, lo))
    lo, hi, frame, d = lo[order], hi[order], frame[order], d[order]
    if not frame.size:
        return _no_cuts()
    t = clock[frame]
    new = np.ones(frame.size, bool)
    new[1:] = (lo[1:] != lo[:-1]) | (hi[1:] != hi[:-1]) | (t[1:] - t[:-1] > bridge)
    run = np.cumsum(new) - 1
    starts = np.flatnonzero(new)
    ends = np.append(starts[1:], frame.size) - 1
    # the closest approach of each run: the first row of the run's minimum distance
    by = np.lexsort((np.arange(d.size), d, run))
    closest = by[np.searchsorted(run[by], np.arange(starts.size))]
    keep = clock[frame[ends]] - clock[frame[starts]] <= max_contact
    # both tracks must go on after the cut (else there is nothing to exchange)
    cut = frame[closest]
    keep &= (_last_frame(rows, lo[starts]) > cut) & (_last_frame(rows, hi[starts]) > cut)
    sel = np.flatnonzero(keep)
    f1, f2 = frame[starts][sel], frame[ends][sel]
    return Cuts(np.concatenate([lo[starts][sel], hi[starts][sel]]), np.tile(cut[sel], 2),
                np.tile(f1, 2), np.tile(f2, 2))


def find_handovers(rows: CausalRows, clock: FloatArray, epoch: IntArray, pairs: ClosePairs,
                   distance: float, window: float) -> Cuts:
    """The cuts at handovers: a track going on, where another starts or ends near it.

    Starts in an epoch's first frame and ends in its last hand nothing over.
    The link states keep ``window`` seconds clear of the cut on either side.
    """
    if distance <= 0 or len(rows) < 2:
        return _no_cuts()
    bounds = rows.track_starts()
    first_row, last_row = bounds[:-1], bounds[1:] - 1
    f = rows.frame
    n_frames = rows.stamp_ns.size
    opening = np.r_[True, epoch[1:] != epoch[:-1]]
    closing = np.r_[epoch[1:] != epoch[:-1], True]
    birth = np.zeros(len(rows), bool)
    birth[first_row[~opening[f[first_row]]]] = True
    death = np.zeros(len(rows), bool)
    death[last_row[~closing[f[last_row]]]] = True
    inner = np.ones(len(rows), bool)       # rows with rows of their track before and after
    inner[first_row] = False
    inner[last_row] = False
    close = pairs.within(distance)
    i, j = close.i, close.j
    event = birth | death
    # a pair (event row, row of a track that goes on through that frame)
    on = np.concatenate([j[event[i] & inner[j]], i[event[j] & inner[i]]])
    # a clock that never runs back: epochs one after the other
    mono = clock + epoch * (float(clock.max(initial=0.0)) + 1e6)
    t = mono[f[on]]
    first = np.searchsorted(mono, t - window, side="left")
    last = np.minimum(np.searchsorted(mono, t + window, side="right") - 1, n_frames - 1)
    return Cuts(rows.track_id[on], f[on], np.minimum(first, f[on]), np.maximum(last, f[on]))


def _last_frame(rows: CausalRows, track: IntArray) -> IntArray:
    """The last frame of each of the tracks ``track``."""
    bounds = rows.track_starts()
    out: IntArray = rows.frame[bounds[1:] - 1][np.searchsorted(rows.track_id[bounds[:-1]],
                                                                 track)]
    return out


def cut_bounds(rows: CausalRows, cuts: Cuts) -> IntArray:
    """Piece boundaries: every track's first row, and the row after each cut.

    Returns
    -------
    (P + 1,) ndarray of int
        Piece ``p`` is the rows ``bounds[p]:bounds[p + 1]``.
    """
    bounds = rows.track_starts()
    if not len(cuts):
        return bounds
    key = row_keys(rows)
    after = np.searchsorted(key, cuts.track * (rows.stamp_ns.size + 1) + cuts.cut) + 1
    return np.unique(np.concatenate([bounds, after]))


def row_keys(rows: CausalRows) -> IntArray:
    """``track_id · (F + 1) + frame`` of every row: increasing in row order."""
    out: IntArray = rows.track_id * (rows.stamp_ns.size + 1) + rows.frame
    return out
