"""HOTA against a hand-computed sequence and against TrackEval itself."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crowdscan.evaluation.hota import ALPHAS, HotaInput, hota, similarity
from crowdscan.evaluation.tracking import (
    EvaluationParams,
    Hypotheses,
    evaluate_tracking,
    split_visits,
)
from crowdscan.io.groundtruth import GroundTruthTable


def _input(frames: list[tuple[list[int], list[int], np.ndarray]]) -> HotaInput:
    """Flat arrays from per-frame (person ids, track ids, similarity matrix)."""
    gf, gi, hf, hi, pg, ph, sim = [], [], [], [], [], [], []
    for k, (g, h, s) in enumerate(frames):
        g0, h0 = len(gi), len(hi)
        gf += [k] * len(g)
        gi += g
        hf += [k] * len(h)
        hi += h
        r, c = np.nonzero(s > 0)
        pg += (g0 + r).tolist()
        ph += (h0 + c).tolist()
        sim += s[r, c].tolist()
    ints = [np.asarray(a, np.int64) for a in (gf, gi, hf, hi, pg, ph)]
    return HotaInput(*ints, np.asarray(sim, np.float64))


def test_hand_computed_sequence() -> None:
    # one person for 4 frames: track 0 at similarity 0.83 in frames 0–1, track 1 at
    # 0.62 in frames 2–3, and a false track far away in frame 0.
    # α ≤ 0.62 (12 thresholds): 4 TP, FP 1 → DetA 4/5; each (person, track) pair is
    #   matched twice, A = 2 / (4 + 2 − 2) = 1/2, so AssA = 1/2; LocA = 0.725.
    # 0.62 < α ≤ 0.83 (4): 2 TP → DetA 2/7, AssA 1/2, LocA 0.83.
    # α > 0.83 (3): no TP → DetA = AssA = 0, LocA 1 (TrackEval's convention).
    s = lambda v: np.array([[v]])  # noqa: E731
    frames = [([0], [0, 2], np.array([[0.83, 0.0]])), ([0], [0], s(0.83)),
              ([0], [1], s(0.62)), ([0], [1], s(0.62))]
    got = hota(_input(frames))
    assert ALPHAS.size == 19
    n_lo, n_mid, n_hi = 12, 4, 3
    det = [0.8] * n_lo + [2 / 7] * n_mid + [0.0] * n_hi
    ass = [0.5] * n_lo + [0.5] * n_mid + [0.0] * n_hi
    loc = [0.725] * n_lo + [0.83] * n_mid + [1.0] * n_hi
    assert got.deta == pytest.approx(np.mean(det), abs=1e-12)
    assert got.assa == pytest.approx(np.mean(ass), abs=1e-12)
    assert got.loca == pytest.approx(np.mean(loc), abs=1e-12)
    assert got.hota == pytest.approx(np.mean(np.sqrt(np.multiply(det, ass))), abs=1e-12)


def test_perfect_tracking_and_empty_sides() -> None:
    frames = [([0, 1], [5, 6], np.eye(2)) for _ in range(5)]
    got = hota(_input(frames))
    assert (got.hota, got.deta, got.assa, got.loca) == (1.0, 1.0, 1.0, 1.0)
    none = hota(_input([([0], [], np.zeros((1, 0)))]))
    assert (none.hota, none.deta, none.assa, none.loca) == (0.0, 0.0, 0.0, 1.0)


def test_similarity_is_one_minus_distance_over_radius() -> None:
    np.testing.assert_allclose(similarity(np.array([0.0, 0.25, 0.5, 0.9]), 0.5),
                               [1.0, 0.5, 0.0, 0.0])


def _random_sequence(rng: np.random.Generator, n_frames: int
                     ) -> list[tuple[list[int], list[int], np.ndarray]]:
    """People on random walks, tracks that follow them with noise, swap and drop out."""
    n_people, n_tracks = 5, 8
    pos = rng.uniform(0, 3, (n_people, 2))
    owner = rng.permutation(n_tracks)[:n_people]
    frames = []
    for _ in range(n_frames):
        pos += rng.normal(0, 0.05, pos.shape)
        if rng.random() < 0.1:                        # a track takes over someone
            owner[rng.integers(n_people)] = rng.integers(n_tracks)
        present = np.flatnonzero(rng.random(n_people) < 0.9)
        tracks: dict[int, np.ndarray] = {}
        for p in present:
            if rng.random() < 0.85 and int(owner[p]) not in tracks:
                tracks[int(owner[p])] = pos[p] + rng.normal(0, 0.15, 2)
        if rng.random() < 0.3:                        # a false track
            free = [t for t in range(n_tracks) if t not in tracks]
            if free:
                tracks[free[0]] = rng.uniform(0, 3, 2)
        h = sorted(tracks)
        hxy = np.array([tracks[t] for t in h]).reshape(-1, 2)
        d = np.linalg.norm(pos[present][:, None, :] - hxy[None, :, :], axis=2)
        frames.append((present.tolist(), h, similarity(d, 0.5)))
    return frames


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_agrees_with_trackeval(seed: int) -> None:
    trackeval = pytest.importorskip("trackeval")
    frames = _random_sequence(np.random.default_rng(seed), 60)
    data = {
        "num_gt_ids": 5, "num_tracker_ids": 8,
        "num_gt_dets": sum(len(g) for g, _, _ in frames),
        "num_tracker_dets": sum(len(h) for _, h, _ in frames),
        "gt_ids": [np.asarray(g, int) for g, _, _ in frames],
        "tracker_ids": [np.asarray(h, int) for _, h, _ in frames],
        "similarity_scores": [s for _, _, s in frames],
    }
    ref = trackeval.metrics.HOTA().eval_sequence(data)
    got = hota(_input(frames))
    for name, value in (("HOTA", got.hota), ("DetA", got.deta), ("AssA", got.assa),
                        ("LocA", got.loca)):
        assert value == pytest.approx(float(np.mean(ref[name])), abs=1e-12), name


def test_evaluate_tracking_reports_hota() -> None:
    # two people on lines, one track each, the second track swaps to a new id halfway
    t = np.repeat(np.arange(20) * 0.1, 2)
    pid = np.tile([1, 2], 20)
    x = np.where(pid == 1, 0.0, 3.0) + 0.0 * t
    gt = GroundTruthTable(t, pid, x, t.copy(), np.zeros_like(t), np.ones_like(t),
                          np.zeros(t.size, np.int64), np.zeros((t.size, 0), np.int64), ())
    tid = np.where(pid == 1, 10, np.where(t < 1.0, 20, 21))
    hyp = Hypotheses(t, tid, x + 0.12, t.copy())
    m = evaluate_tracking(hyp, gt)
    # every match at similarity 1 − 0.12 / 0.5 = 0.76: a TP at the 15 thresholds ≤ 0.75,
    # none at the 4 above, where LocA counts 1 by convention
    assert m.deta == pytest.approx(15 / 19)
    assert m.loca == pytest.approx((15 * 0.76 + 4) / 19)
    # person 1: one track, A = 1; person 2: two tracks of 10 of its 20 frames, A = 1/2
    # each → AssA_α = (20 · 1 + 20 · 1/2) / 40 = 3/4
    assert m.assa == pytest.approx(0.75 * 15 / 19)
    assert m.hota == pytest.approx(math.sqrt(0.75) * 15 / 19)
    d = m.as_dict()
    assert list(d)[-4:] == ["hota", "deta", "assa", "loca"]


def test_visits_split_a_person_who_leaves_and_comes_back() -> None:
    # person 1 present 0–1 s and 3–4 s, person 2 throughout; one track per visit of
    # person 1: with visits counted, nothing is lost; without, person 1 has two ids
    t = np.round(np.arange(0.0, 4.05, 0.1), 3)
    rows_t, rows_p = [], []
    for tt in t:
        for pid in (1, 2):
            if pid == 2 or tt <= 1.0 + 1e-9 or tt >= 3.0 - 1e-9:
                rows_t.append(tt)
                rows_p.append(pid)
    tt, pid = np.array(rows_t), np.array(rows_p)
    x = np.where(pid == 1, 0.0, 5.0)
    n = tt.size
    gt = GroundTruthTable(tt, pid, x, np.zeros(n), np.zeros(n), np.zeros(n),
                          np.zeros(n, np.int64), np.zeros((n, 0), np.int64), ())
    tid = np.where(pid == 2, 9, np.where(tt < 2.0, 1, 2))
    hyp = Hypotheses(tt, tid, x, np.zeros(n))
    whole = evaluate_tracking(hyp, gt)
    visits = evaluate_tracking(hyp, gt, EvaluationParams(visit_gap=1.0))
    assert whole.trajectories == 2 and whole.id_switches == 1 and whole.idf1 < 1.0
    assert visits.trajectories == 3 and visits.id_switches == 0
    assert visits.idf1 == pytest.approx(1.0) and visits.hota == pytest.approx(1.0)
    assert split_visits(gt, 0.0) is gt
    assert np.unique(split_visits(gt, 1.0).person_id).tolist() == [1, 2, 3]
