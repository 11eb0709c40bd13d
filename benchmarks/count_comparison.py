"""[R] Table 1 on a simulation: fuzzy against threshold segmentation, per scanner and fused.

The simulation's per-return truth (``hit_id ≥ 0``) stands in for the
background model, so that the comparison judges the segmentation alone.  It
runs the stages on a simulation — a benchmark, not an evaluation of results
(those are :mod:`crowdscan.evaluation.counting`); ``python
benchmarks/bench_segmentation.py --table`` prints it for ``docs/results.md``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from crowdscan.evaluation.counting import (
    FUSED,
    CountEvalParams,
    beam_weights,
    count_stats,
    present,
    true_counts,
)
from crowdscan.fusion import FusionParams, FusionResult, fuse
from crowdscan.segmentation.fuzzy import FuzzyParams, ScanSegmentation, segment_scan
from crowdscan.segmentation.threshold import ThresholdParams, segment_scan_threshold
from crowdscan.simulation import Simulation
from crowdscan.types import NS_PER_S, BoolArray, FloatArray, IntArray

MAX_GAP = 0.25
"""Seconds between a scan and its ground-truth frame (as :class:`CountEvalParams`)."""


def pair_separated(seg: ScanSegmentation, hit: IntArray, a: int, b: int) -> bool:
    """Does the scanner's most probable segmentation keep persons ``a`` and ``b`` apart?

    Each person's returns go to the node of highest ``P`` among the nodes that
    contain any of them; the pair is separated when neither node holds returns
    of the other person.
    """
    who = hit[seg.beams]
    for me, other in ((a, b), (b, a)):
        mine = np.flatnonzero(who == me)
        if mine.size == 0:
            continue
        holds = (seg.start[:, None] <= mine[None, :]) & (mine[None, :] < seg.stop[:, None])
        cand = np.flatnonzero(holds.any(axis=1))
        if cand.size == 0:
            continue
        best = cand[np.argmax(seg.probability[cand])]
        if np.any(who[seg.start[best]:seg.stop[best]] == other):
            return False
    return True


def pair_resolved(result: FusionResult, xy_a: FloatArray, xy_b: FloatArray,
                  radius: float) -> bool:
    """Fused mass of at least 0.5 near each of the two people (nearer to them than the other)."""
    if not len(result):
        return False
    c, p = result.centers, result.probability
    da, db = np.hypot(*(c - xy_a).T), np.hypot(*(c - xy_b).T)
    mass_a = p[(da < radius) & (da < db)].sum()
    mass_b = p[(db < radius) & (db < da)].sum()
    return bool(mass_a >= 0.5 and mass_b >= 0.5)


def _methods(fuzzy: FuzzyParams, d_max: Sequence[float]
             ) -> dict[str, FuzzyParams | ThresholdParams]:
    """Fuzzy, then one threshold baseline per ``d_max`` with the fuzzy size model."""
    methods: dict[str, FuzzyParams | ThresholdParams] = {"fuzzy": fuzzy}
    for d in d_max:
        methods[f"threshold d_max={d:.2f}"] = ThresholdParams(
            d_max=d, l_min=fuzzy.l_min, l_max=fuzzy.l_max, delta_l=fuzzy.delta_l,
            beam_width=fuzzy.beam_width)
    return methods


def _segment_all(sim: Simulation, params: FuzzyParams | ThresholdParams
                 ) -> list[ScanSegmentation]:
    """Every scan segmented with the true person returns as its foreground."""
    segs: list[ScanSegmentation] = []
    for i, scan in enumerate(sim.scans):
        mask = sim.hit_id[i] >= 0
        k = int(sim.scanner_index[i])
        segs.append(segment_scan(scan, params, mask, k) if isinstance(params, FuzzyParams)
                    else segment_scan_threshold(scan, params, mask, k))
    return segs


def _frame_stamps(frames: list[IntArray], stamps: IntArray) -> IntArray:
    """Each frame's time: its newest scan's stamp."""
    return np.array([max(int(stamps[j]) for j in f if j >= 0) for f in frames], dtype=np.int64)


def _nearest_gt_frame(ft: FloatArray, t: float, j: int) -> int:
    """``j`` (the first ground-truth frame at or after ``t``) or the one before, if nearer."""
    if j > 0 and abs(ft[j - 1] - t) < abs(ft[j] - t):
        return j - 1
    return j


def _close_pairs(sim: Simulation, frames: list[IntArray], frame_stamps: IntArray,
                 seen_by_all: BoolArray, segs: list[ScanSegmentation],
                 fused: list[FusionResult], close: float, resolve_radius: float
                 ) -> dict[str, Any]:
    """Frames with a close pair, those no single scanner separates, those fusion resolves."""
    gt = sim.gt
    ft = gt.frame_times
    starts = np.searchsorted(gt.time, ft)
    stops = np.r_[starts[1:], len(gt)].astype(np.int64)
    n_close = n_unseparated = n_resolved = 0
    gt_frame = np.clip(np.searchsorted(ft, frame_stamps / NS_PER_S), 0, max(ft.size - 1, 0))
    for fi, f in enumerate(frames):
        if ft.size == 0 or np.any(f < 0):
            continue
        j = _nearest_gt_frame(ft, frame_stamps[fi] / NS_PER_S, int(gt_frame[fi]))
        rows = np.arange(starts[j], stops[j])
        both = rows[seen_by_all[rows]]
        if both.size < 2:
            continue
        xy = np.stack((gt.x[both], gt.y[both]), axis=1)
        dist = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
        pairs = np.argwhere(np.triu(dist < close, 1))
        if pairs.size == 0:
            continue
        n_close += 1
        found = False
        for a, b in pairs:
            ida, idb = int(gt.person_id[both[a]]), int(gt.person_id[both[b]])
            if any(pair_separated(segs[int(s)], sim.hit_id[int(s)], ida, idb) for s in f):
                continue
            found = True
            if pair_resolved(fused[fi], xy[a], xy[b], resolve_radius):
                n_resolved += 1
                break
        n_unseparated += int(found)
    return {"frames_with_close_pair": n_close, "not_separated_by_any_scanner": n_unseparated,
            "resolved_by_fusion": n_resolved, "close": close}


def compare_on_simulation(sim: Simulation, *, fuzzy: FuzzyParams, fusion: FusionParams,
                          d_max: Sequence[float] = (0.35, 0.25, 0.20), min_hits: int = 5,
                          close: float = 0.8, resolve_radius: float = 0.3
                          ) -> dict[str, Any]:
    """[R] Table 1 on a simulation: fuzzy vs threshold, per scanner and fused.

    Parameters
    ----------
    sim : Simulation
    fuzzy : FuzzyParams
    fusion : FusionParams
    d_max : sequence of float
        Threshold baselines to run (``φ_max`` and the size model as the
        defaults of :class:`~crowdscan.segmentation.threshold.ThresholdParams`
        with ``l_min, l_max, δ_l`` taken from ``fuzzy``).
    min_hits : int
        Truth as in :func:`~crowdscan.evaluation.counting.evaluate_counts`, in
        reference beams (0.25°): the scanners' resolutions are known here, so a
        coarser scanner needs fewer returns.
    close : float
        Two people are a *close pair* in a frame when their centres are less
        than this apart (metres) and both have ``min_hits`` returns from each
        scanner.
    resolve_radius : float
        See :func:`pair_resolved`.

    Returns
    -------
    dict
        ``table``: method → scanner → :meth:`CountStats.as_dict`;
        ``close_pairs``: frames with a close pair, how many of them no single
        scanner separates (in its fuzzy segmentation's most probable nodes),
        and how many of those the fuzzy fusion resolves;
        ``scans``, ``frames``.
    """
    gt = sim.gt
    stamps = np.array([s.stamp_ns for s in sim.scans], dtype=np.int64)
    frames = [f for f in sim.frames if (f >= 0).any()]
    frame_stamps = _frame_stamps(frames, stamps)
    weights = beam_weights([sc.resolution for sc in sim.scanners],
                           CountEvalParams().reference_resolution)
    fused_truth = true_counts(gt, frame_stamps, None, min_hits, MAX_GAP, weights)
    seen_by_all = np.ones(len(gt), dtype=bool)
    for k in range(len(sim.scanners)):
        seen_by_all &= present(gt, k, min_hits, weights)
    table: dict[str, dict[str, Any]] = {}
    fuzzy_segs: list[ScanSegmentation] = []
    fuzzy_fused: list[FusionResult] = []
    for name, params in _methods(fuzzy, d_max).items():
        segs = _segment_all(sim, params)
        row: dict[str, Any] = {}
        for k, sc in enumerate(sim.scanners):
            idx = np.flatnonzero(sim.scanner_index == k)
            truth = true_counts(gt, stamps[idx], k, min_hits, MAX_GAP, weights)
            row[sc.name] = count_stats(np.array([segs[i].count for i in idx]) - truth).as_dict()
        results = [fuse([segs[j] for j in f if j >= 0], sim.scanners, fusion) for f in frames]
        row[FUSED] = count_stats(np.array([r.count for r in results]) - fused_truth).as_dict()
        table[name] = row
        if name == "fuzzy":
            fuzzy_segs, fuzzy_fused = segs, results
    pairs = _close_pairs(sim, frames, frame_stamps, seen_by_all, fuzzy_segs, fuzzy_fused,
                         close, resolve_radius)
    return {"table": table, "scans": len(sim.scans), "frames": len(frames),
            "min_hits": min_hits, "close_pairs": pairs}


def format_comparison(result: Mapping[str, Any]) -> str:
    """The comparison as a Markdown table (for docs/results.md)."""
    table = result["table"]
    scanners = list(next(iter(table.values())))
    lines = ["| method | " + " | ".join(f"{s} mean\\|Δn\\| | {s} var(Δn)" for s in scanners)
             + " |", "|---|" + "---:|---:|" * len(scanners)]
    for name, row in table.items():
        cells = " | ".join(f"{row[s]['mean_abs']:.3f} | {row[s]['var']:.3f}" for s in scanners)
        lines.append(f"| {name} | {cells} |")
    return "\n".join(lines)
