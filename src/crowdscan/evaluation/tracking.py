"""Tracking evaluation: CLEAR-MOT, IDF1 (motmetrics), HOTA, [C]'s success ratio and failure classes.

Matching in time
----------------
Every ground-truth time is one evaluation frame.  It is compared with the
*nearest output frame*: the output frames are the frame times of the tracker
run (``frame_times``, e.g. the ``fused`` rows of ``counts.csv``, one per frame
even when no track was confirmed), or, when those are not given, the distinct
times of ``tracks.csv`` (then a frame without any track is invisible, and a
ground-truth time farther than ``time_tolerance`` from every output time is
compared with no hypotheses at all).  ``time_tolerance`` defaults to 0.75 of
the median output frame period.

Matching in space (CLEAR-MOT, Bernardin & Stiefelhagen 2008, as motmetrics
1.4 computes it): a hypothesis and a person farther apart than ``max_dist``
(default 0.5 m) never match; previous matches are kept while within range, the
rest is a minimum-cost assignment on Euclidean distance.  MOTA = 1 − (FN + FP +
IDSW) / GT; MOTP = mean distance of the matches, metres; IDF1 from the global
identity assignment (Ristani et al. 2016); mostly tracked / lost = matched in
≥ 80 % / < 20 % of a person's frames.  HOTA (Luiten et al. 2021; DetA,
AssA, LocA) on the same frames, with the similarity ``1 − d / max_dist``
(:mod:`crowdscan.evaluation.hota`).

[C]'s success ratio (SPEC.md §5.7, [C] Table 2)
-----------------------------------------------
A ground-truth trajectory is *successful* when it has no failure over its
life; success ratio = successful / all trajectories.  Per person the frames are
followed in time (the hypothesis matched to it, if any) and every failure is
put into one of [C] Table 2's classes:

``missed``
    "Non-detection results in non-trajectory": matched in fewer than 20 % of
    its frames, or not acquired within ``acquire_time`` of appearing.
``broken``
    "Few laser points … results in a broken trajectory": a gap of at least
    ``min_gap`` seconds (or an immediate hand-over) after which a *new* track
    (never on anyone before) takes over, the old track having ended; also a
    track that ends more than ``acquire_time`` before the person leaves.
``too fast``
    As ``broken``, but the person was faster than ``fast_speed`` when the
    old track was lost ("walking too fast makes data association fail").
``disturbed``
    "Noisy measurement disturbs an existing trajectory nearby, and results
    in a broken trajectory": as ``broken``, but the old track lived on away
    from the person (it became a false positive) instead of ending.
``attracted``
    "Noisy measurement attracts an existing trajectory … but then the tracker
    can recover": a gap of at least ``min_gap`` after which the *same* track
    is back on the person.
``swapped``
    "Tracking error caused from mixed data of two closely situated persons" /
    "an existing trajectory is attracted by the new measurement, errors in
    both": the person's track changes to one that was on another person
    before, or its old track goes on to another person.
``false track``
    "Noisy measurement generates a nonexistent trajectory": not a property of
    a person but of a hypothesis — a track id living at least
    ``acquire_time`` and matched in fewer than 20 % of its frames.  Counted
    separately; it does not enter the success ratio.

A trajectory counts once per class it shows (and fails if it shows any).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from crowdscan.errors import InputError
from crowdscan.evaluation.hota import HotaInput, HotaScores, hota, similarity
from crowdscan.io.groundtruth import GroundTruthTable
from crowdscan.params import check
from crowdscan.types import BoolArray, FloatArray, IntArray

FAILURE_CLASSES = ("missed", "broken", "too fast", "false track", "disturbed", "attracted",
                   "swapped")


@dataclass(frozen=True)
class EvaluationParams:
    """Parameters of the tracking evaluation.

    Parameters
    ----------
    max_dist : float
        Largest person–track distance that counts as a match, metres (0.5).
    time_tolerance : float
        Largest gap between a ground-truth time and its output frame, seconds;
        0 = 0.75 of the median output frame period (default 0).
    min_gap : float
        Shortest unmatched stretch that is a failure, seconds (default 0.5).
    acquire_time : float
        Time a track may take to appear after a person does (and to end before
        the person leaves) without a failure, seconds (default 2.0).
    fast_speed : float
        Speed above which a lost track is "too fast", m/s (default 1.8).
    visit_gap : float
        A person absent from the ground truth for longer than this comes
        back as a new identity, seconds (default 0 = never): one identity
        per person per *visit*, which is all a tracker can keep without
        recognising people.
    """

    max_dist: float = 0.5
    time_tolerance: float = 0.0
    min_gap: float = 0.5
    acquire_time: float = 2.0
    fast_speed: float = 1.8
    visit_gap: float = 0.0

    def __post_init__(self) -> None:
        check(math.isfinite(self.max_dist) and self.max_dist > 0,
              f"max_dist = {self.max_dist} must be > 0")
        for name in ("time_tolerance", "min_gap", "acquire_time", "fast_speed", "visit_gap"):
            value = getattr(self, name)
            check(math.isfinite(value) and value >= 0, f"{name} = {value} must be >= 0")


@dataclass(frozen=True)
class TrackingMetrics:
    """Everything ``crowdscan evaluate`` reports (see the module docstring).

    ``matches`` counts every person–track correspondence, the frames where the
    identity switched included (motmetrics' ``num_matches + num_switches``);
    ``num_objects`` is the number of ground-truth rows, ``num_frames`` the
    number of ground-truth times.  ``hota``, ``deta``, ``assa``, ``loca``:
    HOTA and its detection, association and localisation accuracies, each
    averaged over the thresholds α (:mod:`crowdscan.evaluation.hota`).
    """

    mota: float
    motp: float
    idf1: float
    id_switches: int
    false_positives: int
    misses: int
    matches: int
    num_objects: int
    num_frames: int
    mostly_tracked: int
    partially_tracked: int
    mostly_lost: int
    precision: float
    recall: float
    trajectories: int
    successful: int
    success_ratio: float
    failures: dict[str, int] = field(default_factory=dict)
    hota: float = math.nan
    deta: float = math.nan
    assa: float = math.nan
    loca: float = math.nan

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        out = asdict(self)
        for k, v in out.items():
            if isinstance(v, float) and not math.isfinite(v):
                out[k] = None
        return out


@dataclass(frozen=True, eq=False)
class Hypotheses:
    """Tracker output as columns: ``time`` (s), ``track_id``, ``x``, ``y``."""

    time: FloatArray
    track_id: IntArray
    x: FloatArray
    y: FloatArray

    def __post_init__(self) -> None:
        n = np.asarray(self.time).shape[0]
        for name in ("time", "x", "y"):
            value = np.asarray(getattr(self, name), dtype=np.float64).reshape(-1)
            if value.shape[0] != n:
                raise InputError(f"tracks: column {name} has {value.shape[0]} rows, expected {n}")
            bad = np.flatnonzero(~np.isfinite(value))
            if bad.size:
                raise InputError(f"tracks: row {int(bad[0]) + 1}: {name} is {value[bad[0]]}")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "track_id", np.asarray(self.track_id, np.int64).reshape(-1))


def _nearest(sorted_times: FloatArray, query: FloatArray) -> tuple[IntArray, FloatArray]:
    """Index of the nearest value in ``sorted_times`` for each query, and the distance."""
    pos = np.clip(np.searchsorted(sorted_times, query), 1, max(sorted_times.size - 1, 1))
    if sorted_times.size == 1:
        return np.zeros(query.size, np.int64), np.abs(query - sorted_times[0])
    left = sorted_times[pos - 1]
    right = sorted_times[pos]
    take_left = np.abs(query - left) <= np.abs(right - query)
    idx = np.where(take_left, pos - 1, pos)
    return idx.astype(np.int64), np.abs(query - sorted_times[idx])


def split_visits(gt: GroundTruthTable, gap: float) -> GroundTruthTable:
    """The ground truth with each person's visits as identities of their own.

    A visit ends when the person is absent for more than ``gap`` seconds;
    the identities are numbered 1, 2, … in the order of (person, first time).
    ``gap <= 0`` returns ``gt`` itself.
    """
    if gap <= 0 or not len(gt):
        return gt
    order = np.lexsort((gt.time, gt.person_id))
    pid, t = gt.person_id[order], gt.time[order]
    new = np.ones(pid.size, bool)
    new[1:] = (pid[1:] != pid[:-1]) | (t[1:] - t[:-1] > gap)
    visit = np.empty(pid.size, np.int64)
    visit[order] = np.cumsum(new)
    return dataclasses.replace(gt, person_id=visit)


@dataclass(frozen=True, eq=False)
class _Accumulated:
    """motmetrics' accumulator of one evaluation, how its frames map to the inputs, and
    the pairs HOTA scores."""

    acc: Any
    gt_times: FloatArray       # (K,) the evaluation frames: distinct ground-truth times
    gt_inverse: IntArray       # (G,) evaluation frame of each ground-truth row
    frame_of_gt: IntArray      # (K,) output frame compared with each (-1: none)
    hyp_frame: IntArray        # (H,) output frame of each hypothesis row
    pairs: _HotaPairs


def _accumulate(hyp: Hypotheses, gt: GroundTruthTable, p: EvaluationParams,
                frame_times: FloatArray | None) -> _Accumulated:
    """Match ``hyp`` to ``gt`` (visits already split) frame by frame (the module
    docstring) in motmetrics."""
    import motmetrics as mm  # heavy (pandas): imported only when evaluating

    if len(gt) == 0:
        raise InputError("ground truth: no rows")
    gt_times, gt_inverse = np.unique(gt.time, return_inverse=True)
    out_times = np.unique(hyp.time if frame_times is None
                          else np.asarray(frame_times, dtype=np.float64))
    tol = p.time_tolerance
    if tol <= 0:
        tol = 0.75 * float(np.median(np.diff(out_times))) if out_times.size > 1 else math.inf
    if out_times.size:
        frame_of_gt, gap = _nearest(out_times, gt_times)
        frame_of_gt = np.where(gap <= tol, frame_of_gt, -1)
    else:
        frame_of_gt = np.full(gt_times.size, -1, np.int64)
    hyp_frame = (_nearest(out_times, hyp.time)[0] if out_times.size and len(hyp.time)
                 else np.zeros(0, np.int64))
    # hypotheses grouped by output frame
    h_order = np.argsort(hyp_frame, kind="stable")
    h_bounds = np.searchsorted(hyp_frame[h_order], np.arange(out_times.size + 1))
    g_bounds = np.searchsorted(gt_inverse, np.arange(gt_times.size + 1))
    gxy = np.stack((gt.x, gt.y), axis=1)
    hxy = np.stack((hyp.x, hyp.y), axis=1)
    max_d2 = p.max_dist**2

    acc = mm.MOTAccumulator(auto_id=False)
    pairs = _HotaPairs(p.max_dist)
    # a loop over evaluation frames (motmetrics' API is per frame)
    for k in range(gt_times.size):
        grows = np.arange(g_bounds[k], g_bounds[k + 1])
        f = frame_of_gt[k]
        hrows = (h_order[h_bounds[f]:h_bounds[f + 1]] if f >= 0 else np.zeros(0, np.int64))
        diff = gxy[grows][:, None, :] - hxy[hrows][None, :, :]
        d2 = np.einsum("ghi,ghi->gh", diff, diff)
        dist = np.where(d2 <= max_d2, np.sqrt(d2), np.nan)
        acc.update(gt.person_id[grows].tolist(), hyp.track_id[hrows].tolist(), dist, frameid=k)
        pairs.add(k, grows, hrows, dist)
    return _Accumulated(acc, gt_times, gt_inverse, frame_of_gt, hyp_frame, pairs)


def evaluate_tracking(hyp: Hypotheses, gt: GroundTruthTable,
                      params: EvaluationParams | None = None,
                      frame_times: FloatArray | None = None) -> TrackingMetrics:
    """CLEAR-MOT, IDF1 and [C]'s success ratio of tracker output against ground truth.

    Parameters
    ----------
    hyp : Hypotheses
        Tracker output (e.g. from ``tracks.csv``).
    gt : GroundTruthTable
        Ground truth; only ``time, person_id, x, y`` are used (and ``vx, vy``
        for the "too fast" class when present — zeros otherwise).
    params : EvaluationParams, optional
    frame_times : (F,) ndarray, optional
        All output frame times in seconds (see the module docstring).

    Returns
    -------
    TrackingMetrics

    Notes
    -----
    SPEC.md §5.7; [C] §7 and Table 2 for the success ratio.
    """
    p = params or EvaluationParams()
    gt = split_visits(gt, p.visit_gap)   # an empty one: _accumulate says so
    run = _accumulate(hyp, gt, p, frame_times)
    failures, n_traj, n_ok = _success(run.acc.mot_events, gt, run.gt_inverse, run.gt_times, p)
    return _metrics(run.acc, failures, n_traj, n_ok,
                    run.pairs.scores(gt.person_id, hyp.track_id))


_MOT_NAMES = ["mota", "motp", "idf1", "num_switches", "num_false_positives", "num_misses",
              "num_matches", "num_objects", "num_frames", "mostly_tracked",
              "partially_tracked", "mostly_lost", "precision", "recall"]


def _metrics(acc: Any, failures: dict[str, int], n_traj: int, n_ok: int, h: HotaScores
             ) -> TrackingMetrics:
    """motmetrics' summary of ``acc`` with [C]'s success ratio and HOTA."""
    import motmetrics as mm  # heavy (pandas): imported only when evaluating

    summary = mm.metrics.create().compute(acc, metrics=_MOT_NAMES, name="all")
    row = {n: summary[n].iloc[0] for n in _MOT_NAMES}
    return TrackingMetrics(
        mota=float(row["mota"]), motp=float(row["motp"]), idf1=float(row["idf1"]),
        id_switches=int(row["num_switches"]), false_positives=int(row["num_false_positives"]),
        misses=int(row["num_misses"]),
        matches=int(row["num_matches"]) + int(row["num_switches"]),
        num_objects=int(row["num_objects"]), num_frames=int(row["num_frames"]),
        mostly_tracked=int(row["mostly_tracked"]),
        partially_tracked=int(row["partially_tracked"]), mostly_lost=int(row["mostly_lost"]),
        precision=float(row["precision"]), recall=float(row["recall"]),
        trajectories=n_traj, successful=n_ok,
        success_ratio=n_ok / n_traj if n_traj else math.nan, failures=failures,
        hota=h.hota, deta=h.deta, assa=h.assa, loca=h.loca)


class _HotaPairs:
    """The evaluation frames' detections and similar pairs, gathered for :func:`hota`."""

    def __init__(self, max_dist: float) -> None:
        self.max_dist = max_dist
        self.gt_frame: list[IntArray] = []
        self.gt_row: list[IntArray] = []
        self.hyp_frame: list[IntArray] = []
        self.hyp_row: list[IntArray] = []
        self.pairs: list[tuple[IntArray, IntArray, FloatArray]] = []
        self.n_gt = self.n_hyp = 0

    def add(self, k: int, grows: IntArray, hrows: IntArray, dist: FloatArray) -> None:
        """Frame ``k``: ground-truth rows, hypothesis rows, distances (NaN beyond range)."""
        r, c = np.nonzero(np.isfinite(dist))
        sim = similarity(dist[r, c], self.max_dist)
        keep = sim > 0.0
        self.pairs.append((self.n_gt + r[keep], self.n_hyp + c[keep], sim[keep]))
        self.gt_frame.append(np.full(grows.size, k, np.int64))
        self.gt_row.append(grows)
        self.hyp_frame.append(np.full(hrows.size, k, np.int64))
        self.hyp_row.append(hrows)
        self.n_gt += grows.size
        self.n_hyp += hrows.size

    def scores(self, person_id: IntArray, track_id: IntArray) -> HotaScores:
        """HOTA of everything added (ids made dense over the rows that took part)."""
        cat = [np.concatenate(a) if a else np.zeros(0, np.int64)
               for a in (self.gt_frame, self.gt_row, self.hyp_frame, self.hyp_row)]
        gt_frame, gt_row, hyp_frame, hyp_row = cat
        gt_id = np.unique(person_id[gt_row], return_inverse=True)[1].reshape(-1)
        hyp_id = np.unique(track_id[hyp_row], return_inverse=True)[1].reshape(-1)
        pg, ph, sim = (np.concatenate([q[i] for q in self.pairs]) for i in range(3))
        return hota(HotaInput(gt_frame, gt_id, hyp_frame, hyp_id, pg.astype(np.int64),
                              ph.astype(np.int64), sim.astype(np.float64)))


def _success(events: Any, gt: GroundTruthTable, gt_inverse: IntArray, gt_times: FloatArray,
             p: EvaluationParams) -> tuple[dict[str, int], int, int]:
    """[C]'s per-trajectory failure classes from motmetrics' event table."""
    etype = events["Type"].astype(str).to_numpy()
    frame = events.index.get_level_values(0).to_numpy().astype(np.int64)
    oid = events["OId"].to_numpy(dtype=np.float64)
    hid = events["HId"].to_numpy(dtype=np.float64)
    is_match = (etype == "MATCH") | (etype == "SWITCH")
    m_frame, m_oid, m_hid = frame[is_match], oid[is_match].astype(np.int64), hid[is_match]
    m_hid = m_hid.astype(np.int64)
    is_fp = etype == "FP"
    fp_frame, fp_hid = frame[is_fp], hid[is_fp].astype(np.int64)

    # frames each hypothesis exists in, and when it was on whom
    h_all = np.concatenate([m_hid, fp_hid])
    f_all = np.concatenate([m_frame, fp_frame])
    exists = set(zip(h_all.tolist(), f_all.tolist(), strict=True))
    h_first: dict[int, int] = {}
    h_last: dict[int, int] = {}
    for h, f in zip(h_all.tolist(), f_all.tolist(), strict=True):
        h_first[h] = min(h_first.get(h, f), f)
        h_last[h] = max(h_last.get(h, f), f)
    owner_frames: dict[int, list[tuple[int, int]]] = {}
    for f, o, h in zip(m_frame.tolist(), m_oid.tolist(), m_hid.tolist(), strict=True):
        owner_frames.setdefault(h, []).append((f, o))

    counts = dict.fromkeys(FAILURE_CLASSES, 0)
    # false tracks: hypotheses that live long enough and are (almost) never on a person
    uh, total = np.unique(h_all, return_counts=True)
    on_person = np.bincount(np.searchsorted(uh, m_hid), minlength=uh.size)
    for h, n_total, n_on in zip(uh.tolist(), total.tolist(), on_person.tolist(), strict=True):
        life = gt_times[h_last[h]] - gt_times[h_first[h]]
        if life >= p.acquire_time and n_on < 0.2 * n_total:
            counts["false track"] += 1

    match_of = {(f, o): h for f, o, h in zip(m_frame.tolist(), m_oid.tolist(), m_hid.tolist(),
                                             strict=True)}
    speed = np.hypot(gt.vx, gt.vy)
    ids = np.unique(gt.person_id)
    n_ok = 0
    for pid in ids.tolist():
        rows = np.flatnonzero(gt.person_id == pid)
        frames = gt_inverse[rows]
        times = gt_times[frames]
        seq = [match_of.get((int(f), pid), -1) for f in frames.tolist()]
        classes = _classify(seq, frames.tolist(), times, speed[rows], pid, owner_frames,
                            exists, p)
        if not classes:
            n_ok += 1
        for c in classes:
            counts[c] += 1
    return counts, int(ids.size), n_ok


def _classify(seq: list[int], frames: list[int], times: FloatArray, speed: FloatArray,
              pid: int, owner_frames: Mapping[int, list[tuple[int, int]]],
              exists: set[tuple[int, int]], p: EvaluationParams) -> set[str]:
    """Failure classes of one person (see the module docstring)."""
    out: set[str] = set()
    n = len(seq)
    matched = [i for i, h in enumerate(seq) if h >= 0]
    if len(matched) < 0.2 * n or not matched:
        return {"missed"}
    if times[matched[0]] - times[0] > p.acquire_time:
        out.add("missed")
    if times[-1] - times[matched[-1]] > p.acquire_time:
        out.add("broken")

    def was_on_other(h: int, before: int) -> bool:
        return any(f < before and o != pid for f, o in owner_frames.get(h, ()))

    def goes_to_other(h: int, after: int) -> bool:
        return any(f > after and o != pid for f, o in owner_frames.get(h, ()))

    # walk the matched frames: each change of hypothesis or gap is an event
    for a_i, b_i in itertools.pairwise(matched):
        a, b = seq[a_i], seq[b_i]
        gap = times[b_i] - times[a_i]
        long_gap = gap >= p.min_gap
        if a == b:
            if long_gap:
                out.add("attracted")
            continue
        fa, fb = frames[a_i], frames[b_i]
        if was_on_other(b, fb) or goes_to_other(a, fa):
            out.add("swapped")
        elif any((a, f) in exists for f in range(fa + 1, fb + 1)):
            out.add("disturbed")
        elif speed[a_i] > p.fast_speed:
            out.add("too fast")
        else:
            out.add("broken")
    return out


@dataclass(frozen=True, eq=False)
class FrameMatches:
    """Every evaluation frame's CLEAR-MOT outcome, row by row, as :func:`evaluate_tracking`
    counts it (same matching, same motmetrics events).

    Parameters
    ----------
    frame_times : (K,) ndarray
        The evaluation frames: the distinct ground-truth times, ascending.
    gt_frame : (G,) ndarray of int64
        Evaluation frame of each ground-truth row (in the ground truth's row order).
    gt_track : (G,) ndarray of int64
        Track id matched to the row; −1 where the person is missed.
    switch : (G,) ndarray of bool
        The match is an identity switch.
    fp_frame, fp_track : (P,) ndarray of int64
        Evaluation frame and track id of each false positive.
    fp_xy : (P, 2) ndarray
        Its position.

    ``(gt_track < 0).sum()``, ``switch.sum()`` and ``P`` are the metrics'
    misses, ID switches and false positives.
    """

    frame_times: FloatArray
    gt_frame: IntArray
    gt_track: IntArray
    switch: BoolArray
    fp_frame: IntArray
    fp_track: IntArray
    fp_xy: FloatArray


def _lookup(keys: IntArray, query: IntArray) -> IntArray:
    """Index of each ``query`` in ``keys`` (distinct; every query present)."""
    order = np.argsort(keys, kind="stable")
    pos = order[np.searchsorted(keys[order], query)]
    if not np.array_equal(keys[pos], query):
        raise AssertionError("an event without its row")   # motmetrics' ids are the inputs'
    out: IntArray = pos
    return out


def frame_matches(hyp: Hypotheses, gt: GroundTruthTable, params: EvaluationParams | None = None,
                  frame_times: FloatArray | None = None) -> FrameMatches:
    """The matches, misses, switches and false positives behind :func:`evaluate_tracking`.

    Parameters and matching as :func:`evaluate_tracking`; the result says, for
    every ground-truth row, which track (if any) it was matched to and whether
    that was a switch, and where each false positive was.

    Raises
    ------
    InputError
        No ground truth.
    """
    p = params or EvaluationParams()
    gt = split_visits(gt, p.visit_gap)   # an empty one: _accumulate says so
    run = _accumulate(hyp, gt, p, frame_times)
    ev = run.acc.mot_events
    etype = ev["Type"].astype(str).to_numpy()
    frame = ev.index.get_level_values(0).to_numpy().astype(np.int64)
    persons = np.unique(gt.person_id)
    tracks = np.unique(hyp.track_id)
    n_p, n_t = max(persons.size, 1), max(tracks.size, 1)
    gt_keys = run.gt_inverse.astype(np.int64) * n_p + np.searchsorted(persons, gt.person_id)
    gt_track = np.full(len(gt), -1, np.int64)
    switch = np.zeros(len(gt), bool)
    on = (etype == "MATCH") | (etype == "SWITCH")
    oid = ev["OId"].to_numpy(dtype=np.float64)[on].astype(np.int64)
    rows = _lookup(gt_keys, frame[on] * n_p + np.searchsorted(persons, oid))
    gt_track[rows] = ev["HId"].to_numpy(dtype=np.float64)[on].astype(np.int64)
    switch[rows] = etype[on] == "SWITCH"
    fp = etype == "FP"
    fp_track = ev["HId"].to_numpy(dtype=np.float64)[fp].astype(np.int64)
    hyp_keys = run.hyp_frame.astype(np.int64) * n_t + np.searchsorted(tracks, hyp.track_id)
    hrows = _lookup(hyp_keys, run.frame_of_gt[frame[fp]] * n_t
                    + np.searchsorted(tracks, fp_track))
    return FrameMatches(run.gt_times, run.gt_inverse.astype(np.int64), gt_track, switch,
                        frame[fp], fp_track, np.column_stack((hyp.x[hrows], hyp.y[hrows])))
