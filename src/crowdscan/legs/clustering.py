"""The single-frame clustering baseline ([C] §4.1, SPEC.md §4.1).

The frame's world-frame foreground points are joined into clusters whenever
two of them are closer than a distance gap (single linkage: a KD-tree's pairs
within the gap, then connected components); every cluster is one "leg".  In a
crowd this splits occluded legs and merges touching ones — which is why [C]
replaces it with the accumulated distribution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from crowdscan.params import check
from crowdscan.types import Detections, FloatArray, IntArray, Points


@dataclass(frozen=True)
class ClusteringParams:
    """Parameters of the clustering baseline.

    Parameters
    ----------
    gap : float
        Points closer than this (metres) belong to one cluster (default 0.1).
    min_points : int
        Clusters with fewer points are dropped (default 1: keep all).
    sigma : float
        Standard deviation of a cluster measurement, metres (default 0.05); in (0, 10].
    """

    gap: float = 0.1
    min_points: int = 1
    sigma: float = 0.05

    def __post_init__(self) -> None:
        check(np.isfinite(self.gap) and self.gap > 0, f"gap = {self.gap} must be > 0")
        check(self.min_points >= 1, f"min_points = {self.min_points} must be >= 1")
        check(np.isfinite(self.sigma) and 0 < self.sigma <= 10.0,
              f"sigma = {self.sigma} must be in (0, 10] m: beyond it the filter diverges")


def cluster_labels(xy: FloatArray, gap: float) -> tuple[int, IntArray]:
    """Single-linkage cluster labels of ``(N, 2)`` points for distance ``gap``.

    Returns
    -------
    n : int
        Number of clusters.
    labels : (N,) ndarray of int64
        Cluster of each point, ``0 … n − 1``.
    """
    n_pts = xy.shape[0]
    if n_pts == 0:
        return 0, np.zeros(0, np.int64)
    pairs = cKDTree(xy).query_pairs(gap, output_type="ndarray")
    graph = coo_matrix((np.ones(pairs.shape[0]), (pairs[:, 0], pairs[:, 1])),
                       shape=(n_pts, n_pts))
    n, labels = connected_components(graph, directed=False)
    return int(n), labels.astype(np.int64)


def cluster_points(points: Points, stamp_ns: int,
                   params: ClusteringParams | None = None) -> Detections:
    """One detection per gap-separated cluster of the frame's points.

    Parameters
    ----------
    points : Points
        World-frame foreground points of one frame.
    stamp_ns : int
        The frame's time.
    params : ClusteringParams, optional

    Returns
    -------
    Detections
        ``kind="cluster"``: the clusters' centroids, all ``new``, intensity 1.

    Notes
    -----
    [C] §4.1 (the method [C] compares against).
    """
    p = params or ClusteringParams()
    n, labels = cluster_labels(points.xy, p.gap)
    if n == 0:
        return Detections.empty(stamp_ns, kind="cluster")
    size = np.bincount(labels, minlength=n)
    cx = np.bincount(labels, weights=points.xy[:, 0], minlength=n) / size
    cy = np.bincount(labels, weights=points.xy[:, 1], minlength=n) / size
    keep = size >= p.min_points
    xy = np.stack((cx, cy), axis=1)[keep]
    return Detections.build(stamp_ns, xy, p.sigma, kind="cluster")
