"""leg_tracker's CLEAR-MOT protocol (Leigh et al., ICRA 2015, ``clear_mot.py``), restated.

The peer scores its trackers on labelled recordings frame by frame, one
frame per laser scan, and crowdscan scores itself the same way to put its
numbers beside the peer's Table III:

1. **Frames.**  Frame *k* holds every ground-truth person and every track
   reported between scan *k* and scan *k + 1* (the last frame: everything
   after the last scan; ground truth before the first scan is dropped).
2. **Kept matches.**  Each (track, person) pair that was the last match of
   both is kept when both are in the frame and closer than the threshold
   (``max_dist``, 0.75 m): ``dist < max_dist``.
3. **The rest** — tracks and people not kept — is one minimum-total-distance
   assignment (Hungarian, :func:`scipy.optimize.linear_sum_assignment`) on
   their Euclidean distances; an assigned pair is a match when ``dist <
   max_dist``.  (``clear_mot.py`` assigns on the whole matrix with the kept
   rows and columns set to 99,999 m; every optimum of that pairs exactly the
   kept rows with kept columns, so it is this assignment on the rest.)
4. **Counts.**  An unmatched track is a false positive, an unmatched person
   a miss.  A match is an *ID switch* when its track's last match (in any
   earlier frame) was another person, or when the track has no last match
   but the person's last match was another track; otherwise it is *valid*
   ("correct assignments").  So valid + switches + misses = objects.
5. **Memory.**  Every pair with the track or the person of a new match is
   forgotten, then the new matches are remembered: a track or person keeps
   its last match over frames where it is absent or unmatched.

MOTA = 1 − (switches + misses + FP) / objects; MOTP = mean distance of all
matches (valid and switches), metres.

**Unseen people (crowdscan's addition; only where they are given).**  The
labels are the people the scanner sees; a person it does not see in a frame
(hidden behind another, beyond its range) is no object, so a track that
keeps them through it is one of the protocol's FP although a person is
there.  Given the unseen people per frame (the simulator writes them), the
FP are one minimum-distance assignment to them (``dist < max_dist``):
``on_unseen`` counts the FP so assigned (each unseen person takes at most
one), and ``mota_seen`` = 1 − (switches + misses + FP − on_unseen) / objects.
Valid, switches, misses, FP and MOTA stay the protocol's.  Where only some people are labelled
(``person_following_outdoor_1``: the followed person), FP and MOTA count the
unlabelled passers-by too and are not comparable; the peer reports valid,
switches, misses and MOTP there.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from crowdscan.errors import InputError
from crowdscan.types import FloatArray, IntArray

#: ``clear_mot.py``'s ``max_match_threshold`` (metres)
MATCH_THRESHOLD = 0.75


@dataclass(frozen=True, eq=False)
class FrameRows:
    """Rows (people or tracks) with the index of the frame each belongs to.

    Parameters
    ----------
    frame : (N,) ndarray of int64
        Frame index, non-decreasing (rows grouped by frame, in message order).
    ident : (N,) ndarray of int64
        Person or track id.
    xy : (N, 2) ndarray of float64
        Position, the same frame of reference for people and tracks.
    """

    frame: IntArray
    ident: IntArray
    xy: FloatArray

    def __post_init__(self) -> None:
        frame = np.asarray(self.frame, np.int64).reshape(-1)
        xy = np.asarray(self.xy, np.float64).reshape(-1, 2)
        ident = np.asarray(self.ident, np.int64).reshape(-1)
        if not frame.shape[0] == ident.shape[0] == xy.shape[0]:
            raise InputError(f"frame rows: {frame.shape[0]} frames, {ident.shape[0]} ids, "
                             f"{xy.shape[0]} positions")
        if frame.size and np.any(np.diff(frame) < 0):
            raise InputError("frame rows: not grouped by frame (frame index decreases)")
        object.__setattr__(self, "frame", frame)
        object.__setattr__(self, "ident", ident)
        object.__setattr__(self, "xy", xy)

    def bounds(self, n_frames: int) -> IntArray:
        """(n_frames + 1,) start of each frame's rows (frame k: ``[b[k], b[k + 1])``)."""
        return np.searchsorted(self.frame, np.arange(n_frames + 1)).astype(np.int64)


@dataclass(frozen=True)
class LegTrackerMetrics:
    """The protocol's counts (module docstring) and the scores made of them.

    ``valid`` is ``clear_mot.py``'s "correct assignments"; ``mota`` and ``motp``
    are NaN without objects / matches; ``on_unseen`` and ``mota_seen`` (module
    docstring) are 0 and NaN without unseen people.
    """

    valid: int
    id_switches: int
    misses: int
    false_positives: int
    objects: int
    frames: int
    mota: float
    motp: float
    on_unseen: int = 0
    mota_seen: float = math.nan

    def as_dict(self) -> dict[str, float | int | None]:
        """The fields as JSON-ready values (NaN → None)."""
        return {k: (None if isinstance(v, float) and math.isnan(v) else v)
                for k, v in asdict(self).items()}


class _Memory:
    """The last match of every track and person: ``track → person``, both ways."""

    def __init__(self) -> None:
        self.person_of: dict[int, int] = {}
        self.track_of: dict[int, int] = {}

    def remember(self, pairs: list[tuple[int, int]]) -> None:
        """Forget every pair sharing a track or person with ``pairs``, then store ``pairs``."""
        for track, person in pairs:
            old = self.person_of.pop(track, None)
            if old is not None:
                del self.track_of[old]
            old_track = self.track_of.pop(person, None)
            if old_track is not None:
                del self.person_of[old_track]
        for track, person in pairs:
            self.person_of[track] = person
            self.track_of[person] = track


def _first_index(ids: IntArray) -> dict[int, int]:
    """Id → its first row (``clear_mot.py`` looks a kept id up by its first occurrence)."""
    out: dict[int, int] = {}
    for i, v in enumerate(ids.tolist()):
        out.setdefault(v, i)
    return out


def _frame_matches(tracks: FrameRows, people: FrameRows, t: slice, p: slice,
                   memory: _Memory, max_dist: float) -> list[tuple[int, int, float]]:
    """One frame's matches as (track row, person row, distance), rows local to the frame."""
    t_xy, p_xy = tracks.xy[t], people.xy[p]
    if not len(t_xy) or not len(p_xy):
        return []
    d = np.hypot(t_xy[:, None, 0] - p_xy[None, :, 0], t_xy[:, None, 1] - p_xy[None, :, 1])
    t_first, p_first = _first_index(tracks.ident[t]), _first_index(people.ident[p])
    out: list[tuple[int, int, float]] = []
    for track, person in memory.person_of.items():
        i, j = t_first.get(track), p_first.get(person)
        if i is not None and j is not None and d[i, j] < max_dist:
            out.append((i, j, float(d[i, j])))
    free_t = np.setdiff1d(np.arange(len(t_xy)), [m[0] for m in out])
    free_p = np.setdiff1d(np.arange(len(p_xy)), [m[1] for m in out])
    if free_t.size and free_p.size:
        sub = d[np.ix_(free_t, free_p)]
        rows, cols = linear_sum_assignment(sub)
        ok = sub[rows, cols] < max_dist
        out.extend((int(free_t[r]), int(free_p[c]), float(sub[r, c]))
                   for r, c in zip(rows[ok], cols[ok], strict=True))
    return out


def _on_unseen(t_xy: FloatArray, u_xy: FloatArray, max_dist: float) -> int:
    """Unmatched tracks assigned one-to-one to unseen people closer than ``max_dist``."""
    if not len(t_xy) or not len(u_xy):
        return 0
    d = np.hypot(t_xy[:, None, 0] - u_xy[None, :, 0], t_xy[:, None, 1] - u_xy[None, :, 1])
    rows, cols = linear_sum_assignment(d)
    return int(np.count_nonzero(d[rows, cols] < max_dist))


def clear_mot(tracks: FrameRows, people: FrameRows, n_frames: int,
              max_dist: float = MATCH_THRESHOLD, unseen: FrameRows | None = None
              ) -> LegTrackerMetrics:
    """Score ``tracks`` against ``people`` frame by frame as ``clear_mot.py`` does.

    Parameters
    ----------
    tracks, people : FrameRows
        The reported tracks and the labelled people, frames ``0 … n_frames − 1``.
    n_frames : int
        Frames (scans) of the recording.
    max_dist : float
        Match threshold, metres (strict: a pair at exactly ``max_dist`` is no match).
    unseen : FrameRows, optional
        The people present but not seen in each frame (module docstring):
        ``on_unseen`` and ``mota_seen``.

    Returns
    -------
    LegTrackerMetrics
    """
    if not (max_dist > 0 and math.isfinite(max_dist)):
        raise InputError(f"max_dist = {max_dist}: must be finite and > 0")
    none = np.zeros(0, np.int64)
    hidden = unseen if unseen is not None else FrameRows(none, none, np.zeros((0, 2)))
    for rows, what in ((tracks, "tracks"), (people, "people"), (hidden, "unseen people")):
        if rows.frame.size and not 0 <= rows.frame[0] <= rows.frame[-1] < n_frames:
            raise InputError(f"{what}: frame index outside 0 … {n_frames - 1}")
    tb, pb, ub = tracks.bounds(n_frames), people.bounds(n_frames), hidden.bounds(n_frames)
    memory = _Memory()
    valid = switches = misses = fps = on_unseen = 0
    dist_sum = 0.0
    matched = 0
    for k in range(n_frames):
        t, p = slice(tb[k], tb[k + 1]), slice(pb[k], pb[k + 1])
        matches = _frame_matches(tracks, people, t, p, memory, max_dist)
        fps += (tb[k + 1] - tb[k]) - len(matches)
        if ub[k + 1] > ub[k] and tb[k + 1] - tb[k] > len(matches):
            free = np.setdiff1d(np.arange(tb[k], tb[k + 1]), [tb[k] + m[0] for m in matches])
            on_unseen += _on_unseen(tracks.xy[free], hidden.xy[ub[k]:ub[k + 1]], max_dist)
        misses += (pb[k + 1] - pb[k]) - len(matches)
        pairs = [(int(tracks.ident[t][i]), int(people.ident[p][j])) for i, j, _ in matches]
        for track, person in pairs:
            # the track's last match was another person, or (a track without one) the
            # person's last match was another track
            last = memory.person_of.get(track)
            switched = last != person if last is not None else person in memory.track_of
            switches += switched
            valid += not switched
        dist_sum += sum(m[2] for m in matches)
        matched += len(matches)
        memory.remember(pairs)
    objects = int(people.frame.size)
    mota = 1.0 - (switches + misses + fps) / objects if objects else math.nan
    motp = dist_sum / matched if matched else math.nan
    seen = 1.0 - (switches + misses + fps - on_unseen) / objects \
        if objects and unseen is not None else math.nan
    return LegTrackerMetrics(int(valid), int(switches), int(misses), int(fps), objects,
                             int(n_frames), float(mota), float(motp), int(on_unseen),
                             float(seen))
