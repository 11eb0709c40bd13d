"""Tests of the single-frame clustering baseline ([C] §4.1)."""

from __future__ import annotations

import numpy as np
import pytest

from crowdscan.errors import ConfigError
from crowdscan.legs.clustering import ClusteringParams, cluster_labels, cluster_points
from crowdscan.types import Points


def pts(xy: np.ndarray) -> Points:
    n = len(xy)
    return Points(np.asarray(xy, float).reshape(-1, 2), np.zeros(n, np.int64),
                  np.arange(n, dtype=np.int64))


def test_clusters_by_gap_with_exact_centroids() -> None:
    a = np.array([[0.0, 0.0], [0.05, 0.0], [0.1, 0.0]])  # chained by 5 cm gaps
    b = np.array([[1.0, 1.0], [1.02, 1.04]])
    d = cluster_points(pts(np.vstack((a, b))), 7, ClusteringParams(gap=0.06))
    assert d.kind == "cluster" and d.new.all() and np.all(d.intensity == 1)
    got = d.xy[np.argsort(d.xy[:, 0])]
    np.testing.assert_allclose(got, [a.mean(axis=0), b.mean(axis=0)])
    # a smaller gap splits the chain
    n, labels = cluster_labels(a, 0.04)
    assert n == 3 and len(set(labels.tolist())) == 3


def test_min_points_empty_and_single() -> None:
    xy = np.array([[0.0, 0.0], [0.01, 0.0], [5.0, 5.0]])
    d = cluster_points(pts(xy), 0, ClusteringParams(min_points=2))
    np.testing.assert_allclose(d.xy, [[0.005, 0.0]])
    assert len(cluster_points(Points.empty(), 0)) == 0
    np.testing.assert_allclose(cluster_points(pts(np.array([[1.0, 2.0]])), 0).xy, [[1.0, 2.0]])
    with pytest.raises(ConfigError, match="gap = 0"):
        ClusteringParams(gap=0.0)
