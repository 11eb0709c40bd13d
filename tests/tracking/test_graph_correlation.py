"""Correlation graph ([C] §6.3.3): links, components, the size cap."""

from __future__ import annotations

import numpy as np
import pytest

from crowdscan.errors import ConfigError
from crowdscan.tracking.graph import (
    GraphParams,
    components,
    connected_labels,
    correlation_edges,
    groups,
    region_radii,
)


def _targets(xy: list[tuple[float, float]], sigma: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    mean = np.zeros((len(xy), 4))
    mean[:, 0:2] = xy
    cov = np.broadcast_to(np.eye(4) * sigma**2, (len(xy), 4, 4)).copy()
    return mean, cov


def test_region_radius_closed_form() -> None:
    cov = np.zeros((1, 4, 4))
    cov[0, 0:2, 0:2] = [[0.04, 0.0], [0.0, 0.01]]
    p = GraphParams(region_radius=0.25, gate_sigma=2.0)
    assert region_radii(cov, p)[0] == pytest.approx(0.25 + 2.0 * 0.2)


def test_link_threshold_exact() -> None:
    p = GraphParams(link_distance=0.2, region_radius=0.25, gate_sigma=0.0)
    # centres 0.69 m apart: gap 0.19 < 0.2 → linked; 0.71 m: gap 0.21 → not
    mean, cov = _targets([(0.0, 0.0), (0.69, 0.0), (5.0, 0.0), (5.71, 0.0)])
    i, j, gap = correlation_edges(mean, cov, p)
    assert list(zip(i.tolist(), j.tolist(), strict=True)) == [(0, 1)]
    assert gap[0] == pytest.approx(0.19)
    labels = components(mean, cov, p)
    assert labels[0] == labels[1]
    assert len({labels[0], labels[2], labels[3]}) == 3


def test_shared_measurement_links() -> None:
    p = GraphParams(gate_sigma=0.0, link_shared_measurements=True)
    mean, cov = _targets([(0.0, 0.0), (3.0, 0.0)])
    gated = np.array([[True, False], [True, True]])
    assert components(mean, cov, p, gated).tolist() == [0, 0]
    p2 = GraphParams(gate_sigma=0.0, link_shared_measurements=False)
    assert len(set(components(mean, cov, p2, gated).tolist())) == 2


def test_cap_splits_by_weakest_links() -> None:
    # a chain of 6 with one weak link in the middle (gaps 0.0, 0.0, 0.15, 0.0, 0.0)
    xs = [0.0, 0.5, 1.0, 1.65, 2.15, 2.65]
    mean, cov = _targets([(x, 0.0) for x in xs])
    p = GraphParams(link_distance=0.2, region_radius=0.25, gate_sigma=0.0, max_group=3)
    labels = components(mean, cov, p)
    members = sorted(sorted(g.tolist()) for g in groups(labels))
    assert members == [[0, 1, 2], [3, 4, 5]]
    uncapped = components(mean, cov, GraphParams(link_distance=0.2, region_radius=0.25,
                                                 gate_sigma=0.0, max_group=10))
    assert len(set(uncapped.tolist())) == 1


def test_cap_bounds_every_component() -> None:
    rng = np.random.default_rng(3)
    mean, cov = _targets([tuple(v) for v in rng.uniform(0, 4, (80, 2))], sigma=0.1)
    for k in (1, 2, 5, 8):
        labels = components(mean, cov, GraphParams(max_group=k))
        assert np.bincount(labels).max() <= k
        assert np.bincount(labels).sum() == 80


def test_empty_and_bad_params() -> None:
    assert components(np.zeros((0, 4)), np.zeros((0, 4, 4)), GraphParams()).size == 0
    with pytest.raises(ConfigError, match="max_group = 0"):
        GraphParams(max_group=0)
    with pytest.raises(ConfigError, match="link_distance"):
        GraphParams(link_distance=-1.0)


@pytest.mark.parametrize("n", [120, 150])
def test_kdtree_path_equals_distance_matrix(n: int) -> None:
    # 120 targets take the T × T broadcast, 150 the k-d tree
    rng = np.random.default_rng(11)
    mean, cov = _targets([tuple(v) for v in rng.uniform(0, 6, (n, 2))], sigma=0.1)
    fast = correlation_edges(mean, cov, GraphParams(gate_sigma=0.0))
    # a vanishing σ term takes the all-pairs path with the same radii
    slow = correlation_edges(mean, cov, GraphParams(gate_sigma=1e-300))
    assert fast[0].size > 20
    np.testing.assert_array_equal(fast[0], slow[0])
    np.testing.assert_array_equal(fast[1], slow[1])
    np.testing.assert_allclose(fast[2], slow[2], atol=1e-12)


def test_connected_labels_equal_scipy() -> None:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    rng = np.random.default_rng(2)
    # both paths: union-find (few edges) and label propagation (many)
    for n, e in ((1, 0), (10, 4), (60, 50), (200, 180), (400, 300), (1000, 1200)):
        i = rng.integers(0, n, e)
        j = rng.integers(0, n, e)
        ours = connected_labels(n, i.astype(np.int64), j.astype(np.int64))
        _, ref = connected_components(coo_matrix((np.ones(e), (i, j)), shape=(n, n)),
                                      directed=False)
        # same partition (scipy also numbers by the smallest node)
        np.testing.assert_array_equal(ours, ref)


def test_partition_lists_equal_components_and_groups() -> None:
    # partition's Python lists (the step's fast path) against the array
    # functions: the same labels and the members groups() makes of them, with
    # few and many links (both union paths) and with the size cap splitting
    from crowdscan.tracking.graph import partition

    rng = np.random.default_rng(5)
    for n, side, cap in ((1, 1.0, 8), (30, 6.0, 8), (50, 20.0, 8), (60, 3.0, 4),
                         (400, 12.0, 8)):
        mean, cov = _targets([tuple(p) for p in rng.uniform(0.0, side, (n, 2))])
        p = GraphParams(max_group=cap)
        labels, members = partition(mean, cov, p)
        arr = components(mean, cov, p)
        assert labels == arr.tolist()
        assert members == [g.tolist() for g in groups(arr)]
    assert partition(np.zeros((0, 4)), np.zeros((0, 4, 4)), GraphParams()) == ([], [])
