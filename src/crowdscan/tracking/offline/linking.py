"""Which piece continues which: link costs from the motion model, one global assignment.

A *link* ``i → j`` says that piece ``j`` continues the person of piece ``i``.
Its score is a log-likelihood ratio: the end of ``i`` (its filtered
Gaussian, the last the causal filter knew) predicted across the gap with the
constant-velocity model (:func:`crowdscan.tracking.kalman.predict`: the
covariance grows with the gap, ``q dt³/3`` in position) against the start
of ``j`` (its smoothed Gaussian), in position and velocity, versus ``j``
being a person nobody saw before:

    LLR(i → j) = ln N(x_j; A x_i, A P_i Aᵀ + Q(dt) + P_j)
                 − ln[new_density · N(v_j; 0, speed_sigma² I)] − gap_cost · dt

*Natural* links join a tracklet's end to a later tracklet's start (``0 <
dt ≤ max_gap``, the start's frame after the end's, the same clock epoch,
squared Mahalanobis distance ≤ ``gate``).  *Contact* links join the pieces
of two tracklets cut at a contact (:mod:`.contacts`): each piece before the
cut to each piece after it, scored from the states on either side of the
contact; the causal continuation gets ``keep_bonus`` and is never worse
than leaving the piece unlinked.  A piece before a cut or after one is
linked to anything but its causal continuation only where that continuation
fails the test every link must pass (``gate``, a positive LLR): the causal
tracker went on through the cut with every measurement up to it, so a relink
needs evidence it did not have — the smoothed motion after the cut
disagreeing with it.  Beside a partner (two people walking or standing side
by side, a second track on one of them that ends) the motion model alone
cannot tell the two apart, and relinking there mostly exchanged them.  Two
pieces that overlap in time are never linked: a person is in one place at a
time.

Every end takes at most one start and every start at most one end, and the
links taken maximise the summed LLR (a link is only worth taking when its
LLR is positive).  With each piece kept and at most one predecessor and one
successor, this min-cost flow over the pieces (Zhang, Li & Nevatia, CVPR
2008) is a bipartite assignment of ends to starts with the option of none:
the ends × starts matrix, padded with a "none" column per end and a "none"
row per start (and the transposed links between the paddings, so that a
full matching always exists), solved by
:func:`scipy.sparse.csgraph.min_weight_full_bipartite_matching` (LAPJVsp,
Jonker & Volgenant 1987: shortest augmenting paths on the sparse graph; at
worst ``O(V E)`` for ``V`` pieces and ``E`` candidate links, here close to
linear: an end has a handful of candidates within ``max_gap``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_array
from scipy.sparse.csgraph import min_weight_full_bipartite_matching

from crowdscan.tracking import kalman
from crowdscan.tracking.offline.params import OfflineParams
from crowdscan.types import FloatArray, IntArray

_LOG_2PI = math.log(2.0 * math.pi)


@dataclass(frozen=True, eq=False)
class States:
    """One Gaussian per piece end (or start) taking part in linking.

    Parameters
    ----------
    piece : (K,) ndarray of int
    time : (K,) ndarray
        Seconds on the tracker's clock.
    frame : (K,) ndarray of int
    epoch : (K,) ndarray of int
    mean : (K, 4) ndarray
    cov : (K, 4, 4) ndarray
    """

    piece: IntArray
    time: FloatArray
    frame: IntArray
    epoch: IntArray
    mean: FloatArray
    cov: FloatArray

    def __len__(self) -> int:
        return int(self.piece.size)


@dataclass(frozen=True, eq=False)
class Candidates:
    """Candidate links ``src → dst`` (piece indices) and their costs (−LLR)."""

    src: IntArray
    dst: IntArray
    cost: FloatArray

    @staticmethod
    def concat(parts: list[Candidates]) -> Candidates:
        """All candidates of several families (a pair listed twice keeps its lowest cost)."""
        src = np.concatenate([p.src for p in parts]) if parts else np.zeros(0, np.int64)
        dst = np.concatenate([p.dst for p in parts]) if parts else np.zeros(0, np.int64)
        cost = np.concatenate([p.cost for p in parts]) if parts else np.zeros(0)
        order = np.lexsort((cost, dst, src))
        src, dst, cost = src[order], dst[order], cost[order]
        first = np.ones(src.size, bool)
        first[1:] = (src[1:] != src[:-1]) | (dst[1:] != dst[:-1])
        return Candidates(src[first], dst[first], cost[first])


def log_ratio(end: States, start: States, i: IntArray, j: IntArray, q: float,
              params: OfflineParams) -> tuple[FloatArray, FloatArray]:
    """LLR of the links ``end[i] → start[j]`` and their squared Mahalanobis distance."""
    dt = np.maximum(start.time[j] - end.time[i], 0.0)
    pm, pP = kalman.predict(end.mean[i], end.cov[i], dt, q)
    S = pP + start.cov[j]
    nu = start.mean[j] - pm
    d2 = np.einsum("ki,ki->k", nu, np.linalg.solve(S, nu[..., None])[..., 0])
    log_n = -0.5 * (d2 + np.linalg.slogdet(S)[1]) - 2.0 * _LOG_2PI
    v2 = np.einsum("ki,ki->k", start.mean[j, 2:4], start.mean[j, 2:4])
    sv2 = params.speed_sigma**2
    log_new = math.log(params.new_density) - _LOG_2PI - math.log(sv2) - 0.5 * v2 / sv2
    llr: FloatArray = log_n - log_new - params.gap_cost * dt
    return llr, d2


@dataclass(frozen=True, eq=False)
class Spans:
    """When each piece begins and ends (its first and last rows), for the candidates' window."""

    first_frame: IntArray
    last_frame: IntArray
    first_time: FloatArray
    last_time: FloatArray


def _pairs(spans: Spans, max_gap: float) -> tuple[IntArray, IntArray]:
    """Every (end piece, start piece) with the start later than the end, by at most ``max_gap``.

    Later in time, not only in frames: two frames of one stamp are one instant,
    and a person is not two tracklets at once.
    """
    order = np.argsort(spans.first_time, kind="stable")
    st = spans.first_time[order]
    lo = np.searchsorted(st, spans.last_time, side="right")
    hi = np.searchsorted(st, spans.last_time + max_gap, side="right")
    n = np.maximum(hi - lo, 0)
    i = np.repeat(np.arange(spans.last_time.size), n)
    offset = np.arange(i.size) - np.repeat(np.cumsum(n) - n, n)
    j = order[np.repeat(lo, n) + offset]
    ok = spans.first_frame[j] > spans.last_frame[i]
    return i[ok], j[ok]


def links(end: States, start: States, spans: Spans, continuation: IntArray, q: float,
          params: OfflineParams) -> Candidates:
    """Every candidate link between pieces (see the module docstring).

    Parameters
    ----------
    end, start : States
        Each piece's end and start link state, indexed by piece.
    spans : Spans
        Each piece's first and last frame and time.
    continuation : (K,) ndarray of int
        Pieces ``p`` whose causal track goes on in ``p + 1`` (cut at a contact).
    q : float
        The motion model's acceleration spectral density, m² s⁻³ (the filter's).
    params : OfflineParams
    """
    i, j = _pairs(spans, params.max_gap)
    same_epoch = end.epoch[i] == start.epoch[j]
    keep = np.zeros(end.piece.size, bool)
    keep[continuation] = True
    not_own = ~(keep[i] & (j == i + 1))
    # the continuations, whatever their stamps (two frames of one stamp at a cut)
    i = np.concatenate([i[same_epoch & not_own], continuation])
    j = np.concatenate([j[same_epoch & not_own], continuation + 1])
    own = np.arange(i.size) >= i.size - continuation.size
    llr, d2 = log_ratio(end, start, i, j, q, params)
    cost = np.where(own, np.minimum(-llr, 0.0) - params.keep_bonus, -llr)
    plausible = (d2 <= params.gate) & (llr > 0)
    # the causal tracker went on through the cut with every measurement up to it: the
    # pieces either side are relinked elsewhere only where the smoothed motion after
    # the cut rejects that continuation (beside a partner the motion model alone
    # cannot tell two people apart, and a relink would only exchange them)
    kept = continuation[plausible[own]]
    before, after = np.zeros((2, end.piece.size), bool)
    before[kept] = True
    after[kept + 1] = True
    take = own | (plausible & ~before[i] & ~after[j])
    return Candidates(end.piece[i[take]], start.piece[j[take]], cost[take])


def assign(n_pieces: int, links: Candidates) -> IntArray:
    """The global assignment (see the module docstring): each piece's successor or −1."""
    succ = np.full(n_pieces, -1, np.int64)
    if not links.src.size:
        return succ
    ends, e = np.unique(links.src, return_inverse=True)
    starts, s = np.unique(links.dst, return_inverse=True)
    ne, ns = ends.size, starts.size
    # a full matching has ne + ns edges whatever is chosen: adding one constant to
    # every weight keeps the optimum and makes the weights non-zero, as the solver needs
    shift = 1.0 - min(float(links.cost.min()), 0.0)
    rows = np.concatenate([e, np.arange(ne), ne + np.arange(ns), ne + s])
    cols = np.concatenate([s, ns + np.arange(ne), np.arange(ns), ns + e])
    weights = np.concatenate([links.cost + shift, np.full(ne + ns + s.size, shift)])
    graph = csr_array((weights, (rows, cols)), shape=(ne + ns, ns + ne))
    r, c = min_weight_full_bipartite_matching(graph)
    linked = (r < ne) & (c < ns)
    succ[ends[r[linked]]] = starts[c[linked]]
    return succ
