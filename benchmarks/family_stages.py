"""Where a missed person is lost, stage by stage: foreground, detector, tracker (issue 17).

:class:`StageProbe` watches ``crowdscan track`` (an observer of
:func:`crowdscan.app.track`) and notes, for every ground-truth row (person and
frame), what each stage had near that person in that frame; :func:`stage_losses`
then sorts the *missed* rows of the default output by the first stage that
failed them:

``no_foreground``
    No foreground point within ``person_radius`` of the person in the last
    ``recent`` seconds (hidden, or cut by the background / the range margin).
``no_maximum``
    Foreground, but no maximum of the accumulated distribution (new or
    persisting) within ``foot_radius`` of a foot in the last ``recent`` seconds:
    the detector ([C] §4.2: too few points in the window for ``min_density``).
``no_track``
    Maxima, but no live track (tentative or confirmed) within ``track_radius``:
    never born (the birth exclusion beside a tracked neighbour, no *new*
    maximum) or deleted.
``tentative``
    Only a tentative track within ``track_radius``: not confirmed yet.
``confirmed``
    A confirmed track within ``track_radius``, yet the row is missed: the
    track is matched to a neighbour (one track for two people), or not shown.

Besides, per class of returns (those of
:func:`crowdscan.evaluation.breakdown.error_breakdown`), the share of *all*
rows with a maximum within ``foot_radius`` of a foot in that very frame, with a
tentative and with a confirmed track near.  Rows are binned by the person's
returns over all scanners in the last ``recent`` seconds.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from crowdscan.evaluation.breakdown import recent_returns
from crowdscan.evaluation.tracking import FrameMatches
from crowdscan.io.groundtruth import GroundTruthTable
from crowdscan.pipeline import Pipeline
from crowdscan.tracking.tracker.store import CONFIRMED, TENTATIVE
from crowdscan.types import BoolArray, IntArray, StepResult

STAGES = ("no_foreground", "no_maximum", "no_track", "tentative", "confirmed")
RETURN_BINS = ((0, 0), (1, 30), (31, 100), (101, None))


def _near(ref: np.ndarray, query: np.ndarray, radius: float) -> BoolArray:
    """Which ``query`` points have a ``ref`` point within ``radius``."""
    if ref.shape[0] == 0 or query.shape[0] == 0:
        return np.zeros(query.shape[0], bool)
    d, _ = cKDTree(ref).query(query, distance_upper_bound=radius)
    out: BoolArray = np.isfinite(d)
    return out


class StageProbe:
    """An observer of ``track``: per ground-truth row, what each stage had near the person.

    Parameters
    ----------
    gt : GroundTruthTable
        With the foot columns (legs mode).
    foot_radius, person_radius, track_radius : float
        Metres: a maximum near a foot (0.25, [C]'s detection radius), a
        foreground point near the person (0.4), a track near the person (0.5,
        the evaluation's matching distance).
    """

    def __init__(self, gt: GroundTruthTable, foot_radius: float = 0.25,
                 person_radius: float = 0.4, track_radius: float = 0.5) -> None:
        if gt.left is None or gt.right is None:
            raise ValueError("stage probe: the ground truth has no feet (legs mode only)")
        self.gt = gt
        self.radii = (foot_radius, person_radius, track_radius)
        self.times = np.unique(gt.time)
        self._order = np.argsort(gt.time, kind="stable")
        self._bounds = np.searchsorted(gt.time[self._order], self.times), np.searchsorted(
            gt.time[self._order], self.times, side="right")
        n = len(gt)
        self.maximum = np.zeros(n, bool)
        self.foreground = np.zeros(n, np.int64)
        self.tentative = np.zeros(n, bool)
        self.confirmed = np.zeros(n, bool)

    def __call__(self, pipe: Pipeline, res: StepResult) -> None:
        t = res.frame.stamp_ns / 1e9
        k = int(np.searchsorted(self.times, t - 1e-6))
        if k >= self.times.size or abs(self.times[k] - t) > 1e-4:
            return
        rows = self._order[self._bounds[0][k]:self._bounds[1][k]]
        gt, (r_foot, r_person, r_track) = self.gt, self.radii
        assert gt.left is not None and gt.right is not None
        feet = np.concatenate([gt.left[rows], gt.right[rows]])
        self.maximum[rows] = _near(res.detections.xy, feet, r_foot).reshape(2, -1).any(axis=0)
        centre = np.stack([gt.x[rows], gt.y[rows]], axis=1)
        if len(res.points.xy):
            tree = cKDTree(res.points.xy)
            self.foreground[rows] = tree.query_ball_point(centre, r_person, return_length=True)
        store = pipe.tracker.store
        xy = store.mean[:, 0:2]
        self.tentative[rows] = _near(xy[store.status == TENTATIVE], centre, r_track)
        self.confirmed[rows] = _near(xy[store.status == CONFIRMED], centre, r_track)

    def window_sum(self, per_row: IntArray, recent: float) -> IntArray:
        """Per row, the sum of ``per_row`` over the person's rows in ``(t − recent, t]``."""
        return recent_returns(dataclasses.replace(self.gt, hits=per_row), recent)


def stage_losses(probe: StageProbe, matches: FrameMatches, recent: float = 0.5
                 ) -> dict[str, Any]:
    """The missed rows of ``matches`` by the first stage that failed them, per class of
    returns (module docstring); JSON-ready counts."""
    returns = recent_returns(probe.gt, recent)
    missed = matches.gt_track < 0
    fg = probe.window_sum(probe.foreground, recent) > 0
    mx = probe.window_sum(probe.maximum.astype(np.int64), recent) > 0
    stage = np.select([~fg, ~mx, ~probe.tentative & ~probe.confirmed, ~probe.confirmed],
                      [0, 1, 2, 3], 4)
    out: dict[str, Any] = {}
    for lo, hi in RETURN_BINS:
        sel = (returns >= lo) & ((returns <= hi) if hi is not None else True)
        name = f"{lo}" if hi == lo else (f"> {lo - 1}" if hi is None else f"{lo}-{hi}")
        n = int(sel.sum())
        counts = np.bincount(stage[sel & missed], minlength=len(STAGES))
        out[name] = {"rows": n, "misses": int((sel & missed).sum()),
                     **{s: int(c) for s, c in zip(STAGES, counts, strict=True)},
                     "maximum_now": int((sel & probe.maximum).sum()),
                     "tentative_near": int((sel & probe.tentative).sum()),
                     "confirmed_near": int((sel & probe.confirmed).sum())}
    return out


def pooled_stages(runs: list[dict[str, Any]]) -> dict[str, dict[str, int]]:
    """:func:`stage_losses` summed over runs (each run's ``stages``)."""
    out: dict[str, dict[str, int]] = {}
    for r in runs:
        for name, cell in r.get("stages", {}).items():
            acc = out.setdefault(name, dict.fromkeys(cell, 0))
            for k, v in cell.items():
                acc[k] += v
    return out
