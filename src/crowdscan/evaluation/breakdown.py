"""Which failure class makes a tracking error: misses, false positives and ID switches
broken down by where and why (issue 17: "find out which failure class makes a bad
number before changing the method").

Built on :func:`crowdscan.evaluation.tracking.frame_matches` — the same matching
as ``crowdscan evaluate`` — so the classes add up to its misses, false positives
and switches.

Misses (ground-truth rows without a track), each against the rows of its class
(``rows``, ``misses``, ``rate``):

``by_returns``
    Returns the person gave in the last ``recent`` seconds over all scanners
    (the ``hits`` of their ``gt.csv`` rows with time in ``(t − recent, t]``),
    in the bins of ``returns_bins``: none (hidden), 1–30, 31–100, more.
``by_motion``
    ``walking`` (speed ≥ ``standing_speed``) or ``standing``.
``by_distance``
    Distance to the nearest scanner, in the bins of ``distance_bins`` (only
    when scanner positions are given).
``by_time``
    Time since the first ground-truth frame, in the bins of ``time_bins``
    (a background still learning shows as misses early on).
``by_acquisition``
    ``before first match``: the person's rows before their first matched row
    (every one a miss: the tracker has not acquired them yet, at the start or
    after they came in), or ``acquired``.

False positives (tracks matched to nobody), in this order of precedence:

``ghost``
    The track was last matched to a person who is not present any more (left
    the floor): it outlives them.
``duplicate``
    Within ``duplicate_radius`` of a person who is matched to another track.
``displaced``
    Within ``near_radius`` of a person who is missed in that frame: a track on
    somebody, too far off to match (it comes with a miss).
``static``
    Farther than ``near_radius`` from every person present and within
    ``static_radius`` of the scene's static geometry (walls, pillars,
    furniture; only when it is given): the background let
    part of the scene through.
``clutter``
    Farther than ``near_radius`` from every person present (and from the
    static geometry, when given).
``other``
    The rest: near matched people only, beyond ``duplicate_radius``.

ID switches: at a ``close_pair`` (another person within ``close_pair`` metres
of the switching person in that frame) or ``elsewhere``.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from crowdscan.evaluation.tracking import FrameMatches
from crowdscan.io.groundtruth import GroundTruthTable
from crowdscan.params import check
from crowdscan.types import BoolArray, FloatArray, IntArray

FP_CLASSES = ("ghost", "duplicate", "displaced", "static", "clutter", "other")
Free = Callable[[FloatArray, float], BoolArray]
"""``free(xy, margin)``: True where the points (N, 2) are at least ``margin`` from every
static shape of the scene (:meth:`crowdscan.simulation.scene.Scene.obstacle_free`)."""


@dataclass(frozen=True)
class BreakdownParams:
    """The class boundaries of :func:`error_breakdown` (module docstring)."""

    recent: float = 0.5
    returns_bins: tuple[int, ...] = (0, 30, 100)
    standing_speed: float = 0.2
    distance_bins: tuple[float, ...] = (5.0, 10.0, 15.0)
    time_bins: tuple[float, ...] = (2.0, 10.0)
    duplicate_radius: float = 0.6
    near_radius: float = 1.0
    close_pair: float = 1.0
    static_radius: float = 0.3

    def __post_init__(self) -> None:
        check(self.recent > 0, f"recent = {self.recent} must be > 0")
        check(self.returns_bins[0] >= 0, f"returns_bins = {self.returns_bins} must be >= 0")
        check(self.static_radius > 0, f"static_radius = {self.static_radius} must be > 0")
        for name in ("returns_bins", "distance_bins", "time_bins"):
            edges = getattr(self, name)
            check(len(edges) >= 1 and all(a < b for a, b in itertools.pairwise(edges)),
                  f"{name} = {edges} must be one or more ascending edges")
        check(0 < self.duplicate_radius <= self.near_radius,
              f"duplicate_radius = {self.duplicate_radius}, near_radius = {self.near_radius} "
              "must satisfy 0 < duplicate <= near")
        check(self.close_pair > 0, f"close_pair = {self.close_pair} must be > 0")


def recent_returns(gt: GroundTruthTable, window: float) -> IntArray:
    """(G,) per ground-truth row, the person's returns over its rows in ``(t − window, t]``."""
    _, rank = np.unique(gt.person_id, return_inverse=True)
    span = float(gt.time.max() - gt.time.min()) + 2 * window + 1.0 if len(gt) else 1.0
    key = rank * span + (gt.time - (gt.time.min() if len(gt) else 0.0))
    order = np.argsort(key, kind="stable")
    cum = np.concatenate(([0], np.cumsum(gt.hits[order])))
    sorted_key = key[order]
    hi = np.searchsorted(sorted_key, key, side="right")
    lo = np.searchsorted(sorted_key, key - window, side="right")
    out: IntArray = (cum[hi] - cum[lo]).astype(np.int64)
    return out


def _rate(rows: BoolArray, missed: BoolArray) -> dict[str, Any]:
    n, m = int(rows.sum()), int((rows & missed).sum())
    return {"rows": n, "misses": m, "rate": m / n if n else None}


def _bins(edges: tuple[float, ...], unit: str) -> list[str]:
    names = [f"< {edges[0]:g}{unit}"]
    names += [f"{a:g}-{b:g}{unit}" for a, b in itertools.pairwise(edges)]
    return [*names, f">= {edges[-1]:g}{unit}"]


def _misses(gt: GroundTruthTable, m: FrameMatches, scanners_xy: FloatArray | None,
            p: BreakdownParams) -> dict[str, Any]:
    missed = m.gt_track < 0
    ret = recent_returns(gt, p.recent)
    edges = p.returns_bins
    names = [f"<= {edges[0]}", *(f"{a + 1}-{b}" for a, b in itertools.pairwise(edges)),
             f"> {edges[-1]}"]
    k = np.searchsorted(np.asarray(edges), ret, side="left")    # ret <= edge[k]
    out: dict[str, Any] = {"total": int(missed.sum()),
                           "by_returns": {n: _rate(k == i, missed) for i, n in enumerate(names)}}
    walking = np.hypot(gt.vx, gt.vy) >= p.standing_speed
    out["by_motion"] = {"walking": _rate(walking, missed), "standing": _rate(~walking, missed)}
    if scanners_xy is not None and len(scanners_xy):
        s = np.asarray(scanners_xy, np.float64).reshape(-1, 2)
        d = np.hypot(gt.x[:, None] - s[None, :, 0], gt.y[:, None] - s[None, :, 1]).min(axis=1)
        k = np.searchsorted(np.asarray(p.distance_bins), d, side="right")
        out["by_distance"] = {name: _rate(k == i, missed)
                              for i, name in enumerate(_bins(p.distance_bins, " m"))}
    since = gt.time - (gt.time.min() if len(gt) else 0.0)
    k = np.searchsorted(np.asarray(p.time_bins), since, side="right")
    out["by_time"] = {name: _rate(k == i, missed)
                      for i, name in enumerate(_bins(p.time_bins, " s"))}
    # rows before the person's first matched row (all missed): the tracker has not
    # acquired them yet, whenever they came
    _, rank = np.unique(gt.person_id, return_inverse=True)
    first = np.full(int(rank.max()) + 1 if rank.size else 0, np.inf)
    np.minimum.at(first, rank[~missed], gt.time[~missed])
    before = gt.time < first[rank]
    out["by_acquisition"] = {"before first match": _rate(before, missed),
                             "acquired": _rate(~before, missed)}
    return out


def _last_person(m: FrameMatches, gt: GroundTruthTable) -> IntArray:
    """Per false positive, the person its track was last matched to before (−1: nobody)."""
    on = np.flatnonzero(m.gt_track >= 0)
    tracks = np.unique(np.concatenate((m.gt_track[on], m.fp_track)))
    n_k = max(m.frame_times.size, 1) + 1
    key = np.searchsorted(tracks, m.gt_track[on]) * n_k + m.gt_frame[on]
    order = np.argsort(key, kind="stable")
    key_sorted = key[order]
    fp_key = np.searchsorted(tracks, m.fp_track) * n_k + m.fp_frame
    pos = np.searchsorted(key_sorted, fp_key) - 1       # the last match strictly before
    ok = pos >= 0
    ok[ok] = key_sorted[pos[ok]] // n_k == fp_key[ok] // n_k
    out: IntArray = np.where(ok, gt.person_id[on[order[np.maximum(pos, 0)]]], -1)
    return out


def _false_positives(gt: GroundTruthTable, m: FrameMatches, p: BreakdownParams,
                     free: Free | None) -> dict[str, int]:
    counts = dict.fromkeys(FP_CLASSES, 0)
    if m.fp_frame.size == 0:
        return counts
    last = _last_person(m, gt)
    on_static = (~np.asarray(free(m.fp_xy, p.static_radius), bool) if free is not None
                 else np.zeros(m.fp_frame.size, bool))
    g_order, g_bounds = _frame_rows(m)
    # a loop over the frames with false positives, each vectorised over its people
    for k in np.unique(m.fp_frame).tolist():
        rows = g_order[g_bounds[k]:g_bounds[k + 1]]
        fps = np.flatnonzero(m.fp_frame == k)
        d = np.hypot(m.fp_xy[fps, 0][:, None] - gt.x[rows][None, :],
                     m.fp_xy[fps, 1][:, None] - gt.y[rows][None, :])
        matched = m.gt_track[rows] >= 0
        ghost = (last[fps] >= 0) & ~np.isin(last[fps], gt.person_id[rows])
        dup = ((d <= p.duplicate_radius) & matched[None, :]).any(axis=1)
        disp = ((d <= p.near_radius) & ~matched[None, :]).any(axis=1)
        alone = ~(d <= p.near_radius).any(axis=1)
        cls = np.select([ghost, dup, disp, alone & on_static[fps], alone], [0, 1, 2, 3, 4], 5)
        for i, n in enumerate(np.bincount(cls, minlength=len(FP_CLASSES)).tolist()):
            counts[FP_CLASSES[i]] += n
    return counts


def _frame_rows(m: FrameMatches) -> tuple[IntArray, IntArray]:
    """Ground-truth rows grouped by frame: frame ``k``'s are ``order[bounds[k]:bounds[k+1]]``."""
    order = np.argsort(m.gt_frame, kind="stable")
    bounds = np.searchsorted(m.gt_frame[order], np.arange(m.frame_times.size + 1))
    return order, bounds


def _switches(gt: GroundTruthTable, m: FrameMatches, p: BreakdownParams) -> dict[str, int]:
    close = 0
    rows = np.flatnonzero(m.switch)
    order, bounds = _frame_rows(m)
    # a loop over the switches (a few per person at most), each against its frame
    for r in rows.tolist():
        k = m.gt_frame[r]
        same = order[bounds[k]:bounds[k + 1]]
        same = same[same != r]
        if same.size and np.hypot(gt.x[same] - gt.x[r], gt.y[same] - gt.y[r]).min() \
                < p.close_pair:
            close += 1
    return {"close_pair": close, "elsewhere": int(rows.size) - close}


def error_breakdown(matches: FrameMatches, gt: GroundTruthTable,
                    scanners_xy: FloatArray | None = None,
                    params: BreakdownParams | None = None, *,
                    free: Free | None = None) -> dict[str, Any]:
    """Misses, false positives and ID switches by class (module docstring).

    Parameters
    ----------
    matches : FrameMatches
        :func:`~crowdscan.evaluation.tracking.frame_matches` of ``gt``.
    gt : GroundTruthTable
        The ground truth ``matches`` was made from (same rows, same order).
    scanners_xy : (S, 2) ndarray, optional
        Scanner positions, for the misses by distance.
    params : BreakdownParams, optional
    free : callable, optional
        ``free(xy, margin)`` of the scene's static geometry (:data:`Free`), for the
        ``static`` false positives.

    Returns
    -------
    dict
        ``misses`` (``total``, ``by_returns``, ``by_motion``, ``by_distance``),
        ``false_positives`` (``total`` and one count per class), ``id_switches``
        (``total``, ``close_pair``, ``elsewhere``): JSON-ready.
    """
    p = params or BreakdownParams()
    if matches.gt_track.shape[0] != len(gt):
        raise ValueError(f"matches of {matches.gt_track.shape[0]} rows for a ground truth of "
                         f"{len(gt)}")
    fps = _false_positives(gt, matches, p, free)
    sw = _switches(gt, matches, p)
    return {"misses": _misses(gt, matches, scanners_xy, p),
            "false_positives": {"total": int(matches.fp_frame.size), **fps},
            "id_switches": {"total": int(matches.switch.sum()), **sw},
            "params": {"recent_s": p.recent, "returns_bins": list(p.returns_bins),
                       "standing_speed": p.standing_speed,
                       "distance_bins_m": list(p.distance_bins),
                       "time_bins_s": list(p.time_bins),
                       "duplicate_radius": p.duplicate_radius, "near_radius": p.near_radius,
                       "close_pair": p.close_pair, "static_radius": p.static_radius}}

