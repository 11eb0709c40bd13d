"""The offline stage's parts: collector, clock, ragged smoothing, gap rows, assignment."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from offline_synth import PERIOD, Q, filtered, walk

from crowdscan.errors import ConfigError
from crowdscan.tracking import kalman
from crowdscan.tracking.offline import OfflineParams, TrackletCollector
from crowdscan.tracking.offline.linking import Candidates, assign
from crowdscan.tracking.offline.rows import frame_clock, pack_cov, unpack_cov
from crowdscan.tracking.offline.smoothing import gap_rows, smooth_segments
from crowdscan.types import TrackEstimate


def _spd(rng: np.random.Generator, n: int) -> np.ndarray:
    L = rng.normal(size=(n, 4, 4))
    return L @ L.swapaxes(-1, -2) + 0.1 * np.eye(4)


def test_covariances_pack_to_ten_entries_and_back() -> None:
    P = _spd(np.random.default_rng(0), 5)
    packed = pack_cov(P)
    assert packed.shape == (5, 10) and packed.dtype == np.float32
    np.testing.assert_allclose(unpack_cov(packed), P, rtol=1e-6)
    np.testing.assert_array_equal(unpack_cov(packed), unpack_cov(packed).swapaxes(-1, -2))


def test_collector_groups_rows_by_track_in_frame_order() -> None:
    col = TrackletCollector()
    col.BLOCK = 2                        # merge blocks often: the result must not change
    P = np.eye(4)
    for k in range(7):
        tracks = [TrackEstimate(i, np.array([k, i, 0.0, 0.0]), P * (k + 1), 0.5)
                  for i in ((3, 1) if k % 3 else (1,))]
        col.add(1000 + 10 * k, tracks)
    col.add(2000, [])
    rows = col.rows()
    assert col.frames == 8 and rows.stamp_ns.tolist() == [1000 + 10 * k for k in range(7)] + [
        2000]
    assert rows.track_id.tolist() == [1] * 7 + [3] * 4
    assert rows.frame.tolist() == [0, 1, 2, 3, 4, 5, 6, 1, 2, 4, 5]
    np.testing.assert_array_equal(rows.mean[:7, 0], np.arange(7))
    np.testing.assert_allclose(unpack_cov(rows.cov[7])[0, 0], 2.0)
    assert rows.track_starts().tolist() == [0, 7, 11]
    assert len(TrackletCollector().rows()) == 0


def test_clock_runs_back_a_little_without_a_restart_and_restarts_on_a_jump() -> None:
    s = np.array([0, 100, 90, 200, 300, -5000, -4900]) * 1_000_000   # ms → ns
    clock, epoch = frame_clock(s, backward_tolerance=0.1)
    assert epoch.tolist() == [0, 0, 0, 0, 0, 1, 1]
    np.testing.assert_allclose(clock[:5], [0.0, 0.1, 0.1, 0.2, 0.3])
    np.testing.assert_allclose(clock[5:], [-5.0, -4.9])


def test_ragged_smoothing_is_rts_per_segment() -> None:
    # segments of 1, 5 and 12 rows smoothed in lockstep give each segment's own RTS
    rng = np.random.default_rng(1)
    lengths = [5, 1, 12]
    means, covs, times = [], [], []
    for n in lengths:
        m, P = filtered(walk((rng.normal(), rng.normal()), (1.0, -0.5), n), rng)
        means.append(m)
        covs.append(P)
        times.append(np.cumsum(rng.uniform(0.02, 0.1, n)))
    bounds = np.concatenate([[0], np.cumsum(lengths)])
    mean, cov, t = np.concatenate(means), np.concatenate(covs), np.concatenate(times)
    packed = pack_cov(cov)
    want = np.array([0, 5, 6, 10, 17])
    sm, sP = smooth_segments(mean, packed, t, bounds, Q, want)
    full_m, full_P = [], []
    for g in range(len(lengths)):
        rows = slice(bounds[g], bounds[g + 1])
        m, P = kalman.rts_smooth(mean[rows], unpack_cov(packed[rows]), np.diff(t[rows]), Q)
        full_m.append(m)
        full_P.append(P)
    np.testing.assert_allclose(sm, np.concatenate(full_m), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(sP, np.concatenate(full_P)[want], rtol=1e-12, atol=1e-12)


def test_gap_rows_are_the_smoother_over_frames_without_data() -> None:
    # filter a walk with two frames unmeasured (4 and 5), smooth it whole; then smooth
    # it without those frames and fill them: the same estimates, to rounding
    rng = np.random.default_rng(2)
    n = 10
    dt = np.full(n - 1, PERIOD)
    path = walk((0.0, 0.0), (1.2, 0.3), n)
    z = path + rng.normal(0, 0.08, path.shape)
    R = 0.08**2 * np.eye(2)
    m, P = np.array([z[0, 0], z[0, 1], 0.0, 0.0]), np.diag([0.0064, 0.0064, 1.0, 1.0])
    fm, fP = [m], [P]
    for k in range(1, n):
        m, P = kalman.predict(m, P, PERIOD, Q)
        if k not in (4, 5):
            m, P = kalman.update(m, P, z[k], R)
        fm.append(m)
        fP.append(P)
    fm_a, fP_a = np.array(fm), np.array(fP)
    whole_m, _ = kalman.rts_smooth(fm_a, fP_a, dt, Q)
    keep = np.array([k for k in range(n) if k not in (4, 5)])
    t = np.arange(n) * PERIOD
    sm, sP = kalman.rts_smooth(fm_a[keep], fP_a[keep], np.diff(t[keep]), Q)
    np.testing.assert_allclose(sm, whole_m[keep], rtol=1e-9, atol=1e-12)
    right = 4                               # frame 6's position in keep
    filled = gap_rows(fm_a[[3, 3]], fP_a[[3, 3]], t[[3, 3]], sm[[right] * 2],
                      sP[[right] * 2], t[[6, 6]], t[[4, 5]], Q)
    np.testing.assert_allclose(filled, whole_m[[4, 5]], rtol=1e-9, atol=1e-12)


def _best_matching_cost(src, dst, cost) -> float:
    """Brute force: the least total cost of links with each end and start used once (or not)."""
    best = 0.0
    k = len(src)
    for r in range(1, k + 1):
        for chosen in itertools.combinations(range(k), r):
            s = [src[c] for c in chosen]
            d = [dst[c] for c in chosen]
            if len(set(s)) == r and len(set(d)) == r:
                best = min(best, sum(cost[c] for c in chosen))
    return best


@pytest.mark.parametrize("seed", range(8))
def test_assignment_is_the_best_matching(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 6
    pairs = sorted({(int(a), int(b)) for a, b in rng.integers(0, n, (9, 2)) if a != b})
    src = np.array([a for a, _ in pairs])
    dst = np.array([b for _, b in pairs])
    cost = rng.normal(-1.0, 2.0, src.size)
    succ = assign(n, Candidates.concat([Candidates(src, dst, cost)]))
    taken = {(i, int(s)) for i, s in enumerate(succ) if s >= 0}
    assert taken <= set(pairs)
    assert len({s for _, s in taken}) == len(taken)
    total = sum(cost[pairs.index(p)] for p in taken)
    assert total == pytest.approx(_best_matching_cost(src.tolist(), dst.tolist(),
                                                      cost.tolist()))
    assert (assign(3, Candidates(np.zeros(0, np.int64), np.zeros(0, np.int64),
                                 np.zeros(0))) == -1).all()


def test_duplicate_candidates_keep_their_lowest_cost() -> None:
    c = Candidates.concat([Candidates(np.array([0, 0]), np.array([1, 1]), np.array([-1.0, -3.0])),
                           Candidates(np.array([0]), np.array([1]), np.array([-2.0]))])
    assert c.src.tolist() == [0] and c.cost.tolist() == [-3.0]


def test_bad_parameters() -> None:
    with pytest.raises(ConfigError, match="max_gap = 0"):
        OfflineParams(max_gap=0.0)
    with pytest.raises(ConfigError, match="keep_bonus = -1"):
        OfflineParams(keep_bonus=-1.0)
    assert OfflineParams(contact_distance=0.0, max_fill=0.0).enabled
