"""A group's particles: the set, its distinct particles, prediction, relabelling, resampling.

Each particle holds a Kalman mean and covariance *per target*, stacked as
``mean (P, T, 4)`` and ``cov (P, T, 4, 4)`` so that every operation is one
array operation over particles × targets.  Resampling copies particles: a
set of 100 holds a few distinct ones, and every computation is done once per
distinct particle (a *row*) and laid out over the particles only at the end
(exact: Kalman predictions and updates are computed row by row).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from crowdscan.tracking import kalman
from crowdscan.tracking.association import sorted_classes
from crowdscan.types import NS_PER_S, FloatArray, IntArray


@dataclass(frozen=True, eq=False)
class ParticleSet:
    """The RBMC-DAF belief of one group: a weighted mixture of joint Gaussians.

    Parameters
    ----------
    mean : (P, T, 4) ndarray
        Per particle, per target Kalman mean.
    cov : (P, T, 4, 4) ndarray
        Per particle, per target Kalman covariance.
    log_weight : (P,) ndarray
        Normalised log weights (``logsumexp = 0``).
    stamp_ns : int
        Time the Gaussians refer to.
    anchor : (P, T, 2) ndarray, optional
        Per particle, per target, the last foot that particle gave the target:
        the start of its coherency line ([C] eq. 16), which differs between
        hypotheses.
    distinct : (first (U,), inverse (P,)) int ndarrays, optional
        Particles that are copies: particle ``p``'s ``mean`` and ``cov`` are
        bit for bit those of particle ``first[inverse[p]]`` (anchors aside).
        ``None`` when not known (:func:`distinct_particles` finds it).
    """

    mean: FloatArray
    cov: FloatArray
    log_weight: FloatArray
    stamp_ns: int
    anchor: FloatArray | None = None
    distinct: tuple[IntArray, IntArray] | None = None

    @property
    def n_particles(self) -> int:
        """P."""
        return int(self.mean.shape[0])

    @property
    def n_targets(self) -> int:
        """T."""
        return int(self.mean.shape[1])

    @property
    def weights(self) -> FloatArray:
        """(P,) normalised weights."""
        w: FloatArray = np.exp(self.log_weight)
        return w


class Rows(NamedTuple):
    """A set's distinct particles: particle ``p`` is row ``inverse[p]``."""

    first: IntArray             # (U,) one particle of each row
    inverse: IntArray           # (P,) each particle's row
    mean: FloatArray            # (U, T, 4)
    cov: FloatArray             # (U, T, 4, 4)


def as_shape(a: ArrayLike, shape: tuple[int, ...]) -> FloatArray:
    """``a`` as float64 broadcast to ``shape`` (itself when it already has it: no view)."""
    arr = np.asarray(a, dtype=np.float64)
    if arr.shape == shape:
        return arr
    out: FloatArray = np.broadcast_to(arr, shape)
    return out


def init_particles(mean: ArrayLike, cov: ArrayLike, n_particles: int, stamp_ns: int,
                   anchor: ArrayLike | None = None) -> ParticleSet:
    """All particles equal to the members' Gaussians, equal weights.

    Parameters
    ----------
    mean : (T, 4) ndarray
    cov : (T, 4, 4) ndarray
    n_particles : int
    stamp_ns : int
    anchor : (T, 2) ndarray, optional
        Each target's last foot (the tracker's).

    Returns
    -------
    ParticleSet
        ``mean (P, T, 4)``, ``cov (P, T, 4, 4)``, ``log_weight = −ln P``.

    Notes
    -----
    [C] eq. 17: the posterior as a mixture; here one component repeated, the
    Gaussians the tracker holds.
    """
    m = np.asarray(mean, dtype=np.float64)
    P = np.asarray(cov, dtype=np.float64)
    a = None
    if anchor is not None:
        an = np.asarray(anchor, dtype=np.float64).reshape(m.shape[0], 2)
        a = np.broadcast_to(an, (n_particles, *an.shape)).copy()
    return ParticleSet(np.broadcast_to(m, (n_particles, *m.shape)).copy(),
                       np.broadcast_to(P, (n_particles, *P.shape)).copy(),
                       np.full(n_particles, -np.log(n_particles)), int(stamp_ns), a,
                       (np.zeros(1, dtype=np.int64), np.zeros(n_particles, dtype=np.int64)))


_HASH: dict[int, np.ndarray] = {}


def _hash_multipliers(width: int) -> np.ndarray:
    """(width,) random odd uint64 multipliers of the particle hash, memoised.

    From a fixed seed: no rng of the caller's is drawn, so the particles'
    random stream is untouched.
    """
    out = _HASH.get(width)
    if out is None:
        out = np.random.default_rng(20261213).integers(1, 2**63, size=width,
                                                       dtype=np.uint64) | np.uint64(1)
        out.setflags(write=False)
        _HASH[width] = out
    return out


def distinct_particles(mean: FloatArray, cov: FloatArray) -> tuple[IntArray, IntArray]:
    """The distinct particles of a set, bit for bit.

    Parameters
    ----------
    mean : (P, T, 4) ndarray
    cov : (P, T, 4, 4) ndarray

    Returns
    -------
    first : (U,) int ndarray
        One particle of each distinct ``(mean, cov)``.
    inverse : (P,) int ndarray
        The distinct particle of each (``first[inverse[p]]`` is a copy of ``p``).

    Notes
    -----
    Particles are hashed (their bits against fixed random multipliers) and
    every particle is then checked bit for bit against its representative;
    on a hash collision every particle counts as distinct (only the
    shortcut is lost).
    """
    n = mean.shape[0]
    bits = np.concatenate([mean.reshape(n, -1), cov.reshape(n, -1)], axis=1).view(np.uint64)
    h = bits @ _hash_multipliers(bits.shape[1])       # wraps modulo 2⁶⁴: a hash
    first, inverse = sorted_classes(h)
    if not (bits[first[inverse]] == bits).all():
        every: IntArray = np.arange(n)
        return every, every
    return first, inverse


def classes(label: IntArray, n_labels: int) -> tuple[IntArray, IntArray]:
    """``(first, inverse)`` of particles labelled ``label (P,)`` in ``[0, n_labels)``.

    Particles with one label are copies (the caller knows why); ``first``
    holds one particle per label present, ``inverse`` each particle's entry,
    the labels present in ascending order.  Labels from a small range: a
    table instead of a sort; from a range much larger than the particles
    (the (parent, hypothesis) codes of a group of 4 with 5 measurements span
    6⁴ per parent), the sort — the table's cumsum over the range was the cost.
    """
    if n_labels > 16 * label.size:
        _, first_u, inverse_u = np.unique(label, return_index=True, return_inverse=True)
        return first_u, inverse_u.reshape(-1)
    # (int flags and the method's cumsum: the bool array's cumsum and the max
    # were half the cost)
    rank = np.zeros(n_labels, dtype=np.int64)
    rank[label] = 1
    rank = rank.cumsum()
    rank -= 1
    inverse: IntArray = rank.take(label)
    # any particle of a label represents it (they are copies)
    first: IntArray = np.empty(int(rank[-1]) + 1, dtype=np.int64)
    first[inverse] = np.arange(label.size)
    return first, inverse


def distinct_of(ps: ParticleSet) -> tuple[IntArray, IntArray]:
    """``ps.distinct``, found when the set does not carry it."""
    return ps.distinct if ps.distinct is not None else distinct_particles(ps.mean, ps.cov)


def predict_particles(ps: ParticleSet, stamp_ns: int, q: float) -> ParticleSet:
    """Predict every particle's Gaussians to ``stamp_ns``.

    Notes
    -----
    [C] eq. 19–20; the weights do not change.  A time that goes backwards is
    treated as ``dt = 0`` (the tracker decides what a jump means).  Each
    distinct particle is predicted once (exact), and the predicted set
    carries the same structure.
    """
    if int(stamp_ns) <= ps.stamp_ns:
        return ParticleSet(ps.mean, ps.cov, ps.log_weight, int(stamp_ns), ps.anchor,
                           ps.distinct)
    first, inverse, m, P = predicted_rows(ps, stamp_ns, q)
    return ParticleSet(m.take(inverse, axis=0), P.take(inverse, axis=0), ps.log_weight,
                       int(stamp_ns), ps.anchor, (first, inverse))


def predicted_rows(ps: ParticleSet, stamp_ns: int, q: float) -> Rows:
    """The distinct particles of ``ps`` predicted to ``stamp_ns`` ([C] eq. 19–20), as rows."""
    first, inverse = distinct_of(ps)
    # (take: the same rows as fancy indexing, at a fraction of its cost)
    m, P = ps.mean.take(first, axis=0), ps.cov.take(first, axis=0)
    dt = max(0.0, (int(stamp_ns) - ps.stamp_ns) / NS_PER_S)
    if dt != 0.0:
        m, P = kalman.predict(m, P, dt, q)
    return Rows(first, inverse, m, P)


_PERMS: dict[int, IntArray] = {}


def permutations(n: int) -> IntArray:
    """All permutations of ``range(n)`` as a read-only (n!, n) array, memoised.

    Row 0 is the identity (itertools lists it first).
    """
    out = _PERMS.get(n)
    if out is None:
        out = np.array(list(itertools.permutations(range(n))), dtype=np.int64)
        out.setflags(write=False)
        _PERMS[n] = out
    return out


def relabelling(mean: FloatArray, reference: FloatArray) -> IntArray:
    """Per particle, the relabelling of its targets closest to ``reference``.

    Parameters
    ----------
    mean : (P, T, 4) ndarray
        The particles' means.
    reference : (T, 4) ndarray
        A reference joint state (the tracker's prediction).

    Returns
    -------
    (P,) int ndarray
        Each particle's row of :func:`permutations` ``(T)`` (0: the identity;
        row ``k``'s entry ``t`` is which of the particle's targets plays
        target ``t``): the one minimising the squared distances to the
        reference now and one second ahead.  Always 0 for groups of fewer
        than 2 or more than 4 targets.
    """
    Pn, T = mean.shape[0], mean.shape[1]
    if T < 2 or T > 4:
        return np.zeros(Pn, dtype=np.int64)
    perms = permutations(T)                                                   # (K, T)
    # compare where each would be a second from now, so that two people at
    # one spot (a crossing) are told apart by their velocities
    ahead = mean[:, :, 0:2] + mean[:, :, 2:4]
    ref = reference[:, 0:2] + reference[:, 2:4]
    pos = np.concatenate([mean[:, :, 0:2], ahead], axis=2).take(perms, axis=1)  # (P, K, T, 4)
    cost = np.add.reduce((pos - np.concatenate([reference[:, 0:2], ref], axis=1)[None, None])
                         ** 2, axis=(2, 3))                                     # (P, K)
    # (ties: the first, the identity)
    best: IntArray = cost.argmin(axis=1)
    return best


def effective_sample_size(log_weight: FloatArray) -> float:
    """ESS ``1 / Σ w²`` of normalised log weights."""
    # (array methods: the same reductions without the np.max / np.sum wrappers)
    w = np.exp(log_weight - log_weight.max())
    w /= w.sum()
    return float(1.0 / (w * w).sum())


def systematic_resample(weights: FloatArray, rng: np.random.Generator) -> IntArray:
    """Systematic ("roulette wheel" with one spin) resampling.

    Parameters
    ----------
    weights : (P,) ndarray
        Normalised weights.
    rng : numpy.random.Generator

    Returns
    -------
    (P,) int ndarray
        Indices of the particles drawn; each particle ``p`` appears
        ``⌊P w_p⌋`` or ``⌈P w_p⌉`` times.
    """
    P = weights.shape[0]
    positions = (rng.random() + np.arange(P)) / P
    cdf = np.cumsum(weights)
    cdf[-1] = 1.0
    idx: IntArray = np.searchsorted(cdf, positions, side="right").astype(np.int64)
    return idx
