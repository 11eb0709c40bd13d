"""Whole-recording tracking for files: stitching, smoothing, one identity per person per visit.

A causal tracker decides at every frame with what it has seen so far; a
file is known whole.  This stage runs after the causal tracker
(:func:`crowdscan.app.track` without ``--causal``; :meth:`Pipeline.step
<crowdscan.pipeline.Pipeline.step>` stays causal) on what it reported — one
Gaussian per confirmed track per frame, collected by
:class:`TrackletCollector` — and

- **stitches** tracklets: a track that ends is linked to one that starts
  up to ``max_gap`` seconds later, and two tracks that touch briefly are cut
  at their closest approach and relinked straight on or crossed over, by
  one global assignment over the whole recording with costs from the
  motion model (:mod:`.linking`, :mod:`.contacts`);
- **smooths** every trajectory with the Rauch–Tung–Striebel smoother over
  the causal filter's Gaussians (:mod:`.smoothing`,
  :func:`crowdscan.tracking.kalman.rts_step`);
- **fills** each person's occlusions with the smoothed estimate between the
  frames either side, flagged ``interpolated`` in ``tracks.csv``.

It depends only on the reported rows, not on how the causal tracker made
them.  Modules, bottom up: :mod:`.params`, :mod:`.rows` (the input),
:mod:`.smoothing`, :mod:`.contacts`, :mod:`.linking`, :mod:`.stage`
(:func:`run_offline`).
"""

from crowdscan.tracking.offline.params import OfflineParams
from crowdscan.tracking.offline.rows import CausalRows, TrackletCollector
from crowdscan.tracking.offline.stage import OfflineResult, OfflineStats, run_offline

__all__ = [
    "CausalRows",
    "OfflineParams",
    "OfflineResult",
    "OfflineStats",
    "TrackletCollector",
    "run_offline",
]
