"""The correlation graph of interacting targets and its size-capped components.

Each step, targets whose predicted regions come close are linked; a connected
component of size 1 is tracked by the independent filter (SPEC.md §5.3), a
larger one jointly by RBMC-DAF (§5.4).  This is [C] §6.3.3 (SPEC.md §5.5).

The predicted region of a target is a disc of radius
``region_radius + gate_sigma · σ_max`` around its predicted position, with
``σ_max`` the largest standard deviation of its predicted position
covariance (so an uncertain, coasting target reaches further).  Two targets
are linked when the gap between their regions is below ``link_distance``
(default 0.50 m; [C] uses "20 cm, 15 pixels" between feet):

    ‖μ_i − μ_j‖ − ρ_i − ρ_j < d_link

and — optionally, off by default — when they have a measurement inside both
their gates in this step (then their associations are not independent, which
is exactly when joint association matters).

The cost of a component is bounded: a component larger than ``max_group``
is split by its weakest links.  Links are taken strongest (smallest gap) first,
Kruskal-style, and a link is refused when it would join two pieces whose sizes
add up to more than ``max_group``; every piece is therefore connected and of at
most ``max_group`` targets, and the links cut are the weakest ones that had to
go.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from crowdscan.geometry import close_pairs
from crowdscan.params import check
from crowdscan.types import BoolArray, FloatArray, IntArray


@dataclass(frozen=True)
class GraphParams:
    """Parameters of the correlation graph ([C] §6.3.3).

    Attributes
    ----------
    link_distance : float
        Largest gap between two predicted regions that links them, metres
        (default 0.50: centres closer than 1 m.  [C]'s "20 cm" links feet
        of two people; our targets are people, and on crossings 0.5 m let
        the groups form early enough to halve the ID swaps of 0.2 m).
    region_radius : float
        Radius of a person's region around the predicted position, metres
        (default 0.25: half a shoulder width).
    gate_sigma : float
        The region grows by this many standard deviations of the predicted
        position (default 0: a coasting track's uncertainty is not
        closeness; with 1 σ, sparse floors formed large groups and the
        sampling noise cost more than the joint association gained).
    link_shared_measurements : bool
        Also link targets that share a gated measurement (default False, for
        the same reason; :class:`~crowdscan.tracking.rbmcdaf.RBMCDAF` keeps
        a singleton's best measurement out of a neighbouring group instead).
    max_group : int
        Largest component handed to RBMC-DAF; bigger ones are split by their
        weakest links (default 8).
    """

    link_distance: float = 0.50
    region_radius: float = 0.25
    gate_sigma: float = 0.0
    link_shared_measurements: bool = False
    max_group: int = 8

    def __post_init__(self) -> None:
        check(self.link_distance >= 0.0,
              f"link_distance = {self.link_distance} must be >= 0")
        check(self.region_radius >= 0.0,
              f"region_radius = {self.region_radius} must be >= 0")
        check(self.gate_sigma >= 0.0, f"gate_sigma = {self.gate_sigma} must be >= 0")
        check(self.max_group >= 1, f"max_group = {self.max_group} must be >= 1")


def region_radii(cov: FloatArray, params: GraphParams) -> FloatArray:
    """Radius of each target's predicted region.

    Parameters
    ----------
    cov : (T, 4, 4) ndarray
        Predicted state covariances.
    params : GraphParams

    Returns
    -------
    (T,) ndarray
        ``region_radius + gate_sigma · sqrt(λ_max(P_pos))``, metres.
    """
    P = np.asarray(cov, dtype=np.float64)[..., 0:2, 0:2]
    a, b, d = P[..., 0, 0], P[..., 0, 1], P[..., 1, 1]
    # largest eigenvalue of a symmetric 2 × 2 matrix in closed form
    lam = 0.5 * (a + d) + np.sqrt(np.maximum(0.25 * (a - d) ** 2 + b * b, 0.0))
    radii: FloatArray = params.region_radius + params.gate_sigma * np.sqrt(np.maximum(lam, 0.0))
    return radii


def correlation_edges(mean: FloatArray, cov: FloatArray, params: GraphParams,
                      gated: BoolArray | None = None) -> tuple[IntArray, IntArray, FloatArray]:
    """The links of the correlation graph.

    Parameters
    ----------
    mean : (T, 4) ndarray
        Predicted states.
    cov : (T, 4, 4) ndarray
        Predicted covariances.
    params : GraphParams
    gated : (T, M) bool ndarray, optional
        Which measurements fall in which target's gate; with
        ``link_shared_measurements`` targets sharing one are linked too.

    Returns
    -------
    i, j : (E,) int ndarrays
        The linked pairs, ``i < j``.
    gap : (E,) ndarray
        Gap between the two regions, metres (negative when they overlap);
        smaller is a stronger link.

    Notes
    -----
    [C] §6.3.3; SPEC.md §5.5.  All pairs at once: ``O(T²)`` memory, fine for
    the few hundred targets a floor holds.
    """
    m = np.asarray(mean, dtype=np.float64)
    T = m.shape[0]
    if T < 2:
        empty = np.zeros(0, np.int64)
        return empty, empty.copy(), np.zeros(0)
    share = params.link_shared_measurements and gated is not None and gated.size > 0
    if params.gate_sigma == 0.0 and not share:
        # every region has the same radius: the close pairs by one distance test
        # (a T × T matrix for a few dozen targets, a k-d tree in O(T log T) above)
        reach = 2.0 * params.region_radius + params.link_distance
        # the gap is the square root of the pairs' dx² + dy², bit for bit
        pairs, d2 = close_pairs(m[:, 0:2], math.nextafter(reach, 0.0))
        gap = np.sqrt(d2) - 2.0 * params.region_radius
        keep = gap < params.link_distance
        pi, pj = pairs[:, 0], pairs[:, 1]
        if np.count_nonzero(keep) == keep.size:
            return pi, pj, gap
        return pi[keep], pj[keep], gap[keep]
    rho = region_radii(cov, params)
    diff = m[:, None, 0:2] - m[None, :, 0:2]
    dist = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
    gap = dist - rho[:, None] - rho[None, :]
    link = gap < params.link_distance
    if share:
        assert gated is not None
        g = np.asarray(gated, dtype=np.float64)
        link |= (g @ g.T) > 0.0
    iu, ju = np.nonzero(np.triu(link, k=1))
    return iu.astype(np.int64), ju.astype(np.int64), gap[iu, ju]


def _capped_components(T: int, i: IntArray, j: IntArray, gap: FloatArray,
                       max_group: int) -> IntArray:
    """Kruskal-style union by strongest link first, refusing unions above ``max_group``."""
    # Python lists: the walk reads and writes one element at a time, where a
    # numpy scalar access costs several times a list's (500 people: 200,000 finds)
    parent = list(range(T))
    size = [1] * T

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    # one iteration per link (not per point or beam); links number O(T)
    ii, jj = i.tolist(), j.tolist()
    for e in np.argsort(gap, kind="stable").tolist():
        ra, rb = find(ii[e]), find(jj[e])
        if ra != rb and size[ra] + size[rb] <= max_group:
            if size[ra] < size[rb]:
                ra, rb = rb, ra
            parent[rb] = ra
            size[ra] += size[rb]
    roots = np.array([find(a) for a in range(T)], dtype=np.int64)
    _, labels = np.unique(roots, return_inverse=True)
    out: IntArray = labels.astype(np.int64)
    return out


# up to this many edges connected_labels runs union-find in Python
_UNION_EDGES = 256


def _union_find(n: int, i: IntArray, j: IntArray) -> tuple[list[int], list[list[int]]]:
    """:func:`connected_labels` of a few edges as Python ints (see its notes), and the
    nodes of each component, ascending, in label order."""
    parent = list(range(n))
    for a, b in zip(i.tolist(), j.tolist(), strict=True):  # one iteration per link
        while parent[a] != a:
            a = parent[a]
        while parent[b] != b:
            b = parent[b]
        if a < b:
            parent[b] = a
        elif b < a:
            parent[a] = b
    # ascending: parent[k] <= k is already at its root, the smallest node of
    # k's component, and roots are numbered in order
    out = [0] * n
    members: list[list[int]] = []
    for k in range(n):
        root = parent[k] = parent[parent[k]]
        if root == k:
            out[k] = len(members)
            members.append([k])
        else:
            out[k] = lab = out[root]
            members[lab].append(k)
    return out, members


def connected_labels(n: int, i: IntArray, j: IntArray) -> IntArray:
    """Connected components of an undirected graph given by its edge list.

    Parameters
    ----------
    n : int
        Number of nodes.
    i, j : (E,) int ndarrays
        Edges.

    Returns
    -------
    (n,) int ndarray
        Component labels ``0 … C−1``, numbered by each component's smallest node.

    Notes
    -----
    Up to ``_UNION_EDGES`` edges (the few dozen links of a frame): union-find
    in Python ints, each union keeping the smaller root, so that every node's
    parent is below it and one ascending pass leaves each node at its
    component's smallest node — a handful of numpy calls were the cost.  More
    edges: minimum-label propagation along them with pointer jumping, all in
    array operations, converging in ``O(log diameter)`` rounds.  Both equal
    ``scipy.sparse.csgraph.connected_components`` (tested) without the
    sparse-matrix overhead.
    """
    if i.size <= _UNION_EDGES:
        return np.array(_union_find(n, i, j)[0], dtype=np.int64)
    lab = np.arange(n, dtype=np.int64)
    while True:
        old = lab.copy()
        np.minimum.at(lab, i, lab[j])
        np.minimum.at(lab, j, lab[i])
        lab = lab[lab]
        # (np.array_equal's wrapper cost more than the comparison)
        if not np.count_nonzero(lab != old):
            break
    # converged: lab[lab] == lab, so the labels in use are exactly the roots
    # (lab[k] == k); numbering the roots in order is np.unique's inverse
    rank = (lab == np.arange(n, dtype=np.int64)).cumsum() - 1
    labels: IntArray = rank[lab].reshape(n)
    return labels


def partition(mean: FloatArray, cov: FloatArray, params: GraphParams,
              gated: BoolArray | None = None) -> tuple[list[int], list[list[int]]]:
    """The (size-capped) connected components, as Python lists.

    Parameters
    ----------
    mean : (T, 4) ndarray
    cov : (T, 4, 4) ndarray
    params : GraphParams
    gated : (T, M) bool ndarray, optional
        See :func:`correlation_edges`.

    Returns
    -------
    labels : list of int
        Component label ``0 … C−1`` of each target; every component has at
        most ``params.max_group`` members and is connected in the graph.
    members : list of list of int
        The targets of each component, ascending, in label order (what
        :func:`groups` makes of ``labels``).

    Notes
    -----
    Lists, not arrays: the caller walks the few dozen targets and handful of
    groups of a frame in Python, where each numpy call on them cost more than
    the walk.
    """
    m = np.asarray(mean, dtype=np.float64)
    T = m.shape[0]
    if T == 0:
        return [], []
    i, j, gap = correlation_edges(m, cov, params, gated)
    if i.size <= _UNION_EDGES:
        labels, members = _union_find(T, i, j)
    else:
        labels, members = _members(connected_labels(T, i, j).tolist())
    if max(map(len, members)) <= params.max_group:
        return labels, members
    return _members(_capped_components(T, i, j, gap, params.max_group).tolist())


def _members(labels: list[int]) -> tuple[list[int], list[list[int]]]:
    """``labels`` (``0 … C−1``) and the indices of each label, ascending."""
    out: list[list[int]] = [[] for _ in range(max(labels) + 1)]
    for k, lab in enumerate(labels):
        out[lab].append(k)
    return labels, out


def components(mean: FloatArray, cov: FloatArray, params: GraphParams,
               gated: BoolArray | None = None) -> IntArray:
    """Label each target with its (size-capped) connected component.

    Parameters
    ----------
    mean, cov, params, gated
        As in :func:`partition`.

    Returns
    -------
    (T,) int ndarray
        Component label ``0 … C−1`` of each target; every component has at
        most ``params.max_group`` members and is connected in the graph
        (the labels of :func:`partition`).
    """
    return np.array(partition(mean, cov, params, gated)[0], dtype=np.int64)


def groups(labels: IntArray, min_size: int = 1) -> list[NDArray[np.int64]]:
    """Member indices of each component of at least ``min_size``, in label order (sorted)."""
    if not labels.size:
        return []
    order = labels.argsort(kind="stable").astype(np.int64, copy=False)
    counts = np.bincount(labels)
    ends = counts.cumsum()
    starts = ends - counts
    big = (counts >= min_size).nonzero()[0]
    # plain slices: np.split's overhead dominated when there are many singletons
    return [order[starts[k]:ends[k]] for k in big.tolist()]
