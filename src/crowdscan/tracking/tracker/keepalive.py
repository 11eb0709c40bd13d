"""Step 4: persisting maxima keep standing people's tracks alive.

A standing person yields no new maxima, only persisting ones (``new ==
False``).  Each persisting maximum supports the nearest track (by its
position or its last foot) within ``keepalive_radius`` — one track per
maximum, so a coasting track cannot live off a neighbour's feet.  Support
resets the deletion clock; it is not a motion update — except when a track
has had no new foot for ``stand_after`` seconds (longer than a slow step):
then the centroid of its supporting maxima is a weak position measurement
(``stand_sigma``), which brings a person who stopped to rest and their
velocity to zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdscan.tracking import kalman
from crowdscan.tracking.tracker.checks import MAX_SIGMA, bounded, non_negative
from crowdscan.tracking.tracker.neighbours import centroids, isotropic, nearest_within
from crowdscan.tracking.tracker.store import TrackStore
from crowdscan.types import NS_PER_S, BoolArray, Detections, IntArray


@dataclass(frozen=True)
class KeepaliveParams:
    """Keep-alive by persisting maxima (``[tracker.keepalive]``).

    Parameters
    ----------
    keepalive_radius : float
        A persisting maximum within this distance of a track's position or of
        its last foot supports the nearest such track, metres (default 0.45:
        half a step plus a foot).  0 disables.
    stand_after : float
        Seconds without a new foot after which persisting maxima update the
        position (default 1.2: longer than a step, and longer than a walking
        person's last stance foot persists, so that a walker's old foot does
        not pull the track back).
    stand_sigma : float
        Standard deviation of that keep-alive position measurement, metres
        (default 0.15); in (0, 10].
    """

    keepalive_radius: float = 0.45
    stand_after: float = 1.2
    stand_sigma: float = 0.15

    def __post_init__(self) -> None:
        bounded(self, MAX_SIGMA, "m", "stand_sigma")
        non_negative(self, "keepalive_radius", "stand_after")


class KeepAlive:
    """Gives each persisting maximum to its nearest track; pulls standing tracks to their feet.

    Parameters
    ----------
    params : KeepaliveParams
    """

    def __init__(self, params: KeepaliveParams) -> None:
        self.params = params

    def support(self, tracks: TrackStore, detections: Detections, now: int, hit: BoolArray
                ) -> tuple[BoolArray, IntArray]:
        """Which tracks the frame's persisting maxima support, and by how many each.

        ``hit (N,)``: the tracks that took a new measurement this frame (no
        standing update for them).  Updates the standing tracks in place.
        """
        p = self.params
        n = len(tracks)
        persist = ~detections.new
        if n == 0 or not np.count_nonzero(persist) or p.keepalive_radius <= 0:
            return np.zeros(n, bool), np.zeros(n, np.int64)
        pts = detections.xy.compress(persist, axis=0)
        r = p.keepalive_radius
        # near the track's position or its last foot: a person who stops has
        # their feet behind the coasting prediction
        # one search over positions and last feet: index k < n is track k's position,
        # k >= n its last foot (an exact tie goes to the lowest index)
        ref = np.concatenate([tracks.mean[:, 0:2], tracks.anchor])
        owner, ok = nearest_within(pts, ref, r)
        if not np.count_nonzero(ok):
            return np.zeros(n, bool), np.zeros(n, np.int64)
        owner = owner[ok]
        # a last foot's index k + n to its track's k (one remainder, k < 2n)
        owner %= n
        pts = pts.compress(ok, axis=0)
        count = np.bincount(owner, minlength=n)
        supported = count > 0
        rows = (supported & ~hit & (now - tracks.last_hit_ns > p.stand_after * NS_PER_S)
                ).nonzero()[0]
        if rows.size:
            tracks.mean[rows], tracks.cov[rows] = kalman.update(
                tracks.mean.take(rows, axis=0), tracks.cov.take(rows, axis=0),
                centroids(owner, pts, count, rows), isotropic(rows.size, p.stand_sigma))
        return supported, count
