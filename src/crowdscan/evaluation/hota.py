"""HOTA (Luiten et al., IJCV 2021) with a point-distance similarity.

HOTA splits tracking quality into detection (DetA), association (AssA) and
localisation (LocA), each judged at localisation thresholds
``α = 0.05, 0.10, …, 0.95`` and averaged over them:

    S(g, h)   = max(0, 1 − ‖g − h‖ / max_dist)         similarity of a person and a track
    DetA_α    = |TP_α| / (|TP_α| + |FN_α| + |FP_α|)
    AssA_α    = (1 / |TP_α|) Σ_{c ∈ TP_α} A(c),   A(c) = |TPA(c)| / (|TPA| + |FNA| + |FPA|)
    HOTA_α    = √(DetA_α · AssA_α)
    LocA_α    = mean S over TP_α
    HOTA      = mean over α of HOTA_α (DetA, AssA, LocA likewise)

where, for a match ``c`` of person ``g`` and track ``h``, ``TPA(c)`` are the
frames where ``g`` and ``h`` are matched, ``FNA`` those where ``g`` is
matched to another track or none, ``FPA`` those where ``h`` is matched to
another person or none (paper eq. 7–10).

The matching per frame maximises ``S · A_global`` (paper §5.2, the
"potential matches" alignment ``A_global(g, h)``, a Jaccard index of soft
co-occurrence counts over the whole sequence) by the Hungarian algorithm;
a pair is a TP at ``α`` when its similarity is at least ``α``.  This is
TrackEval's ``HOTA.eval_sequence`` (1.3.0) step by step, vectorised over the
pairs and the thresholds; ``tests/tracking/test_tracking_hota.py`` checks it
against a hand-computed example and, when ``trackeval`` is installed (the
``dev`` extra), against TrackEval itself.  TrackEval 1.3.0 runs on numpy 2,
but it requires opencv-python (85 MB) and pycocotools and takes 1.4 s to
import, for one function of a few dozen lines: it is the test's oracle, not a
dependency of ``crowdscan evaluate``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from crowdscan.types import FloatArray, IntArray

ALPHAS = np.arange(1, 20) * 0.05
"""The localisation thresholds α (TrackEval's ``np.arange(0.05, 0.99, 0.05)``, same values)."""

_EPS = float(np.finfo(float).eps)


@dataclass(frozen=True)
class HotaScores:
    """HOTA and its parts, each averaged over :data:`ALPHAS` (NaN-free, in [0, 1])."""

    hota: float
    deta: float
    assa: float
    loca: float


@dataclass(frozen=True, eq=False)
class HotaInput:
    """Detections and their similar pairs, as flat arrays.

    Parameters
    ----------
    gt_frame, gt_id : (G,) ndarray of int
        Evaluation frame and dense person index (``0 … n − 1``) of every
        ground-truth detection; a person appears at most once per frame.
    hyp_frame, hyp_id : (H,) ndarray of int
        The same for every track detection of the evaluation frames.
    pair_gt, pair_hyp : (P,) ndarray of int
        Indices into the ground-truth and track detections of the pairs with
        a positive similarity (the same frame).
    sim : (P,) ndarray of float
        Their similarity, in (0, 1].
    """

    gt_frame: IntArray
    gt_id: IntArray
    hyp_frame: IntArray
    hyp_id: IntArray
    pair_gt: IntArray
    pair_hyp: IntArray
    sim: FloatArray


def similarity(distance: FloatArray, max_dist: float) -> FloatArray:
    """``max(0, 1 − d / max_dist)``: 1 at the person, 0 from the matching radius on."""
    out: FloatArray = np.maximum(0.0, 1.0 - np.asarray(distance, np.float64) / max_dist)
    return out


def hota(data: HotaInput) -> HotaScores:
    """HOTA, DetA, AssA and LocA of one sequence (see the module docstring).

    Without detections on one side the sequence has no true positive: HOTA,
    DetA and AssA are 0 and LocA 1, as TrackEval reports them.
    """
    n_gt, n_hyp = int(data.gt_id.size), int(data.hyp_id.size)
    if n_gt == 0 or n_hyp == 0:
        return HotaScores(0.0, 0.0, 0.0, 1.0)
    gt_count = np.bincount(data.gt_id).astype(np.float64)
    hyp_count = np.bincount(data.hyp_id).astype(np.float64)
    pg, ph, sim = data.pair_gt, data.pair_hyp, np.asarray(data.sim, np.float64)
    # the soft co-occurrence of each (person, track) pair over the sequence (eq. 13)
    row = np.bincount(pg, sim, minlength=n_gt)
    col = np.bincount(ph, sim, minlength=n_hyp)
    denom = row[pg] + col[ph] - sim
    iou = np.where(denom > _EPS, sim / np.where(denom > _EPS, denom, 1.0), 0.0)
    n_hyp_ids = int(hyp_count.size)
    keys, pair_key = np.unique(data.gt_id[pg] * n_hyp_ids + data.hyp_id[ph],
                               return_inverse=True)
    key_g, key_h = keys // n_hyp_ids, keys % n_hyp_ids
    potential = np.bincount(pair_key, iou, minlength=keys.size)
    alignment = potential / (gt_count[key_g] + hyp_count[key_h] - potential)
    matched = _match_frames(data.gt_frame[pg], pg, ph, alignment[pair_key] * sim, sim)
    s = sim[matched]
    hit = s[None, :] >= ALPHAS[:, None] - _EPS                       # (α, matches)
    tp = hit.sum(axis=1).astype(np.float64)
    loca = np.maximum(1e-10, (hit * s).sum(axis=1)) / np.maximum(1e-10, tp)
    # per α, how often each (person, track) pair was a TP; A(c) from those counts
    assa = np.zeros(ALPHAS.size)
    mk = pair_key[matched]
    for a in range(ALPHAS.size):
        count = np.bincount(mk[hit[a]], minlength=keys.size).astype(np.float64)
        score = count / np.maximum(1.0, gt_count[key_g] + hyp_count[key_h] - count)
        assa[a] = float(np.sum(count * score)) / max(1.0, tp[a])
    deta = tp / np.maximum(1.0, n_gt + n_hyp - tp)
    return HotaScores(float(np.mean(np.sqrt(deta * assa))), float(np.mean(deta)),
                      float(np.mean(assa)), float(np.mean(loca)))


def _match_frames(frame: IntArray, pg: IntArray, ph: IntArray, score: FloatArray,
                  sim: FloatArray) -> IntArray:
    """Indices of the pairs the per-frame assignment takes (maximum total ``score``).

    One Hungarian problem per frame over the detections that have a similar
    pair: a detection without one can only be matched at similarity 0,
    which is a TP at no threshold.
    """
    order = np.argsort(frame, kind="stable")
    bounds = np.flatnonzero(np.diff(frame[order])) + 1
    out: list[IntArray] = []
    # a loop over frames (a small assignment each), as TrackEval's
    for idx in np.split(order, bounds) if order.size else []:
        g_u, g_loc = np.unique(pg[idx], return_inverse=True)
        h_u, h_loc = np.unique(ph[idx], return_inverse=True)
        if g_u.size == 1 or h_u.size == 1:
            # one row or one column: the best pair (argmax, as the assignment would)
            out.append(idx[[int(np.argmax(score[idx]))]])
            continue
        mat = np.zeros((g_u.size, h_u.size))
        which = np.full((g_u.size, h_u.size), -1, np.int64)
        mat[g_loc, h_loc] = score[idx]
        which[g_loc, h_loc] = idx
        r, c = linear_sum_assignment(-mat)
        picked = which[r, c]
        out.append(picked[picked >= 0])
    if not out:
        return np.zeros(0, np.int64)
    taken = np.concatenate(out)
    return taken[sim[taken] > 0.0]

