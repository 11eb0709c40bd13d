"""The fast paths of the tracking hot loop give bit-identical results to the plain formulas."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from crowdscan.geometry import BRUTE_PAIRS
from crowdscan.tracking import kalman
from crowdscan.tracking.association import _unique_inverse
from crowdscan.tracking.likelihood import foot_noise
from crowdscan.tracking.tracker.neighbours import nearest_within, pair_finder


def _gaussians(rng: np.random.Generator, k: int) -> tuple[np.ndarray, np.ndarray]:
    A = rng.standard_normal((k, 4, 4))
    P = A @ np.swapaxes(A, 1, 2)
    P[: k // 2, 0:2, 2:4] = 0.0          # birth-like blocks: signed zeros must survive
    P[: k // 2, 2:4, 0:2] = -0.0
    return rng.standard_normal((k, 4)), P


@pytest.mark.parametrize("k", [1, 2, 4, 5, 7, 16, 40])
@pytest.mark.parametrize(("dt", "q"),
                         [(0.033, 0.1), (-0.1, 0.0), (0.1, 0.0), (0.0, 0.1), (-0.0, 0.0)])
def test_predict_paths_bit_identical(k: int, dt: float, q: float) -> None:
    rng = np.random.default_rng(k)
    m, P = _gaussians(rng, k)
    # an array dt takes the general, un-specialised path
    ref_m, ref_P = kalman.predict(m, P, np.full(k, dt), q)
    got_m, got_P = kalman.predict(m, P, dt, q)
    assert got_m.tobytes() == ref_m.tobytes()
    assert got_P.tobytes() == ref_P.tobytes()
    assert got_P.shape == P.shape and got_m.shape == m.shape


@pytest.mark.parametrize("k", [1, 4, 5, 50])
def test_inv2_matches_explicit_formula(k: int) -> None:
    rng = np.random.default_rng(3)
    S = rng.standard_normal((k, 2, 2))
    S[0, 0, 1] = 0.0                      # -b must be -0.0, as in the formula
    inv, det = kalman.inv2(S)
    a, b, c, d = S[:, 0, 0], S[:, 0, 1], S[:, 1, 0], S[:, 1, 1]
    dd = a * d - b * c
    ref = np.stack([d / dd, -b / dd, -c / dd, a / dd], axis=1).reshape(k, 2, 2)
    assert inv.tobytes() == ref.tobytes() and det.tobytes() == dd.tobytes()


@pytest.mark.parametrize("standing", [True, False])
def test_foot_noise_matches_scalar_formula(standing: bool) -> None:
    # nobody standing takes the path without the selections
    rng = np.random.default_rng(4)
    v = rng.standard_normal((30, 2)) * 0.5
    if standing:
        v[0] = 0.0
    R = foot_noise(v, 0.2, 0.1, 0.3)
    for k, (vx, vy) in enumerate(v.tolist()):
        speed = float(np.hypot(vx, vy))
        w = min(max(speed / 0.3, 0.0), 1.0)
        across2 = float(np.sqrt(w * 0.1**2 + (1.0 - w) * 0.2**2)) ** 2
        c, s = (vx / speed, vy / speed) if speed > 1e-12 else (1.0, 0.0)
        a2 = 0.2**2
        ref = [[a2 * c * c + across2 * s * s, (a2 - across2) * c * s],
               [(a2 - across2) * c * s, a2 * s * s + across2 * c * c]]
        assert R[k].tolist() == ref


def test_nearest_within_matches_tree() -> None:
    rng = np.random.default_rng(5)
    ref = rng.uniform(0, 10, (40, 2))
    pts = rng.uniform(0, 10, (300, 2))
    owner, ok = nearest_within(pts, ref, 0.6)
    dist, tree_owner = cKDTree(ref).query(pts, distance_upper_bound=0.6)
    assert np.array_equal(ok, np.isfinite(dist))
    assert np.array_equal(owner[ok], tree_owner[ok])


@pytest.mark.parametrize("k", [3, 8, 20, 45])
def test_update_batch_equals_row_by_row(k: int) -> None:
    # a batch takes the contiguous-copy matmuls and the array inv2, one row the
    # strided matmuls and the Python-float inv2: the same bits either way
    rng = np.random.default_rng(6 + k)
    m, P = _gaussians(rng, k)
    P += 4.0 * np.eye(4)
    z = rng.standard_normal((k, 2))
    B = rng.standard_normal((k, 2, 2)) * 0.1
    R = B @ np.swapaxes(B, 1, 2) + 0.01 * np.eye(2)
    got_m, got_P = kalman.update(m, P, z, R)
    for j in range(k):
        one_m, one_P = kalman.update(m[j:j + 1], P[j:j + 1], z[j:j + 1], R[j:j + 1])
        assert one_m.tobytes() == got_m[j:j + 1].tobytes()
        assert one_P.tobytes() == got_P[j:j + 1].tobytes()


@pytest.mark.parametrize("n", [2, 40, 160])
def test_pair_finder_matches_tree(n: int) -> None:
    # 40 points: brute force; 160: the tree itself (n² > BRUTE_PAIRS)
    assert 40 * 40 <= BRUTE_PAIRS < 160 * 160
    rng = np.random.default_rng(n)
    xy = rng.uniform(0.0, 4.0, (n, 2))
    xy[1] = xy[0] + [0.3, 0.4]          # a pair at distance 0.5 (up to rounding)
    query = pair_finder(xy, 0.8)
    tree = cKDTree(xy)
    for r in (0.0, 0.35, 0.5, float(np.hypot(0.3, 0.4)), 0.8):
        got = query(r)
        assert got.shape[1] == 2 and np.all(got[:, 0] < got[:, 1])
        want = tree.query_pairs(r, output_type="ndarray")
        assert sorted(map(tuple, got.tolist())) == sorted(map(tuple, want.tolist()))


@pytest.mark.parametrize("n", [1, 2, 7, 40])
def test_unique_inverse_matches_numpy(n: int) -> None:
    rng = np.random.default_rng(n)
    x = rng.integers(0, 6, n).astype(np.int64)
    values, inverse = _unique_inverse(x)
    want_values, want_inverse = np.unique(x, return_inverse=True)
    assert values.tobytes() == want_values.tobytes()
    assert inverse.tobytes() == want_inverse.astype(np.int64).tobytes()
