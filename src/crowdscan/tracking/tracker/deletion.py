"""Steps 1, 6 and 7: how long a track lives and is shown without support.

A confirmed track is reported while its last support (hit or keep-alive) is
at most ``report_coast`` old; it lives on unreported, to be picked up again,
until ``max_coast`` (longer than the slowest step).  A tentative track ends
after no support for ``tentative_coast`` seconds, or as soon as its score
falls below ``tentative_delete_score`` (the lower threshold of the
sequential test).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdscan.tracking.tracker.checks import positive
from crowdscan.tracking.tracker.store import CONFIRMED, TENTATIVE, TrackStore
from crowdscan.types import NS_PER_S, BoolArray


@dataclass(frozen=True)
class DeletionParams:
    """Expiry, tentative deletion and the reporting window (``[tracker.deletion]``).

    Parameters
    ----------
    max_coast : float
        A confirmed track without any support for this long ends, seconds
        (default 1.5: longer than the slowest step).
    tentative_coast : float
        A tentative track without support for this long ends, seconds (default 1.0).
    report_coast : float
        A confirmed track is reported only while its last support is at most
        this old, seconds (default 0.3: almost every track-frame on a person
        has support that recent, most false ones have not).
    tentative_delete_score : float
        A tentative track whose score falls below this ends (default −3).
    """

    max_coast: float = 1.5
    tentative_coast: float = 1.0
    report_coast: float = 0.3
    tentative_delete_score: float = -3.0

    def __post_init__(self) -> None:
        positive(self, "max_coast", "tentative_coast", "report_coast")


class Deleter:
    """Ends the tracks that lost their support or their score; says which are shown.

    Parameters
    ----------
    params : DeletionParams
    """

    def __init__(self, params: DeletionParams) -> None:
        self.params = params

    def expire(self, tracks: TrackStore, now: int) -> None:
        """End the tracks whose support is too old (before they are predicted further)."""
        if not len(tracks):
            return
        p = self.params
        # a tentative track lives on hits, or on keep-alive support (a person
        # standing from the start has only persisting maxima); a hit is support
        # too (last_support_ns >= last_hit_ns), so one clock serves both, each
        # status with its own limit
        limit = np.where(tracks.status == CONFIRMED, p.max_coast * NS_PER_S,
                         p.tentative_coast * NS_PER_S)
        stale = now - tracks.last_support_ns > limit
        if np.count_nonzero(stale):
            tracks.keep(~stale)

    def reject(self, tracks: TrackStore) -> None:
        """End the tentative tracks whose score fell below ``tentative_delete_score``."""
        bad = (tracks.status == TENTATIVE) & (tracks.score < self.params.tentative_delete_score)
        if np.count_nonzero(bad):
            tracks.keep(~bad)

    def reported(self, tracks: TrackStore, time_ns: int | None, status: int = CONFIRMED
                 ) -> BoolArray:
        """Which tracks are shown at ``time_ns``: confirmed (``status``), supported within
        ``report_coast``."""
        shown: BoolArray = tracks.status == status
        if time_ns is not None:
            # a track coasting without any support is kept for re-acquisition but not
            # shown: almost every track that is on a person had support just now
            shown &= time_ns - tracks.last_support_ns <= self.params.report_coast * NS_PER_S
        return shown
