"""Reuter's fuzzy segmentation of one scan: connectedness, split tree, fuzzy counts.

One scanner's dynamic returns ``m_1 … m_L`` (in angular order) are linked by a
fuzzy connectedness ``μ`` (SPEC §3.2).  Splitting the whole path recursively at
its weakest link (the first of ties) gives a binary *split tree*: every node is
a run of consecutive returns with strength ``s(p)`` = its weakest link, and the
fuzzy number of segments ``n``, the fuzzy number of pedestrians ``n_ped`` and
every node's probability ``P(p_i)`` follow from it (SPEC §3.3–§3.6).

How the tree is built without recursion
---------------------------------------
The split tree at minimum links is the *Cartesian tree* of the link strengths
(minimum at the root, ties: leftmost is the ancestor).  The node of link ``k``
spans from just after the nearest link on its left with ``μ ≤ μ_k`` to just
before the nearest link on its right with ``μ < μ_k``; its parent is the
deeper of those two links.  Both neighbours come from one ``K × K``
comparison.  Sorted in pre-order, every subtree is a contiguous block of
nodes, so the products over ancestors in eq. 20 are a cumulative sum of a
difference array, and ``n(p)``, ``n_ped(p)`` are summed bottom-up one tree
level at a time (all-descendant matrices for deep, chain-like trees).

Links of strength exactly 1 are never split: any node below a node of strength
1 has the factor ``1 − s = 0`` in eq. 20 and contributes nothing to ``n``,
``n_ped`` or ``Σ P``.  Maximal runs of returns joined by ``μ = 1`` links are
therefore kept as single leaves ("atoms", strength 1), and only the ``K`` weak
links (``μ < 1``) are organised into the tree; the node list omits the
zero-probability nodes inside atoms.  A person seen at body height is mostly
one atom, so ``K`` is a few links per person and a scan costs microseconds.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import cast

import numpy as np
from numpy.typing import ArrayLike

from crowdscan.geometry import transform_points
from crowdscan.params import check
from crowdscan.types import BoolArray, FloatArray, IntArray, Scan, Scanner, Segment, read_only


@dataclass(frozen=True)
class FuzzyParams:
    """Parameters of the fuzzy connectedness and the pedestrian size model.

    The defaults minimise the mean per-scan ``|Δn|`` of a grid search on
    seeded 130 s ``lab`` simulations (per-return truth as the foreground;
    docs/results.md).

    The angular resolution ``φ_res`` is not a parameter: it is the scanner's
    ``angle_increment``.

    Parameters
    ----------
    c : float
        Base of the angular connectedness ``μ_φ = c^(Δφ/φ_res − 1)`` ([R] eq. 3),
        in ``[0, 1]``.  Default 0.3: each missing beam multiplies the
        connectedness by 0.3.
    alpha : float
        Inflection point (metres) of the range sigmoid ``μ_r = 1 − S(Δr; α, δ)``
        ([R] eq. 4–5).  Default 0.15 m: consecutive returns that jump more than
        that in range are more likely two objects than one.
    delta : float
        Half-width (metres) of that sigmoid, ``> 0``.  Default 0.05 m, so range
        jumps below 10 cm (noise of a few cm, the curve of a torso) give
        ``μ_r = 1`` and jumps above 20 cm give ``μ_r = 0``.
    l_min, l_max : float
        Inflection points (metres) of the size model ``P_ped(w)`` ([R] eq. 18):
        side view of a small person (seen partly), front view of a large one.  Defaults 0.15
        and 0.75 m; ``0 ≤ l_min < l_max``.
    delta_l : float
        Half-width (metres) of the size-model sigmoids, ``> 0``.  Default 0.08 m.
    beam_width : bool
        Add one beam's angle to ``δφ`` in the width ``w = r̄ tan(δφ)`` (SPEC §3.5
        leaves it open).  Default True: ``k`` returns cover ``k`` beam footprints,
        so a single return has a small width instead of zero.  This is also what
        keeps the width unbiased at every angular resolution: an object of
        width ``W`` at range ``r`` gets about ``W / (r φ_res)`` returns, whose
        first-to-last angle falls one beam short of ``W / r``.
    partial_view : bool
        A node whose first or last return is hidden — one of the two beams
        next to it on that side returns nearer by ``occlusion_margin``, or
        lies outside the field of view — is a partly seen object: its width
        is only a lower bound, so eq. 18's lower sigmoid is taken at
        ``min(l_min, partial_beams · b)`` with half-width ``min(δ_l, b)``,
        ``b = r̄ tan φ_res`` the beam spacing at its range
        (:func:`node_size_probability`).  A single return (a mixed pixel at
        a depth edge) stays improbable; two or more consecutive returns on a
        surface beside a nearer object can be a person half hidden behind
        it.  Default True (an extension of [R]: a person partly hidden
        behind another is narrower than ``l_min``).
    partial_beams : float
        That inflection in beam spacings, ``> 0`` (default 1.5: between one
        return and two).
    occlusion_margin : float
        How much nearer (metres) a neighbouring return must be to hide a
        node's end, ``>= 0`` (default 0.30 m, as the fusion's: more than a
        torso's depth).

    Notes
    -----
    *Other resolutions.*  ``α`` and ``δ`` are [R]'s fixed metres, at every
    resolution: a range tolerance growing with the lateral beam spacing
    (``α + κ r̄ max(φ_res − 0.25°, 0)``) merged the close groups of ``lab``
    and under-counted foreign recordings at 1°.  The size model needs no
    change either: with ``beam_width`` a fragment's width is its returns'
    footprint at any resolution.
    """

    c: float = 0.3
    alpha: float = 0.15
    delta: float = 0.05
    l_min: float = 0.15
    l_max: float = 0.75
    delta_l: float = 0.08
    beam_width: bool = True
    partial_view: bool = True
    partial_beams: float = 1.5
    occlusion_margin: float = 0.30

    def __post_init__(self) -> None:
        for name in ("c", "alpha", "delta", "l_min", "l_max", "delta_l", "partial_beams",
                     "occlusion_margin"):
            value = getattr(self, name)
            check(isinstance(value, int | float) and math.isfinite(value),
                  f"{name} = {value!r} must be a finite number")
        check(0.0 <= self.c <= 1.0, f"c = {self.c} must be in [0, 1]")
        check(self.delta > 0.0, f"delta = {self.delta} must be > 0")
        check(self.alpha >= 0.0, f"alpha = {self.alpha} must be >= 0")
        check(self.delta_l > 0.0, f"delta_l = {self.delta_l} must be > 0")
        check(self.l_min >= 0.0, f"l_min = {self.l_min} must be >= 0")
        check(self.l_min < self.l_max,
              f"l_min = {self.l_min} must be < l_max = {self.l_max}")
        check(self.partial_beams > 0.0, f"partial_beams = {self.partial_beams} must be > 0")
        check(self.occlusion_margin >= 0.0,
              f"occlusion_margin = {self.occlusion_margin} must be >= 0")


def spline_sigmoid(x: ArrayLike, alpha: float | FloatArray,
                   delta: float | FloatArray) -> FloatArray:
    """The quadratic spline sigmoid ``S(x; α, δ)``.

    Parameters
    ----------
    x : (...) array_like
    alpha : float or ndarray
        Inflection point, ``S(α) = 0.5`` (an array: one per element of ``x``).
    delta : float or ndarray
        Half-width (``> 0``): ``S = 0`` below ``α − δ`` and ``1`` above ``α + δ``.

    Returns
    -------
    (...) ndarray of float64

    Notes
    -----
    [R] eq. 5 (SPEC §3.2).  ``t = (x − α + δ) / 2δ`` clipped to ``[0, 1]`` gives
    ``2t²`` on the lower half and ``1 − 2(1 − t)²`` on the upper half, which are
    the spec's pieces since ``(α + δ − x) / 2δ = 1 − t``.
    """
    t = np.clip((np.asarray(x, dtype=np.float64) - alpha + delta) / (2.0 * delta), 0.0, 1.0)
    out: FloatArray = np.where(t <= 0.5, 2.0 * t * t, 1.0 - 2.0 * (1.0 - t) ** 2)
    return out


def pedestrian_probability(width: ArrayLike, l_min: float, l_max: float,
                           delta_l: float) -> FloatArray:
    """Size model ``P_ped(w) = S(w; l_min, δ_l) · (1 − S(w; l_max, δ_l))``.

    Parameters
    ----------
    width : (...) array_like
        Extents in metres.
    l_min, l_max, delta_l : float
        Inflections and half-width of the two sigmoids.

    Returns
    -------
    (...) ndarray of float64 in ``[0, 1]``

    Notes
    -----
    [R] eq. 18 (SPEC §3.5).
    """
    w = np.asarray(width, dtype=np.float64)
    out: FloatArray = spline_sigmoid(w, l_min, delta_l) * (1.0 - spline_sigmoid(w, l_max, delta_l))
    return out


def node_size_probability(width: FloatArray, mean_range: FloatArray, partial: BoolArray,
                          resolution: float, params: FuzzyParams) -> FloatArray:
    """``P_ped`` of every node; partly seen nodes with the lower bound at the beam spacing.

    Parameters
    ----------
    width, mean_range : (N,) ndarray
        ``w(p)`` and ``r̄(p)`` of each node.
    partial : (N,) ndarray of bool
        The node's end is hidden (``FuzzyParams.partial_view``).
    resolution : float
        ``φ_res``.
    params : FuzzyParams

    Returns
    -------
    (N,) ndarray in ``[0, 1]``

    Notes
    -----
    [R] eq. 18; for a partly seen node the lower sigmoid is
    ``S(w; min(l_min, k b), min(δ_l, b))`` with ``b = r̄ tan φ_res`` and ``k``
    = ``partial_beams``: in beams, the same at every resolution and range.
    """
    pp = pedestrian_probability(width, params.l_min, params.l_max, params.delta_l)
    if not params.partial_view or not partial.any():
        return pp
    b = mean_range[partial] * math.tan(resolution)
    low = np.minimum(params.l_min, params.partial_beams * b)
    half = np.minimum(params.delta_l, b)
    w = width[partial]
    out = pp.copy()
    out[partial] = spline_sigmoid(w, low, half) * (1.0 - spline_sigmoid(w, params.l_max,
                                                                      params.delta_l))
    return out


def hidden_ends(scan_ranges: FloatArray, beams: IntArray, ranges: FloatArray, step: int,
                margin: float) -> BoolArray:
    """``(L, 2)``: the beam before / after each return (in angular order) hides it.

    A return's side is hidden when one of the two beams next to it on that
    side returns nearer by ``margin`` or lies outside the scan (the field of
    view's edge); ``step`` is +1 when the beam index grows with the angle,
    −1 otherwise.
    """
    n = scan_ranges.shape[0]
    out = np.zeros((beams.shape[0], 2), dtype=bool)
    for side, sign in ((0, -step), (1, step)):
        for k in (1, 2):
            nb = beams + sign * k
            outside = (nb < 0) | (nb >= n)
            near = scan_ranges[np.clip(nb, 0, n - 1)] < ranges - margin
            out[:, side] |= outside | near
    return out


def connectedness(ranges: ArrayLike, angles: ArrayLike, resolution: float,
                  params: FuzzyParams) -> FloatArray:
    """Fuzzy connectedness of every pair of consecutive returns, at once.

    Parameters
    ----------
    ranges : (L,) array_like
        Ranges of the returns, in angular order.
    angles : (L,) array_like
        Their beam angles (radians).
    resolution : float
        The scanner's angular resolution ``φ_res`` (``> 0``).
    params : FuzzyParams

    Returns
    -------
    (L − 1,) ndarray of float64
        ``μ(m_i, m_{i+1})`` in ``[0, 1]``; 1 for adjacent beams at equal range.

    Notes
    -----
    [R] eq. 3, 4 and 6 (SPEC §3.2): ``μ = c^(Δφ/φ_res − 1) · (1 − S(Δr; α, δ))``.
    """
    r = np.asarray(ranges, dtype=np.float64)
    a = np.asarray(angles, dtype=np.float64)
    steps = np.abs(np.diff(a)) / resolution
    # angles are angle_min + i·increment: snap float noise so adjacent beams give exactly 1
    nearest = np.rint(steps)
    steps = np.where(np.abs(steps - nearest) < 1e-6, nearest, steps)
    # 0.0 ** 0 == 1, so c = 0 still connects adjacent beams and cuts every gap
    mu_phi = np.power(params.c, np.maximum(steps - 1.0, 0.0))
    mu_r = 1.0 - spline_sigmoid(np.abs(np.diff(r)), params.alpha, params.delta)
    out: FloatArray = mu_phi * mu_r
    return out


def path_strength(mu: ArrayLike) -> float:
    """Strength ``s(p)`` of a path: its weakest link; 1 for a single return.

    Parameters
    ----------
    mu : (l_p − 1,) array_like
        Connectedness of the path's links.

    Notes
    -----
    [R] eq. 7 (SPEC §3.3).
    """
    m = np.asarray(mu, dtype=np.float64)
    return float(m.min()) if m.size else 1.0


@dataclass(frozen=True, eq=False)
class ScanSegmentation:
    """The segments of one scan (split-tree nodes, or threshold segments) as arrays.

    Node arrays have one entry per node, in pre-order (every parent before its
    children; the root, if any, is node 0).  A node covers the returns
    ``start[i] : stop[i]`` of the scan's returns (not beams).

    Parameters
    ----------
    method : str
        ``"fuzzy"`` or ``"threshold"``.
    scanner_index : int
        Index of the scanner in the recording.
    stamp_ns : int
        Stamp of the scan.
    beams : (L,) ndarray of int64
        Beam index of each return, ascending.
    ranges, angles : (L,) ndarray of float64
        Range and scanner-frame angle of each return.
    start, stop : (N,) ndarray of int64
        Return interval of each node.
    strength : (N,) ndarray
        ``s(p)``; 1 for atoms and threshold segments.
    width : (N,) ndarray
        ``w(p)`` (metres).
    p_ped : (N,) ndarray
        ``P_ped(w(p))`` (a partly seen node's: ``FuzzyParams.partial_view``).
    p_cv : (N,) ndarray
        ``P(p) / P_ped(w(p))`` = ``s(p) Π_ancestors (1 − s)`` ([R] eq. 22): the
        probability that the node is one object, size not counted.
    probability : (N,) ndarray
        ``P(p_i)`` ([R] eq. 20); for threshold segments 1 if the size passes, else 0.
    parent : (N,) ndarray of int64
        Parent node, ``-1`` for roots.
    n_segments, n_ped : (N,) ndarray
        ``n(p)`` and ``n_ped(p)`` of every node ([R] eq. 11, 19).
    count : float
        Estimated number of people in the scan (``n_ped(root)`` for fuzzy).
    scan_ranges : (n_beams,) ndarray or None
        All ranges of the scan (static returns included), when segmented from a
        :class:`~crowdscan.types.Scan`: the fusion uses them to tell what
        hides what.
    p_count : (N,) ndarray or None
        [R]'s ``P(p_i)`` with eq. 18 as it is, where ``probability`` differs
        from it (``FuzzyParams.partial_view``: a partly seen node's
        probability); ``count`` and ``n_ped`` are its sums.  None: the same
        as ``probability``.
    """

    method: str
    scanner_index: int
    stamp_ns: int
    beams: IntArray
    ranges: FloatArray
    angles: FloatArray
    start: IntArray
    stop: IntArray
    strength: FloatArray
    width: FloatArray
    p_ped: FloatArray
    p_cv: FloatArray
    probability: FloatArray
    parent: IntArray
    n_segments: FloatArray
    n_ped: FloatArray
    count: float
    scan_ranges: FloatArray | None = None
    p_count: FloatArray | None = None
    _world: dict[int, FloatArray] = field(default_factory=dict, repr=False, compare=False)

    def __len__(self) -> int:
        return int(self.start.shape[0])

    @property
    def counted(self) -> FloatArray:
        """Each node's share of :attr:`count` (``p_count``, or ``probability``)."""
        return self.probability if self.p_count is None else self.p_count

    @property
    def n_returns(self) -> int:
        """Number of returns ``L``."""
        return int(self.beams.shape[0])

    def world_xy(self, scanner: Scanner) -> FloatArray:
        """(L, 2) returns in the world frame (cached per scan)."""
        key = id(scanner)
        cached = self._world.get(key)
        if cached is None:
            local = np.stack((self.ranges * np.cos(self.angles),
                              self.ranges * np.sin(self.angles)), axis=-1)
            cached = read_only(transform_points(scanner.pose, local))
            self._world[key] = cached
        return cached

    def to_segments(self, scanner: Scanner, min_probability: float = 0.0) -> list[Segment]:
        """The nodes as :class:`~crowdscan.types.Segment` objects (world frame).

        Parameters
        ----------
        scanner : Scanner
            The scanner of this scan (for its pose).
        min_probability : float
            Keep nodes with ``P(p_i) ≥`` this; 0 keeps all.  A dropped node's
            children are re-attached to its nearest kept ancestor.

        Returns
        -------
        list of Segment
            In pre-order; ``parent`` indexes into this list.
        """
        xy = self.world_xy(scanner)
        keep = np.flatnonzero(self.probability >= min_probability)
        new_index = np.full(len(self), -1, dtype=np.int64)
        new_index[keep] = np.arange(keep.size)
        out: list[Segment] = []
        for i in keep:
            p = int(self.parent[i])
            while p >= 0 and new_index[p] < 0:  # walk up past dropped nodes
                p = int(self.parent[p])
            a, b = int(self.start[i]), int(self.stop[i])
            out.append(Segment(self.scanner_index, self.beams[a:b], xy[a:b],
                               float(min(self.strength[i], 1.0)),
                               float(np.clip(self.probability[i], 0.0, 1.0)),
                               int(new_index[p]) if p >= 0 else -1, float(self.width[i])))
        return out


def _empty_float() -> FloatArray:
    return read_only(np.zeros(0, dtype=np.float64))


def _empty_int() -> IntArray:
    return read_only(np.zeros(0, dtype=np.int64))


def empty_segmentation(method: str, scanner_index: int, stamp_ns: int) -> ScanSegmentation:
    """A scan without returns: no nodes, count 0."""
    e, ei = _empty_float(), _empty_int()
    return ScanSegmentation(method, scanner_index, stamp_ns, ei, e, e, ei, ei, e, e, e, e, e,
                            ei, e, e, 0.0)


def node_mean_ranges(ranges: FloatArray, start: IntArray, stop: IntArray) -> FloatArray:
    """Mean range ``r̄(p)`` of every node's returns ``[start, stop)``, at once."""
    csum = np.concatenate(([0.0], np.cumsum(ranges)))
    out: FloatArray = (csum[stop] - csum[start]) / (stop - start)
    return out


def node_widths(ranges: FloatArray, angles: FloatArray, start: IntArray, stop: IntArray,
                resolution: float, beam_width: bool) -> FloatArray:
    """Width ``w(p) = r̄(p) · tan(δφ(p))`` of every node, at once.

    Parameters
    ----------
    ranges, angles : (L,) ndarray
    start, stop : (N,) ndarray of int64
        Return interval of each node (``stop`` exclusive, ``stop > start``).
    resolution : float
        ``φ_res``; added to ``δφ`` when ``beam_width``.
    beam_width : bool

    Returns
    -------
    (N,) ndarray

    Notes
    -----
    SPEC §3.5 (the transcription of [R] eq. 17 garbled ``tan`` into ``arctan``).
    """
    mean_r = node_mean_ranges(ranges, start, stop)
    dphi = np.abs(angles[stop - 1] - angles[start]) + (resolution if beam_width else 0.0)
    out: FloatArray = mean_r * np.tan(np.minimum(dphi, 0.5 * np.pi - 1e-6))
    return out


def split_tree(mu: FloatArray) -> tuple[IntArray, IntArray, IntArray, FloatArray]:
    """The split tree of a path over its links, atoms kept whole, in pre-order.

    Parameters
    ----------
    mu : (L − 1,) ndarray
        Link strengths.

    Returns
    -------
    start, stop : (N,) ndarray of int64
        Return interval of each node (``stop`` exclusive), ``N = 2K + 1`` for
        ``K`` links weaker than 1; in pre-order, so node 0 is the root and the
        subtree of node ``p`` is the contiguous block of nodes after it.
    parent : (N,) ndarray of int64
        Parent node (``-1`` for the root).
    strength : (N,) ndarray
        ``s(p)`` of each node (1 for the atoms, the leaves).

    Notes
    -----
    [R] §5.3 (SPEC §3.4): split at the weakest link, first of ties — the
    Cartesian tree of ``mu``; see the module docstring.
    """
    L = mu.shape[0] + 1
    weak = np.flatnonzero(mu < 1.0)
    K = weak.shape[0]
    m = mu[weak]
    atom_start = np.concatenate(([0], weak + 1)).astype(np.int64)
    atom_end = np.concatenate((weak, [L - 1])).astype(np.int64)  # inclusive
    j = np.arange(K)
    if K:
        before = j[None, :] < j[:, None]
        left = np.where(before & (m[None, :] <= m[:, None]), j[None, :], -1).max(axis=1)
        right = np.where(~before & (j[None, :] != j[:, None]) & (m[None, :] < m[:, None]),
                         j[None, :], K).min(axis=1)
    else:
        left = right = np.zeros(0, dtype=np.int64)
    # atoms spanned by link-node k: left+1 … right; atom a spans a … a
    lo = np.concatenate((left + 1, np.arange(K + 1))).astype(np.int64)
    hi = np.concatenate((right, np.arange(K + 1))).astype(np.int64)
    # parent of a link: the deeper (larger μ, ties → right) of its two bounding links
    has_l, has_r = left >= 0, right < K
    m_ext = np.concatenate((m, [-1.0]))
    pick_right = has_r & (~has_l | (m_ext[np.minimum(right, K)] >= m_ext[left]))
    link_parent = np.where(pick_right, right, np.where(has_l, left, -1))
    # parent of atom a: the deeper of links a − 1 and a (ties → a, the left one is higher)
    a = np.arange(K + 1)
    lm = np.where(a >= 1, m_ext[a - 1], -1.0)
    rm = np.where(a < K, m_ext[np.minimum(a, K)], -1.0)
    atom_parent = np.where(rm >= lm, np.where(a < K, a, -1), a - 1)
    if K == 0:
        atom_parent = np.array([-1])
    parent = np.concatenate((link_parent, atom_parent)).astype(np.int64)
    strength = np.concatenate((m, np.ones(K + 1)))
    start = atom_start[lo]
    stop = atom_end[hi] + 1
    order = np.lexsort((-stop, start))  # pre-order of an interval tree
    inv = np.empty_like(order)
    inv[order] = np.arange(order.shape[0])
    par = parent[order]
    par = np.where(par >= 0, inv[np.maximum(par, 0)], -1).astype(np.int64)
    return start[order], stop[order], par, strength[order]


def _subtree_sums(s: FloatArray, values: FloatArray, parent: IntArray, depth: IntArray
                  ) -> FloatArray:
    """``v(p) = s_p x_p + (1 − s_p) Σ_children v`` bottom-up, one depth level at a time.

    ``values`` is ``(N, C)``: ``C`` recursions at once (eq. 11 and 19).
    """
    n = s.shape[0]
    out = np.empty_like(values)
    acc = np.zeros_like(values)
    by_depth = np.argsort(depth, kind="stable")
    bounds = np.searchsorted(depth[by_depth], np.arange(int(depth.max()) + 2))
    for d in range(int(depth.max()), -1, -1):  # per level of the tree, not per return
        idx = by_depth[bounds[d]:bounds[d + 1]]
        sd = s[idx, None]
        v = sd * values[idx] + (1.0 - sd) * acc[idx]
        out[idx] = v
        par = parent[idx]
        has = par >= 0
        for col in range(values.shape[1]):
            acc[:, col] += np.bincount(par[has], weights=v[has, col], minlength=n)
    return out


def fuzzy_segmentation(ranges: ArrayLike, angles: ArrayLike, resolution: float,
                       params: FuzzyParams, *, beams: ArrayLike | None = None,
                       scanner_index: int = 0, stamp_ns: int = 0,
                       hidden: ArrayLike | None = None) -> ScanSegmentation:
    """Fuzzy segmentation and people count of one scanner's dynamic returns.

    Parameters
    ----------
    ranges : (L,) array_like
        Finite ranges of the dynamic returns, in angular (beam) order.
    angles : (L,) array_like
        Their beam angles in the scanner frame.
    resolution : float
        ``φ_res`` of the scanner, ``> 0``.
    params : FuzzyParams
    beams : (L,) array_like of int, optional
        Beam indices (default ``0 … L − 1``).
    scanner_index, stamp_ns : int
        Carried into the result.
    hidden : (L, 2) array_like of bool, optional
        Per return, whether its neighbour before / after it is hidden
        (:func:`hidden_ends`); a node whose first return is hidden before it
        or whose last is hidden after it is partly seen
        (``FuzzyParams.partial_view``).  Default: nothing hidden.

    Returns
    -------
    ScanSegmentation
        Every split-tree node (except the zero-probability nodes inside
        strength-1 runs) with ``s``, ``w``, ``P_ped``, ``P(p_i)``, ``n(p)``,
        ``n_ped(p)``; ``count = n_ped(root)``; no returns → no nodes, count 0.

    Notes
    -----
    [R] eq. 6–20 (SPEC §3.2–§3.6).  With ``A(q) = Π_{k ∈ anc(q)} (1 − s_k)``,
    unrolling eq. 11 and 19 gives ``n_ped(p) = Σ_{q ∈ subtree(p)} s_q P_ped(q)
    A(q) / A(p)``, so ``P(p_i) = s_i P_ped(w_i) A(p_i)`` (eq. 20) and
    ``Σ_i P(p_i) = n_ped(root)``; the ratios are taken in the log domain so deep
    chains do not underflow.
    """
    r = np.asarray(ranges, dtype=np.float64).reshape(-1)
    a = np.asarray(angles, dtype=np.float64).reshape(-1)
    L = r.shape[0]
    b = (np.arange(L, dtype=np.int64) if beams is None
         else np.asarray(beams, dtype=np.int64).reshape(-1))
    if L == 0:
        return empty_segmentation("fuzzy", scanner_index, stamp_ns)
    mu = connectedness(r, a, resolution, params)
    start, stop, parent, s = split_tree(mu)
    width = node_widths(r, a, start, stop, resolution, params.beam_width)
    pp = pedestrian_probability(width, params.l_min, params.l_max, params.delta_l)
    link = np.flatnonzero(s < 1.0)
    log_a, depth = _ancestor_logs(mu, start, stop, s, link)
    p_cv = s * np.exp(log_a)
    prob = pp * p_cv
    n_seg, n_ped = _subtree_counts(start, stop, parent, s, pp, link, log_a, depth)
    p_count = None
    if hidden is not None and params.partial_view:
        h = np.asarray(hidden, dtype=bool).reshape(L, 2)
        seen = node_size_probability(width, node_mean_ranges(r, start, stop),
                                     h[start, 0] | h[stop - 1, 1], resolution, params)
        if not np.array_equal(seen, pp):
            p_count, prob, pp = read_only(prob), seen * p_cv, seen
    return ScanSegmentation(
        "fuzzy", scanner_index, int(stamp_ns), read_only(b.copy()), read_only(r.copy()),
        read_only(a.copy()), read_only(start), read_only(stop), read_only(s), read_only(width),
        read_only(pp), read_only(p_cv), read_only(prob), read_only(parent), read_only(n_seg),
        read_only(n_ped), float(n_ped[0]), p_count=p_count)


def _ancestors(start: IntArray, stop: IntArray, link: IntArray) -> BoolArray:
    """``anc[q, k]``: link node ``link[k]`` is a strict ancestor of node ``q``."""
    n = start.shape[0]
    out: BoolArray = ((start[link][None, :] <= start[:, None])
                      & (stop[:, None] <= stop[link][None, :])
                      & (np.arange(n)[:, None] != link[None, :]))
    return out


def _ancestor_logs(mu: FloatArray, start: IntArray, stop: IntArray, s: FloatArray,
                   link: IntArray) -> tuple[FloatArray, IntArray | None]:
    """``log A(q) = Σ log(1 − s_k)`` over each node's strict ancestor links, and (for many
    weak links) each node's depth in links."""
    n = s.shape[0]
    log_keep = np.log1p(-s[link])  # s < 1 on links, so finite
    if link.shape[0] <= 96:
        # few weak links (the usual scan): every (node, ancestor link) pair at once
        return cast(FloatArray, _ancestors(start, stop, link) @ log_keep), None
    # pre-order: the subtree of p is nodes p … p + size − 1, size = 2·(atoms in p) − 1
    weak_before = np.concatenate(([0], np.cumsum(mu < 1.0)))
    size = 2 * (weak_before[stop - 1] - weak_before[start]) + 1
    # Σ over strict ancestors of log(1 − s), and the depth, by difference arrays
    ends = np.concatenate((link + 1, link + size[link]))
    log_a = cast(FloatArray, np.cumsum(np.bincount(ends, np.concatenate((log_keep, -log_keep)),
                                                   minlength=n + 1))[:n])
    depth = np.cumsum(np.bincount(ends, np.repeat([1.0, -1.0], link.shape[0]),
                                  minlength=n + 1))[:n].round().astype(np.int64)
    return log_a, depth


def _subtree_counts(start: IntArray, stop: IntArray, parent: IntArray, s: FloatArray,
                    pp: FloatArray, link: IntArray, log_a: FloatArray,
                    depth: IntArray | None) -> tuple[FloatArray, FloatArray]:
    """``n(p)`` and ``n_ped(p)`` of every node (eq. 11 and 19, unrolled)."""
    n = s.shape[0]
    if depth is not None and int(depth.max()) <= 64:
        sums = _subtree_sums(s, np.stack((np.ones(n), pp), axis=1), parent, depth)
        return sums[:, 0], sums[:, 1]
    anc = _ancestors(start, stop, link)
    # descendants q of link-node p weigh A(q)/A(p), taken in logs (deep chains)
    rel = np.exp(np.where(anc, log_a[:, None] - log_a[link][None, :], -np.inf))
    n_seg, n_ped = np.ones(n), pp.copy()
    n_seg[link] = s[link] + rel.T @ s
    n_ped[link] = s[link] * pp[link] + rel.T @ (s * pp)
    return n_seg, n_ped


def scan_returns(scan: Scan, mask: ArrayLike | None = None
                 ) -> tuple[IntArray, FloatArray, FloatArray]:
    """The returns of a scan to segment: beams, ranges, scanner-frame angles.

    Parameters
    ----------
    scan : Scan
    mask : (n_beams,) array_like of bool, optional
        Foreground (dynamic) beams; default all.  Non-finite ranges are always
        dropped.

    Returns
    -------
    beams : (L,) ndarray of int64
    ranges, angles : (L,) ndarray
        In beam order, sorted by angle when ``angle_increment < 0``.
    """
    keep = np.isfinite(scan.ranges)
    if mask is not None:
        keep &= np.asarray(mask, dtype=bool).reshape(-1)
    beams = np.flatnonzero(keep).astype(np.int64)
    if scan.scanner.angle_increment < 0:
        beams = beams[::-1].copy()
    return beams, scan.ranges[beams], scan.scanner.angles[beams]


def segment_scan(scan: Scan, params: FuzzyParams, mask: ArrayLike | None = None,
                 scanner_index: int = 0) -> ScanSegmentation:
    """Fuzzy-segment the (dynamic) returns of one scan.

    Parameters
    ----------
    scan : Scan
    params : FuzzyParams
    mask : (n_beams,) array_like of bool, optional
        The background's foreground mask; default every finite return.
    scanner_index : int

    Returns
    -------
    ScanSegmentation
        See :func:`fuzzy_segmentation`.
    """
    beams, r, a = scan_returns(scan, mask)
    hidden = (hidden_ends(scan.ranges, beams, r, 1 if scan.scanner.angle_increment > 0 else -1,
                          params.occlusion_margin) if params.partial_view else None)
    seg = fuzzy_segmentation(r, a, scan.scanner.resolution, params, beams=beams,
                             scanner_index=scanner_index, stamp_ns=scan.stamp_ns, hidden=hidden)
    return dataclasses.replace(seg, scan_ranges=scan.ranges, _world={})
