"""Step 6: two tracks on one person — the duplicate ends.

Of two tracks closer than ``merge_distance`` for ``merge_time``, the younger
ends (a tentative one at once: it is a second foot).  Of two within
``duplicate_radius``, the one that has had no hit for ``duplicate_after``
while the other had one ends: a person's left and right feet must not feed
two tracks.  Two confirmed tracks qualify only if they move alike
(``duplicate_speed``): a person standing still never has a hit, and a walker
passing them is not their duplicate.  Legs mode, beyond [C]: two tracks on
one walker's two legs — a newborn one on a tracked person's other leg —
would each keep their leg's body points; they lie one behind the other on
the common heading and merge too (``inline_*``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from crowdscan.tracking.tracker.checks import non_negative
from crowdscan.tracking.tracker.neighbours import pair_finder
from crowdscan.tracking.tracker.store import CONFIRMED, TENTATIVE, TrackStore
from crowdscan.types import NS_PER_S, IntArray


@dataclass(frozen=True)
class MergingParams:
    """Duplicate tracks of one person (``[tracker.merging]``).

    Parameters
    ----------
    merge_distance : float
        Tracks closer than this are duplicates, metres (default 0.25); 0
        disables merging and the duplicate rule.
    merge_time : float
        …after being that close for this long, seconds (default 0.3).
    inline_distance, inline_across, inline_age : float
        Legs mode: two tracks closer than ``inline_distance`` (default 0.5 m),
        less than ``inline_across`` apart across their common heading
        (default 0.3 m; headings within 45°, walking at least
        ``[tracker.detection] heading_speed``), the younger born less than
        ``inline_age`` ago (default 2 s), are one walker's two legs and merge
        like ``merge_distance`` pairs.  ``inline_distance`` ≤
        ``merge_distance`` disables.
    duplicate_radius, duplicate_after : float
        A track without a hit for ``duplicate_after`` seconds (default 1.0)
        within ``duplicate_radius`` metres (default 0.35) of a track that had a
        hit since is a duplicate of the same person and ends; radius 0
        disables.  0.35: 0.5 also ended people standing beside a neighbour
        who had just stepped.
    duplicate_speed : float
        Legs mode: two confirmed tracks are duplicates (``duplicate_radius``)
        or merge (``merge_distance``) only if their velocities differ by less
        than this, m/s (default 0.5): a duplicate on one person's second foot
        stream moves with the person, whereas a person standing still next to
        a walker passing by is a second person.  0 disables the condition.
    """

    merge_distance: float = 0.25
    merge_time: float = 0.3
    inline_distance: float = 0.5
    inline_across: float = 0.3
    inline_age: float = 2.0
    duplicate_radius: float = 0.35
    duplicate_after: float = 1.0
    duplicate_speed: float = 0.5

    def __post_init__(self) -> None:
        non_negative(self, "merge_distance", "merge_time", "inline_distance", "inline_across",
                     "inline_age", "duplicate_radius", "duplicate_after", "duplicate_speed")


class Merger:
    """Finds the duplicate tracks of one person and ends them.

    Parameters
    ----------
    params : MergingParams
    heading_speed : float
        Speed above which a track's heading is trusted (``[tracker.detection]``).
    """

    def __init__(self, params: MergingParams, heading_speed: float) -> None:
        self.params = params
        self.heading_speed = heading_speed

    def merge(self, tracks: TrackStore, now: int, foot: bool) -> None:
        """End the duplicates among ``tracks`` (``foot``: legs mode) at ``now``."""
        p = self.params
        n = len(tracks)
        if n < 2 or p.merge_distance <= 0:
            return
        # every use of the pairs below is symmetric in a pair's two tracks and
        # independent of the pairs' order
        reach = max(p.merge_distance, p.inline_distance, p.duplicate_radius)
        pairs_within = pair_finder(tracks.mean[:, 0:2], reach)
        if not pairs_within(reach).size:
            # nobody within any of the radii (often): every closeness clock
            # stops and nothing ends
            tracks.close_since_ns.fill(-1)
            return
        pairs = self._comoving(tracks, pairs_within(p.merge_distance), foot)
        if foot and p.inline_distance > p.merge_distance:
            pairs = np.concatenate([pairs, self._inline(tracks, pairs_within(p.inline_distance),
                                                        now)])
        due = np.zeros(n, bool)
        if pairs.size:
            i, j = pairs[:, 0], pairs[:, 1]
            # the older (confirmed first, then earlier birth, then lower id) survives
            i_older = np.lexsort((-tracks.ids, -tracks.born_ns, tracks.status))
            rank = np.empty(n, np.int64)
            rank[i_older] = np.arange(n)
            close = np.zeros(n, bool)
            close[np.where(rank[i] < rank[j], i, j)] = True
            fresh = close & (tracks.close_since_ns < 0)
            tracks.close_since_ns[fresh] = now
            tracks.close_since_ns[~close] = -1
            # a tentative track on top of another one is a second foot: end it at once
            due = close & ((now - tracks.close_since_ns >= p.merge_time * NS_PER_S)
                           | (tracks.status == TENTATIVE))
        else:
            # nobody close: every closeness clock stops
            tracks.close_since_ns.fill(-1)
        if p.duplicate_radius > 0:
            # one person, two tracks (one per foot stream): the one the feet stopped
            # going to is the duplicate
            near = self._comoving(tracks, pairs_within(p.duplicate_radius), foot)
            if near.size:
                i, j = near[:, 0], near[:, 1]
                starved = now - tracks.last_hit_ns > p.duplicate_after * NS_PER_S
                hi, hj = tracks.last_hit_ns[i], tracks.last_hit_ns[j]
                due[i[starved[i] & (hj > hi)]] = True
                due[j[starved[j] & (hi > hj)]] = True
        if np.count_nonzero(due):
            tracks.keep(~due)

    def _inline(self, tracks: TrackStore, pairs: IntArray, now: int) -> IntArray:
        """The comoving pairs that lie one behind the other on their common heading.

        Two tracks on one walker's two legs (each holding the body points
        nearer to it) straddle the person along the heading: one leads, one
        trails, less than ``inline_across`` apart across it.  Two people side
        by side are apart across the heading.  Each of the two follows one
        leg, which stands still and swings past in turn, so their velocities
        differ by up to twice the walking speed: only their headings are
        asked to agree (within 45°).
        """
        if pairs.size == 0:
            return pairs
        i, j = pairs[:, 0], pairs[:, 1]
        # only a young track shadowing another is a leg: two people who have
        # walked as a close couple for long each have a history of their own
        age = now - np.maximum(tracks.born_ns[i], tracks.born_ns[j])
        young = age < self.params.inline_age * NS_PER_S
        if not np.count_nonzero(young):
            # close pairs of old tracks (most frames with any): nothing to test
            out: IntArray = pairs[:0]
            return out
        pairs, i, j = pairs.compress(young, axis=0), i.compress(young), j.compress(young)
        # each track's row by one take along axis 0 (2-D fancy indexing costs more)
        mi, mj = tracks.mean.take(i, axis=0), tracks.mean.take(j, axis=0)
        vi, vj = mi[:, 2:4], mj[:, 2:4]
        v = 0.5 * (vi + vj)
        speed = np.hypot(v[:, 0], v[:, 1])
        agree = np.einsum("ki,ki->k", vi, vj) > math.sqrt(0.5) * np.hypot(*vi.T) * np.hypot(*vj.T)
        d = mi[:, 0:2] - mj[:, 0:2]
        across = np.abs(d[:, 0] * v[:, 1] - d[:, 1] * v[:, 0]) / np.maximum(speed, 1e-9)
        inline: IntArray = pairs.compress(agree & (speed >= self.heading_speed)
                                          & (across < self.params.inline_across), axis=0)
        return inline

    def _comoving(self, tracks: TrackStore, pairs: IntArray, foot: bool) -> IntArray:
        """The ``(K, 2)`` track pairs that may be one person.

        A pair of confirmed tracks qualifies only if their velocities differ by
        less than ``duplicate_speed``; a pair with a tentative track always does
        (a newborn track's velocity is not known yet).
        """
        limit = self.params.duplicate_speed
        if limit <= 0 or pairs.size == 0 or not foot:
            # bodies mode: a person standing still is measured every frame, so
            # the hit-starved-duplicate rule cannot hit them
            return pairs
        i, j = pairs[:, 0], pairs[:, 1]
        dv = tracks.mean.take(i, axis=0)[:, 2:4] - tracks.mean.take(j, axis=0)[:, 2:4]
        both = (tracks.status[i] == CONFIRMED) & (tracks.status[j] == CONFIRMED)
        out: IntArray = pairs.compress(~both | (np.einsum("ki,ki->k", dv, dv) < limit * limit),
                                       axis=0)
        return out
