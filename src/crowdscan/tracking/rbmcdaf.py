"""Rao-Blackwellised Monte Carlo data association for groups of any size.

[C] §6.3 (SPEC.md §5.4): for targets that interact (a component of the
correlation graph, :mod:`crowdscan.tracking.graph`) a set of particles is kept;
each particle holds a Kalman mean and covariance *per target*, stacked as
``mean (P, T, 4)`` and ``cov (P, T, 4, 4)`` so that every operation is one
array operation over particles × targets.  Resampling copies particles, so a
step computes on the set's distinct particles (a few of 100) and lays out
only the kept set over all of them; the Kalman updates are one table of every
(distinct particle, target, measurement) pair.  Per step with measurements:

1. predict every particle's Gaussians analytically ([C] eq. 19–20);
2. sample the association *sequentially*, target by target (in a random
   order each particle draws afresh each step), each target choosing among its gated
   measurements not yet taken in this particle, or none, with probability ∝
   the Rao-Blackwellised predictive likelihood ([C] eq. 23)::

       π(t → m) ∝ P_D · N(z_m; H x⁻, H P⁻ Hᵀ + R) · Z_coherency(t, m) / λ
       π(t → ∅) ∝ 1 − P_D

   (``λ`` the clutter density: a measurement explained by a target instead of
   clutter trades a factor ``λ`` for the target's likelihood) — so every
   sampled hypothesis is valid, no measurement goes to two targets.  Each
   particle draws ``Z_coherency`` from the last foot *it* gave the target
   (hypotheses differ most there); the other factors of the pair score are
   the independent path's, so that fresh particles weigh a pair exactly as
   the independent filter does;
3. weight each particle by the normaliser of its sequential proposal (the
   predictive probability of the measurements under the particle, which is the
   optimal proposal's incremental weight), normalise;
4. Kalman-update each particle's targets with their sampled measurements;
5. resample (systematic "roulette wheel") when the effective sample size
   drops below ``resample_threshold · P``.

The estimate per target is the particle-weighted mean, with the covariance
moment-matched over the mixture (:func:`collapse`).  The association reported
to the tracker (its evidence for confirming and keeping tracks) is the most
probable valid assignment under the marginals estimated by the reweighted
samples (:func:`map_assignment`) — not one particle's draw.

Practical heuristics ([C] §6.3.2 has its own two, gating and sequential
sampling): a group without particles whose gated pairs are one-to-one is
handled like the independent filter until its first real ambiguity
(``skip_unambiguous``); the measurements the independent assignment gives to
people outside any group are withheld from the groups; a group whose members'
Gaussians the tracker changed itself (a standing person's keep-alive update)
is rebuilt from them.

What is reported (``RBMCDAFParams.report``, ``override_mass``, ``estimate``,
``relabel``): the particles' joint mode, when it holds ≥ 70 % of the weight,
overrules the independent MAP assignment of the group; otherwise the group
takes the independent decision.  The tracker's Gaussian is the Kalman update
of its prediction with the reported association, not the mixture's moments,
and each particle's targets are relabelled to the tracker's prediction before
sampling.  Why: two people walking side by side are exchangeable — the
posterior honestly spreads over both labellings, and its weighted mean sits
between the two people (coalescence), which is where the extra ID switches
came from (measured in ``docs/results.md``).

Bounded cost: components are capped at ``GraphParams.max_group`` targets by
the graph (split by their weakest links), and a group of ``T`` targets gets
``min(n_particles, max(min_particles, max_work // T))`` particles, so the work
per group step is ``O(max_work · M)`` whatever the group size.  A group whose
members have no gated measurement in a step costs nothing: its particles are
left at their last stamp and predicted only when a measurement arrives (the
constant-velocity prediction over ``dt₁ + dt₂`` equals two predictions), while
the tracker's own prediction of the collapsed Gaussian stays exact (the moments
of a Gaussian mixture predict linearly).

Groups that merge or split keep their tracks and ids: :class:`JointAssociation`
keys particle sets by the member ids; when a component's membership changes,
the old sets are collapsed (each target takes its particle-weighted,
moment-matched Gaussian, which the tracker holds) and the new component's
particles are rebuilt from its members' Gaussians.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import linear_sum_assignment

from crowdscan.params import check
from crowdscan.tracking import kalman
from crowdscan.tracking.association import (
    AssociationProblem,
    AssociationResult,
    assign_max_ratio,
    gate,
    result_from_assignment,
    sorted_classes,
)
from crowdscan.tracking.graph import GraphParams, partition
from crowdscan.tracking.likelihood import log_coherency as lc_of
from crowdscan.types import NS_PER_S, BoolArray, FloatArray, IntArray

LogCoherency = Callable[[FloatArray, FloatArray], FloatArray]
"""``log_coherency(start (K, 2), end (K, 2)) -> (K,)``: ``ln Z_coherency`` of each line."""


@dataclass(frozen=True)
class RBMCDAFParams:
    """Parameters of RBMC-DAF ([C] §6.3).

    Attributes
    ----------
    n_particles : int
        Particles per group (default 100, as [C]).
    min_particles : int
        Fewest particles a large group is cut down to by ``max_work``
        (default 16).
    max_work : int
        Cap on particles × targets per group (default 1600: 100 particles up
        to 16 targets' worth); bounds the cost of big groups.
    gate_chi2 : float
        Gate on the squared Mahalanobis distance (χ², 2 dof; default 11.8,
        ≈ 3 σ, 99.7 %).
    p_detect : float
        Probability that a target yields a measurement in a step, when the
        caller does not give one per target (default 0.9); in ``(0, 1)``.
    resample_threshold : float
        Resample when ESS < ``resample_threshold · P`` (default 0.5).
    randomise_order : bool
        Draw the order of the sequential sampling afresh each step (default
        True) so that no target is always first to choose; False: targets
        choose in the group's order.
    skip_unambiguous : bool
        A group without particles yet whose gated pairs are one-to-one (no
        measurement in two members' gates, no member with two) is no joint
        problem this step: each member takes its measurement if the
        posterior odds say so, as the independent filter would, and the
        particles are built at the first real ambiguity (default True; saves
        most of the cost in a crowd and the sampling noise of trivial steps).
    align_estimate : bool
        Before averaging, relabel each particle's targets to best match the
        highest-weight particle (groups of ≤ 4; :func:`align_to`).  The
        particles keep their hypotheses, swaps included; only the reported
        estimate follows the most probable labelling.  Without it, two people
        whose particles disagree about who is who are both reported at the
        average of the two — they coalesce and the tracker merges or swaps
        them (the JPDA coalescence problem).  Default False: aligning to
        one particle made the estimate as noisy as that particle, and on
        ``hall`` and seeded crossings it doubled the ID switches.
    estimate : {"mean", "map_consistent", "map_kalman"}
        ``mean``: the particle-weighted mean and moment-matched covariance of
        all particles.  ``map_consistent``: per target, only the particles
        whose association this step agrees with the reported one.
        ``map_kalman`` (default): the tracker's Gaussian is the Kalman update
        of its own prediction with the reported association — the particles
        decide who took which foot, the mixture's spread never reaches the
        reported position.  Two people walking side by side are exchangeable:
        an honest posterior spreads over both labellings, and its mean (or
        any one-step subset of it) sits between them — the coalescence that
        made the ID switches (``corridor`` seeds 1–3: mean 235 switches
        with ``map_consistent``, 204 with this and ``override_mass`` 0.97).
    particle_coherency : bool
        Each particle draws the coherency line of a target from the last foot
        *that particle* gave the target, not the tracker's (default True):
        two hypotheses about who stepped where differ most in it.
    align_reference : {"best", "prior"}
        What ``align_estimate`` aligns to: the highest-weight particle
        (default) or the tracker's predicted Gaussians (keeps the reported
        labels continuous; measured on ``corridor``: 222 ID switches against
        231 unaligned and 288 aligned to the best particle).
    inherit : bool
        When a group's membership changes, build its particles from the
        members' old particle sets (resampled, columns taken over) instead of
        from their collapsed Gaussians (default False: no measurable gain on
        ``corridor``, 228 against 231 ID switches).
    order : {"particle", "random", "strongest"}
        Sequence of the sequential sampling (with ``randomise_order``):
        ``particle`` (default), each particle draws its own random order;
        ``random``, one random order per step for all particles;
        ``strongest``, per particle the target with the strongest claim
        first.  With one order for all, when two targets gate one
        measurement the first in the order takes it in nearly every particle
        (its proposal ignores the second's claim): every particle then holds
        the same hypothesis, the weights cannot correct it, and the mode
        holds "100 %" for what may be the less likely owner.  ``particle``
        removes that (default; synthetic side-by-side pairs 0.6 m apart, 100
        seeds: 112 overrides, 83 of them against the owner, with ``random``;
        22 and 13 with ``particle``; docs/results.md has the rest).
    report : {"exact", "mode", "marginal"}
        The association reported to the tracker.  ``exact`` (default): the
        joint hypothesis of most posterior mass under the particles' mixture,
        summed exactly over every valid hypothesis of each distinct particle
        (:func:`_exact_mode`; the sampled ``mode`` beyond ``_EXACT_WORK``
        row × hypothesis terms).  ``mode``: the joint hypothesis with the most
        weight among the particles' sampled draws — the estimate of the same
        mass, with the sampling noise of 100 draws (that noise decided
        overrides).  ``marginal``: the most probable valid assignment under
        the estimated per-target marginals (:func:`map_assignment`; they can
        combine into an assignment no particle holds).
    relabel : bool
        Before sampling, relabel each particle's targets to best match the
        tracker's predicted Gaussians (:func:`align_to`, groups of ≤ 4), so
        the particles cannot drift into a 50/50 mix of two people's
        labellings (default True; synthetic side-by-side pairs, 20 seeds:
        label flips 134 → 79).
    override_mass : float
        The particles' joint mode overrules the independent path's
        assignment of the group only when it holds at least this much of the
        particle weight; below it the group takes the independent decision
        and its Kalman update exactly (default 0.7).  One step's near coin
        toss is the independent MAP's to make (its choice reinforces itself
        and keeps two parallel walkers apart); evidence gathered over steps
        (a crossing's velocities, per-particle coherency) is the particles'.
        0 = always the mode.  It trades crossings against parallel walkers
        (synthetic, exact report, per-particle order; crossings of 200 seeds
        swapped / side-by-side pairs 0.6 m apart, label flips over 100 seeds):
        0.6 → 18 / 36, 0.7 → 27 / 27, 0.8 → 39 / 25, 0.9 → 46 / 23;
        independent 49 / 22.
    prune : float
        After the report, particles whose sampled association disagrees with
        it keep this fraction of their weight (default 1 = off).  Measured:
        side-by-side flips 48 → 38 with 0.1, but crossings 6 → 10 swapped.
    """

    n_particles: int = 100
    min_particles: int = 16
    max_work: int = 1600
    gate_chi2: float = 11.8
    p_detect: float = 0.9
    resample_threshold: float = 0.5
    randomise_order: bool = True
    skip_unambiguous: bool = True
    align_estimate: bool = False
    estimate: Literal["mean", "map_consistent", "map_kalman"] = "map_kalman"
    particle_coherency: bool = True
    align_reference: Literal["best", "prior"] = "best"
    inherit: bool = False
    order: Literal["random", "particle", "strongest"] = "particle"
    report: Literal["marginal", "mode", "exact"] = "exact"
    relabel: bool = True
    override_mass: float = 0.7
    prune: float = 1.0

    def __post_init__(self) -> None:
        check(self.n_particles >= 1, f"n_particles = {self.n_particles} must be >= 1")
        check(self.min_particles >= 1, f"min_particles = {self.min_particles} must be >= 1")
        check(self.max_work >= 1, f"max_work = {self.max_work} must be >= 1")
        check(self.gate_chi2 > 0.0, f"gate_chi2 = {self.gate_chi2} must be > 0")
        check(0.0 < self.p_detect < 1.0, f"p_detect = {self.p_detect} must be in (0, 1)")
        check(self.estimate in ("mean", "map_consistent", "map_kalman"),
              f"estimate = {self.estimate!r}: expected mean, map_consistent or map_kalman")
        check(self.align_reference in ("best", "prior"),
              f"align_reference = {self.align_reference!r}: expected best or prior")
        check(self.order in ("random", "particle", "strongest"),
              f"order = {self.order!r}: expected random, particle or strongest")
        check(self.report in ("marginal", "mode", "exact"),
              f"report = {self.report!r}: expected marginal, mode or exact")
        check(0.0 < self.prune <= 1.0, f"prune = {self.prune} must be in (0, 1]")
        check(0.0 <= self.override_mass <= 1.0,
              f"override_mass = {self.override_mass} must be in [0, 1]")
        check(0.0 <= self.resample_threshold <= 1.0,
              f"resample_threshold = {self.resample_threshold} must be in [0, 1]")

    def particles_for(self, n_targets: int) -> int:
        """Particles for a group of ``n_targets``: ``n_particles`` capped by ``max_work``."""
        cap = max(self.min_particles, self.max_work // max(n_targets, 1))
        return max(1, min(self.n_particles, cap))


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
        ``None`` when not known (:func:`_distinct_particles` finds it).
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


def _as_shape(a: ArrayLike, shape: tuple[int, ...]) -> FloatArray:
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
    [C] eq. 17: the posterior as a mixture; here one component repeated, which
    is the Gaussian the tracker held (at a merge, each member's collapsed
    estimate).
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


def _distinct_particles(mean: FloatArray, cov: FloatArray) -> tuple[IntArray, IntArray]:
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
    A group's particles descend from few hypotheses (resampling copies
    them): on ``hall`` a set of 100 particles held 2.5 distinct ones on
    average.  Kalman predictions and updates are computed row by row, so
    computing them once per distinct particle and copying is exact.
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


def _classes(label: IntArray, n_labels: int) -> tuple[IntArray, IntArray]:
    """``(first, inverse)`` of particles labelled ``label (P,)`` in ``[0, n_labels)``.

    Particles with one label are copies (the caller knows why); ``first``
    holds one particle per label present, ``inverse`` each particle's entry.
    Labels from a small range: a table instead of a sort; from a range much
    larger than the particles (the (parent, hypothesis) codes of a group of
    4 with 5 measurements span 6⁴ per parent), the sort — the table's cumsum
    over the range was the cost.  Either way the labels present in
    ascending order.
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


def _distinct_of(ps: ParticleSet) -> tuple[IntArray, IntArray]:
    """``ps.distinct``, found when the set does not carry it."""
    return ps.distinct if ps.distinct is not None else _distinct_particles(ps.mean, ps.cov)


def predict_particles(ps: ParticleSet, stamp_ns: int, q: float) -> ParticleSet:
    """Predict every particle's Gaussians to ``stamp_ns``.

    Notes
    -----
    [C] eq. 19–20; the weights do not change.  A time that goes backwards is
    treated as ``dt = 0`` (the tracker decides what a jump means).  Each
    distinct particle is predicted once (:func:`_distinct_particles`; exact),
    and the predicted set carries the same structure.
    """
    if int(stamp_ns) <= ps.stamp_ns:
        return ParticleSet(ps.mean, ps.cov, ps.log_weight, int(stamp_ns), ps.anchor,
                           ps.distinct)
    first, inverse, m, P = _predicted_rows(ps, stamp_ns, q)
    return ParticleSet(m.take(inverse, axis=0), P.take(inverse, axis=0), ps.log_weight,
                       int(stamp_ns), ps.anchor,
                       (first, inverse))


def _predicted_rows(ps: ParticleSet, stamp_ns: int, q: float
                    ) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    """The distinct particles of ``ps`` predicted to ``stamp_ns``, as rows.

    Returns ``first``, ``inverse`` (:func:`_distinct_of`) and the rows' means
    ``(U, T, 4)`` and covariances ``(U, T, 4, 4)``: particle ``p``'s prediction
    is row ``inverse[p]``.
    """
    first, inverse = _distinct_of(ps)
    # (take: the same rows as fancy indexing, at a fraction of its cost)
    m, P = ps.mean.take(first, axis=0), ps.cov.take(first, axis=0)
    dt = max(0.0, (int(stamp_ns) - ps.stamp_ns) / NS_PER_S)
    if dt != 0.0:
        m, P = kalman.predict(m, P, dt, q)
    return first, inverse, m, P


_PERMS: dict[int, IntArray] = {}


def _permutations(n: int) -> IntArray:
    """All permutations of ``range(n)`` as a read-only (n!, n) array, memoised."""
    out = _PERMS.get(n)
    if out is None:
        out = np.array(list(itertools.permutations(range(n))), dtype=np.int64)
        out.setflags(write=False)
        _PERMS[n] = out
    return out


def align_to(ps: ParticleSet, reference: FloatArray, horizon: float = 1.0) -> IntArray:
    """Per particle, the relabelling of its targets closest to ``reference``.

    Parameters
    ----------
    ps : ParticleSet
    reference : (T, 4) ndarray
        A reference joint state (the best particle's).
    horizon : float
        Seconds: positions now and extrapolated this far ahead are compared.

    Returns
    -------
    (P, T) int ndarray
        ``perm[p, t]``: which of particle ``p``'s targets plays target ``t``;
        minimises the squared distances to the reference now and
        ``horizon`` ahead over all ``T!`` permutations (``T ≤ 4``; identity
        for larger groups).
    """
    return _align_means(ps.mean, reference, horizon)


def _align_means(mean: FloatArray, reference: FloatArray, horizon: float = 1.0) -> IntArray:
    """:func:`align_to` of the particles' means ``(P, T, 4)``; particle by particle."""
    Pn, T = mean.shape[0], mean.shape[1]
    if T < 2 or T > 4:
        ident: IntArray = np.empty((Pn, T), dtype=np.int64)
        ident[...] = np.arange(T)
        return ident
    best: IntArray = _permutations(T).take(_align_index(mean, reference, horizon), axis=0)
    return best


def _align_index(mean: FloatArray, reference: FloatArray, horizon: float = 1.0) -> IntArray:
    """:func:`_align_means` as each particle's row of ``_permutations(T)`` (0: identity).

    Always 0 for groups of fewer than 2 or more than 4 targets.
    """
    Pn, T = mean.shape[0], mean.shape[1]
    if T < 2 or T > 4:
        return np.zeros(Pn, dtype=np.int64)
    perms = _permutations(T)                                                  # (K, T)
    # compare where each would be `horizon` from now, so that two people at
    # one spot (a crossing) are told apart by their velocities
    vel, ref_vel = mean[:, :, 2:4], reference[:, 2:4]
    if horizon != 1.0:              # (x · 1 is x: the products only for another horizon)
        vel, ref_vel = horizon * vel, horizon * ref_vel
    ahead = mean[:, :, 0:2] + vel
    ref = reference[:, 0:2] + ref_vel
    pos = np.concatenate([mean[:, :, 0:2], ahead], axis=2).take(perms, axis=1)  # (P, K, T, 4)
    cost = np.add.reduce((pos - np.concatenate([reference[:, 0:2], ref], axis=1)[None, None])
                         ** 2, axis=(2, 3))                                     # (P, K)
    # (ties: the first, the identity, as itertools lists it first)
    best: IntArray = cost.argmin(axis=1)
    return best


def collapse(ps: ParticleSet, perm: IntArray | None = None) -> tuple[FloatArray, FloatArray]:
    """Particle-weighted mean and moment-matched covariance per target.

    Parameters
    ----------
    ps : ParticleSet
    perm : (P, T) int ndarray, optional
        Relabelling of each particle's targets before averaging
        (:func:`align_to`); default none.

    Returns
    -------
    mean : (T, 4) ndarray
        ``Σ_p w_p m_p``.
    cov : (T, 4, 4) ndarray
        ``Σ_p w_p (P_p + (m_p − m̄)(m_p − m̄)ᵀ)``.

    Notes
    -----
    [C] eq. 24 reduced to its first two moments.
    """
    w = ps.weights
    means, covs = ps.mean, ps.cov
    if perm is not None:
        rows = np.arange(ps.n_particles)[:, None]
        means, covs = means[rows, perm], covs[rows, perm]
    mbar = np.einsum("p,pti->ti", w, means)
    d = means - mbar[None]
    cov = np.einsum("p,ptij->tij", w, covs) + np.einsum("p,pti,ptj->tij", w, d, d)
    return mbar, 0.5 * (cov + np.swapaxes(cov, -1, -2))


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


def _pair_terms(mean: FloatArray, cov: FloatArray, z: FloatArray, R: FloatArray
                ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Innovation terms of all particles × targets × measurements.

    mean (P, T, 4), cov (P, T, 4, 4), z (M, 2), R (T, M, 2, 2) → ``nu (P, T, M, 2)``,
    ``S (P, T, M, 2, 2)``, ``S⁻¹`` and ``det S (P, T, M)``: what the
    likelihoods and the Kalman updates share (computed once for both).
    """
    nu = z[None, None, :, :] - mean[:, :, None, 0:2]
    S = cov[:, :, None, 0:2, 0:2] + R[None]
    # kalman.inv2: the same quotients d/det, −b/det, −c/det, a/det in fewer calls
    Si, det = kalman.inv2(S)
    return nu, S, Si, det


def _loglik_and_gate(nu: FloatArray, S: FloatArray, det: FloatArray, gate_chi2: float
                     ) -> tuple[FloatArray, BoolArray]:
    """``ln N(z_m; H x_pt, S_ptm)`` and the gate, from :func:`_pair_terms`: (P, T, M) twice."""
    a, b, c, d = S[..., 0, 0], S[..., 0, 1], S[..., 1, 0], S[..., 1, 1]
    x, y = nu[..., 0], nu[..., 1]
    d2 = (d * x * x - (b + c) * x * y + a * y * y) / det
    return kalman.log_density(d2, det), d2 < gate_chi2


@dataclass(frozen=True, eq=False)
class SampledAssociation:
    """One step's sampled associations and incremental weights.

    Attributes
    ----------
    assoc : (P, T) int ndarray
        Measurement index taken by each particle's target, ``-1`` for none.
    log_increment : (P,) ndarray
        ``ln Σ`` of each sequential proposal's unnormalised terms, summed over
        targets: the particle's incremental log weight.
    prob : (P, T, M + 1) ndarray
        Each particle's conditional probability of each choice when its
        target's turn came (column 0: none, column ``1 + m``: measurement
        ``m``) — averaged with the weights it is the Rao-Blackwellised
        estimate of the marginal association probabilities.  Empty
        ``(P, T, 0)`` when :func:`sample_associations` was not asked for it.
    """

    assoc: IntArray
    log_increment: FloatArray
    prob: FloatArray


# the one-order sampling tabulates every (row, target, taken set) when there are
# at most this many per particle (rows · 2^M / P): measured, the table beats the
# per-target loop up to about as many table rows per target as particles
_TABLE_SHARE = 1.0
_MASKS: dict[int, tuple[BoolArray, IntArray]] = {}


def _taken_masks(M: int) -> tuple[BoolArray, IntArray]:
    """Every set of taken measurements as a row, and each choice's bit; memoised.

    Returns ``(2^M, M + 1)`` bool (row ``s``: column ``1 + m`` where bit ``m``
    of ``s`` is set; column 0, none, never) and ``(M + 1,)`` int, choice
    ``c``'s bit (``c = 1 + m``: ``2^m``; none: 0).
    """
    out = _MASKS.get(M)
    if out is None:
        bit = np.left_shift(1, np.arange(M, dtype=np.int64))
        cols = np.zeros((1 << M, M + 1), dtype=bool)
        cols[:, 1:] = (np.arange(1 << M, dtype=np.int64)[:, None] & bit) != 0
        bits = np.concatenate([np.zeros(1, dtype=np.int64), bit])
        cols.setflags(write=False)
        bits.setflags(write=False)
        out = _MASKS[M] = (cols, bits)
    return out


def _sample_by_table(score: FloatArray, inverse: IntArray | None, log_miss: FloatArray,
                     order: list[int] | IntArray, draws: FloatArray, assoc: IntArray,
                     log_inc: FloatArray, prob: FloatArray) -> None:
    """The sequential draws of all particles, from a table of proposals.

    ``score (U, T, M)`` holds the gated pair scores of ``U`` rows (particle
    ``p``'s row ``inverse[p]``, or ``p``); ``order`` is one sequence of the
    targets for all particles (a list) or one per particle (``(P, T)``);
    ``draws (T, P)`` the uniforms of the targets in turn.  Fills ``assoc``,
    ``log_inc`` and (when it has columns) ``prob`` in place.

    A target's proposal depends only on its row and on which measurements the
    targets before it took, so every (row, target, taken set) proposal is laid
    out once — its logits (column 0: none) with the taken columns masked, their
    maximum, exponentials, sum and cumulative sum, row by row the numbers the
    per-target loop computes for each particle — and each particle only looks
    its proposal up and compares its draw: the per-target reductions over the
    particles were the cost, and a set holds a few distinct particles.
    """
    U, T, M = score.shape
    cols, bits = _taken_masks(M)
    n_mask = cols.shape[0]
    logits = np.empty((U, T, 1, M + 1))
    logits[..., 0] = log_miss[:, None]
    logits[..., 1:] = score[:, :, None, :]
    table = np.where(cols, -np.inf, logits)                       # (U, T, 2^M, M + 1)
    top = table.max(axis=3)                                       # finite: none always is
    p = np.exp(table - top[..., None])
    tot = p.sum(axis=3)
    inc = (top + np.log(tot)).reshape(-1)
    # a draw picks the first column whose cumulative sum exceeds it; the sums
    # never decrease, so counting the first M columns at or below it is the
    # count over all M + 1 clipped to M (a draw at the rounding edge picks the
    # last).  Columns first: one row of comparisons per column
    cdf = np.add.accumulate(p, axis=3).reshape(-1, M + 1)[:, :M].T.copy()  # (M, U · T · 2^M)
    pr = (p / tot[..., None]).reshape(-1, M + 1) if prob.shape[2] else None
    tot = tot.reshape(-1)
    row = (np.arange(draws.shape[1]) if inverse is None else inverse) * (T * n_mask)
    mask = row
    # a proposal depends on the target and the taken set, not on the order: per
    # particle orders only make the target of a turn a column of particles
    per_particle = isinstance(order, np.ndarray) and order.ndim == 2
    turns = order.T if isinstance(order, np.ndarray) and per_particle else order
    rows = np.arange(draws.shape[1])
    for k, t in enumerate(turns):  # one iteration per target, vectorised over particles
        # this target's proposal: its row's, given the set the targets before took
        # (take, not fancy indexing: the same gathers at half the cost)
        s = row + t * n_mask if k == 0 else (row + t * n_mask) + mask
        u = draws[k] * tot.take(s)
        pick = (cdf.take(s, axis=1) <= u).sum(axis=0)  # 1 + measurement, 0 none
        log_inc += inc.take(s)
        if per_particle:
            assoc[rows, t] = pick - 1
            if pr is not None:
                prob[rows, t, :] = pr[s]
        else:
            assoc[:, t] = pick - 1
            if pr is not None:
                prob[:, t, :] = pr[s]
        if k + 1 < len(turns):
            mask = bits.take(pick) if k == 0 else mask | bits.take(pick)


def sample_associations(mean: FloatArray, cov: FloatArray, z: FloatArray, R: FloatArray,
                        rng: np.random.Generator, *, log_extra: FloatArray | None = None,
                        p_detect: FloatArray | float = 0.9, clutter_density: float = 1e-2,
                        gate_chi2: float = 11.8, order: IntArray | None = None,
                        allowed: BoolArray | None = None,
                        strongest_first: bool = False,
                        distinct: tuple[IntArray, IntArray] | None = None,
                        probabilities: bool = True) -> SampledAssociation:
    """Sample one valid association hypothesis per particle, target by target.

    Parameters
    ----------
    mean : (P, T, 4) ndarray
        Predicted means.
    cov : (P, T, 4, 4) ndarray
        Predicted covariances.
    z : (M, 2) ndarray
        Measurements.
    R : (M, 2, 2) or (T, M, 2, 2) ndarray
        Measurement noise (per target and measurement if the caller's model
        depends on the target, e.g. aligned with its heading).
    rng : numpy.random.Generator
    log_extra : (T, M) or (P, T, M) ndarray, optional
        Further log-likelihood terms per (particle,) target and measurement
        (``ln Z_coherency``, [C] eq. 16); ``-inf`` forbids a pair.
    p_detect : float or (T,) ndarray
        Probability of a measurement from each target this step, in ``(0, 1)``.
    clutter_density : float
        ``λ`` (m⁻²), density of false measurements.
    gate_chi2 : float
        Gate on the squared Mahalanobis distance.
    order : (T,) or (P, T) int ndarray, optional
        The sequence in which targets choose (default ``0 … T−1``), one for
        all particles or one per particle.
    allowed : (M,) bool ndarray, optional
        Measurements available to this group (default all).
    strongest_first : bool
        Per particle, the target with the strongest claim chooses first
        (``order`` is then ignored).
    distinct : (first (U,), inverse (P,)) int ndarrays, optional
        Which particles are copies (:attr:`ParticleSet.distinct`): the
        Gaussian terms are evaluated once per distinct particle (element by
        element the same numbers; with a per-particle ``log_extra``, per
        particle).
    probabilities : bool
        Fill ``SampledAssociation.prob`` (default True; False leaves it empty,
        for a caller that does not read it — the draws are the same).

    Returns
    -------
    SampledAssociation

    Notes
    -----
    [C] eq. 23 and the "practical heuristics" of §6.3.2: gating, and
    sequential sampling conditional on earlier targets so that a measurement
    taken earlier is no candidate — only valid hypotheses are drawn.  Each
    target's choice is drawn from its exact conditional (the locally optimal
    proposal), so the weight increment is the product of the normalisers.
    Vectorised over particles; one Python iteration per *target*.
    """
    per_particle = log_extra is not None and np.ndim(log_extra) == 3
    if distinct is not None and distinct[0].size < mean.shape[0] and not per_particle:
        # a set holds a few distinct particles (resampling copies them): the
        # Gaussian terms are their copies
        first, inverse = distinct
        mean, cov = mean[first], cov[first]
    else:
        inverse = None
    Rb = _as_shape(R, (mean.shape[1], z.shape[0], 2, 2))
    nu, S, _, det = _pair_terms(mean, cov, z, Rb)
    loglik, gate = _loglik_and_gate(nu, S, det, gate_chi2)
    return _sample_rows(loglik, gate, inverse, rng, log_extra=log_extra, p_detect=p_detect,
                        clutter_density=clutter_density, order=order, allowed=allowed,
                        strongest_first=strongest_first, probabilities=probabilities)


def _gated_scores(loglik: FloatArray, gate: BoolArray, log_extra: FloatArray | None,
                  p_detect: FloatArray, clutter_density: float,
                  allowed: BoolArray | None) -> FloatArray:
    """``ln(P_D N / λ) + log_extra`` of every gated (row, target, measurement), ``-inf``
    elsewhere: the log of the sequential proposal's unnormalised "take" term
    ([C] eq. 23); "none" is ``ln(1 − P_D)``."""
    score = loglik + (np.log(p_detect) - np.log(clutter_density))[None, :, None]
    if log_extra is not None:
        le = np.asarray(log_extra, dtype=np.float64)
        score = score + (le if le.ndim == 3 else le[None])
    if allowed is not None:
        gate = gate & np.asarray(allowed, dtype=bool)[None, None, :]
    return np.where(gate, score, -np.inf)


def _sample_rows(loglik: FloatArray, gate: BoolArray, inverse: IntArray | None,
                 rng: np.random.Generator, *, log_extra: FloatArray | None,
                 p_detect: FloatArray | float, clutter_density: float,
                 order: IntArray | None, allowed: BoolArray | None, strongest_first: bool,
                 probabilities: bool) -> SampledAssociation:
    """:func:`sample_associations` of particles given by rows.

    ``loglik``, ``gate`` (:func:`_loglik_and_gate`) and a 3-D ``log_extra``,
    all ``(U, T, M)``: one row per distinct particle, particle ``p``'s the
    row ``inverse[p]`` (``None``: a row per particle).
    """
    Pn = loglik.shape[0] if inverse is None else inverse.size
    T, M = loglik.shape[1], loglik.shape[2]
    log_inc = np.zeros(Pn)
    prob = np.zeros((Pn, T, M + 1 if probabilities else 0))
    if probabilities:
        prob[:, :, 0] = 1.0
    if T == 0:
        return SampledAssociation(np.full((Pn, T), -1, dtype=np.int64), log_inc, prob)
    pd = _as_shape(p_detect, (T,))
    log_miss = np.log1p(-pd)
    if M == 0:
        return SampledAssociation(np.full((Pn, T), -1, dtype=np.int64),
                                  np.full(Pn, float(log_miss.sum())), prob)
    # every target's column is drawn below, the table's or the loop's
    assoc = np.empty((Pn, T), dtype=np.int64)
    score = _gated_scores(loglik, gate, log_extra, pd, clutter_density, allowed)
    o = None if order is None or strongest_first else np.asarray(order, dtype=np.int64)
    if not strongest_first:
        if score.shape[0] << M <= _TABLE_SHARE * Pn:
            _sample_by_table(score, inverse, log_miss,
                             list(range(T)) if o is None else o if o.ndim == 2 else o.tolist(),
                             rng.random((T, Pn)), assoc, log_inc, prob)
            return SampledAssociation(assoc, log_inc, prob)
        o = np.broadcast_to(np.arange(T) if o is None else o, (Pn, T))
    if inverse is not None:
        score = score[inverse]
    if strongest_first:
        # per particle, the target with the strongest claim (its best pair's
        # score against missing) chooses first: with a fixed order a weak
        # early claimant takes the measurement in almost every particle and
        # the hypothesis that the strong claimant owns it may get no sample
        claim = score.max(axis=2) - log_miss[None, :]
        o = np.argsort(-claim, axis=1, kind="stable")
    assert o is not None
    rows = np.arange(Pn)
    taken = np.zeros((Pn, M), dtype=bool)
    for k in range(T):  # one iteration per target, vectorised over particles × measurements
        t = o[:, k]                                    # (P,) whose turn it is, per particle
        logits = np.empty((Pn, M + 1))
        logits[:, 0] = log_miss[t]
        logits[:, 1:] = np.where(taken, -np.inf, score[rows, t, :])
        top = logits.max(axis=1)                       # finite: the miss term always is
        p = np.exp(logits - top[:, None])
        tot = p.sum(axis=1)
        log_inc += top + np.log(tot)
        if probabilities:
            prob[rows, t, :] = p / tot[:, None]
        cdf = np.cumsum(p, axis=1)
        u = rng.random(Pn) * tot
        choice = np.minimum((cdf <= u[:, None]).sum(axis=1), M) - 1
        # a zero-probability column can never be drawn: cdf is flat across it
        assoc[rows, t] = choice
        hit = choice >= 0
        taken[rows[hit], choice[hit]] = True
    return SampledAssociation(assoc, log_inc, prob)


def _kalman_pairs(cov: FloatArray, nu: FloatArray, Si: FloatArray
                  ) -> tuple[FloatArray, FloatArray]:
    """Kalman update of ``K`` (target, measurement) pairs: ``(K, 4)`` mean steps and covariances.

    ``cov (K, 4, 4)`` the predicted covariances, ``nu (K, 2)`` the innovations,
    ``Si (K, 2, 2)`` the inverses of their covariances; the updated mean is the
    predicted one plus the step.  Pair by pair the same numbers whatever ``K``.
    """
    PHt = cov[:, :, 0:2]                                # P Hᵀ, (K, 4, 2)
    K = PHt @ Si
    # standard form P − K S Kᵀ = P − K (P Hᵀ)ᵀ, symmetrised; same posterior as
    # kalman.update's Joseph form to rounding, at a third of the cost
    Pu = cov - K @ np.swapaxes(PHt, 1, 2)
    return np.einsum("kij,kj->ki", K, nu), 0.5 * (Pu + np.swapaxes(Pu, 1, 2))


def _update_table(mean: FloatArray, cov: FloatArray, nu: FloatArray, Si: FloatArray
                  ) -> tuple[FloatArray, FloatArray]:
    """Every row's targets predicted and updated with every measurement, as one table.

    ``mean (U, T, 4)``, ``cov (U, T, 4, 4)``, ``nu (U, T, M, 2)`` and ``Si
    (U, T, M, 2, 2)`` (:func:`_pair_terms`) → ``(U · T · (M + 1), 4)`` and
    ``(U · T · (M + 1), 4, 4)``: row
    ``(u · T + t) · (M + 1) + 1 + a`` is row ``u``'s target ``t`` after taking
    measurement ``a`` (``a = -1``: the prediction), pair by pair the numbers
    :func:`update_particles` computes.
    """
    U, T, M = nu.shape[0], nu.shape[1], nu.shape[2]
    tab_m = np.empty((U, T, M + 1, 4))
    tab_P = np.empty((U, T, M + 1, 4, 4))
    tab_m[:, :, 0] = mean
    tab_P[:, :, 0] = cov
    if M:
        K = U * T * M
        # (repeat, not broadcast_to: the same pairs in fewer calls)
        step, cov_pairs = _kalman_pairs(cov.repeat(M, axis=1).reshape(K, 4, 4),
                                        nu.reshape(K, 2), Si.reshape(K, 2, 2))
        tab_m[:, :, 1:] = mean[:, :, None] + step.reshape(U, T, M, 4)
        tab_P[:, :, 1:] = cov_pairs.reshape(U, T, M, 4, 4)
    return tab_m.reshape(-1, 4), tab_P.reshape(-1, 4, 4)


def _drawn_updates(mean: FloatArray, cov: FloatArray, nu: FloatArray, Si: FloatArray,
                   slot: IntArray) -> tuple[FloatArray, FloatArray, IntArray]:
    """The entries of :func:`_update_table` that ``slot (P, T)`` refers to, and ``slot``
    renumbered into them: each distinct entry computed once, pair by pair the same
    numbers as the whole table."""
    T, M = nu.shape[1], nu.shape[2]
    used, where = np.unique(slot, return_inverse=True)
    u, rest = np.divmod(used, T * (M + 1))
    t, c = np.divmod(rest, M + 1)
    tab_m = mean[u, t]
    tab_P = cov[u, t]
    k = (c > 0).nonzero()[0]
    if k.size:
        a = c[k] - 1
        step, cov_pairs = _kalman_pairs(tab_P[k], nu[u[k], t[k], a], Si[u[k], t[k], a])
        tab_m[k] += step
        tab_P[k] = cov_pairs
    return tab_m, tab_P, where.reshape(slot.shape)


def update_particles(ps: ParticleSet, assoc: IntArray, z: FloatArray, R: FloatArray
                     ) -> ParticleSet:
    """Kalman-update each particle's targets with their sampled measurements.

    Parameters
    ----------
    ps : ParticleSet
        Predicted.
    assoc : (P, T) int ndarray
        ``-1`` leaves the prediction.
    z : (M, 2) ndarray
    R : (M, 2, 2) or (T, M, 2, 2) ndarray

    Returns
    -------
    ParticleSet
        Same weights and stamp.
    """
    T = assoc.shape[1]
    M = z.shape[0]
    if M == 0 or not (assoc >= 0).any():
        return ps
    Rb = _as_shape(R, (T, M, 2, 2))
    pi, ti = np.nonzero(assoc >= 0)
    mi = assoc[pi, ti]
    Pm = ps.cov[pi, ti]
    Si, _ = kalman.inv2(Pm[:, 0:2, 0:2] + Rb[ti, mi])
    step, cov_pairs = _kalman_pairs(Pm, z[mi] - ps.mean[pi, ti, 0:2], Si)
    mean = ps.mean.copy()
    cov = ps.cov.copy()
    mean[pi, ti] += step
    cov[pi, ti] = cov_pairs
    anchor = ps.anchor
    if anchor is not None:
        anchor = anchor.copy()
        anchor[pi, ti] = z[mi]
    return ParticleSet(mean, cov, ps.log_weight, ps.stamp_ns, anchor)


def map_assignment(marginal: FloatArray) -> IntArray:
    """The valid assignment maximising ``Σ_t ln P(t → a_t)``.

    Parameters
    ----------
    marginal : (T, M + 1) ndarray
        Association probabilities per target, column 0 = none.

    Returns
    -------
    (T,) int ndarray
        Measurement per target or ``-1``; no measurement twice.

    Notes
    -----
    A linear assignment with one private "none" column per target.  The
    particles' own sampled hypotheses are draws, not the mode; reporting a
    draw would count a measurement as missed whenever an unlucky sample said
    so.
    """
    T, M1 = marginal.shape
    M = M1 - 1
    if T == 0:
        return np.zeros(0, np.int64)
    big = 1e6
    with np.errstate(divide="ignore"):
        lm = np.log(marginal)
    cost = np.full((T, M + T), big)
    cost[:, :M] = np.where(np.isfinite(lm[:, 1:]), -lm[:, 1:], big)
    none = np.where(np.isfinite(lm[:, 0]), -lm[:, 0], big)
    cost[np.arange(T), M + np.arange(T)] = none
    r, c = linear_sum_assignment(cost)
    out = np.full(T, -1, dtype=np.int64)
    take = (c < M) & (cost[r, c] < big)
    out[r[take]] = c[take]
    return out


@dataclass(frozen=True, eq=False)
class GroupStep:
    """What one RBMC-DAF step made for one group.

    Attributes
    ----------
    particles : ParticleSet
        Posterior (after resampling, if it happened).
    assoc : (T,) int ndarray
        The most probable valid assignment under the estimated marginal
        association probabilities (:func:`map_assignment`; ``-1`` for none):
        what the tracker counts as each target's support.
    mean : (T, 4) ndarray
        Particle-weighted mean per target.
    cov : (T, 4, 4) ndarray
        Moment-matched covariance per target.
    ess : float
        Effective sample size before resampling.
    resampled : bool
    marginal : (T, M + 1) ndarray
        Estimated marginal association probabilities (column 0: none).
    mode_mass : float
        Posterior mass of the reported joint hypothesis (``report = "exact"``:
        exact; ``"mode"``: its particles' weight; ``"marginal"``: 1).
    """

    particles: ParticleSet
    assoc: IntArray
    mean: FloatArray
    cov: FloatArray
    ess: float
    resampled: bool
    marginal: FloatArray
    mode_mass: float = 1.0


_NAN: dict[tuple[int, ...], FloatArray] = {}


def _nan(shape: tuple[int, ...]) -> FloatArray:
    """A read-only all-NaN array of ``shape``, memoised (the moments not computed)."""
    out = _NAN.get(shape)
    if out is None:
        out = np.full(shape, np.nan)
        out.setflags(write=False)
        _NAN[shape] = out
    return out


# up to this many joint hypotheses (``(M + 1)^T``) the mode is found by a bincount
# over the hypothesis codes themselves
_DIRECT_CODES = 4096
_HYPOTHESES: dict[tuple[int, int], IntArray] = {}
_EXACT_CAP = 4096
"""Most candidate joint hypotheses ``(M + 1)^T`` :func:`_hypotheses` enumerates."""
_EXACT_WORK = 4_000
"""Most (distinct row, gated hypothesis) terms :func:`_exact_mode` evaluates (≈ 20 µs
of gathers at 4 targets; the pipeline's groups need at most a few hundred — `hall`,
`corridor` 60 s — and beyond it the sampled mode is reported)."""


def _hypotheses(n_t: int, n_m: int) -> IntArray | None:
    """Every valid joint association of ``n_t`` targets to ``n_m`` measurements.

    ``(H, n_t)`` int, the choice column of each target (0 none, ``1 + m``
    measurement ``m``), no measurement twice; memoised.  ``None`` when there
    are more than :data:`_EXACT_CAP` candidates to enumerate.
    """
    key = (n_t, n_m)
    out = _HYPOTHESES.get(key)
    if out is None:
        if (n_m + 1) ** n_t > _EXACT_CAP:
            return None
        grid = np.array(list(itertools.product(range(n_m + 1), repeat=n_t)), dtype=np.int64)
        grid = grid.reshape(-1, n_t)
        ok = np.ones(grid.shape[0], dtype=bool)
        for a in range(n_t):
            for b in range(a + 1, n_t):
                ok &= (grid[:, a] == 0) | (grid[:, a] != grid[:, b])
        out = grid[ok]
        out.setflags(write=False)
        _HYPOTHESES[key] = out
    return out


def _exact_mode(loglik: FloatArray, gate: BoolArray, inverse: IntArray, log_weight: FloatArray,
                log_extra: FloatArray | None, p_detect: FloatArray, clutter_density: float,
                allowed: BoolArray | None) -> tuple[IntArray, float] | None:
    """The joint hypothesis of most posterior mass under the particles' mixture, exactly.

    Per distinct row ``r`` (weight ``w_r``, the sum of its particles'), each
    hypothesis ``h`` scores ``Π_t π_rt(h_t)`` with the sampler's unnormalised
    terms (:func:`_gated_scores`); its mass is ``Σ_r w_r Π_t π_rt(h_t)``
    normalised over all hypotheses — the quantity the sampled mode estimates,
    without the sampling noise.  ``None`` when there are too many (rows ×
    hypotheses above :data:`_EXACT_WORK`).
    """
    U, T, M = loglik.shape
    hyp = _hypotheses(T, M)
    if hyp is None:
        return None
    ext = np.empty((U, T, M + 1))
    ext[:, :, 0] = np.log1p(-p_detect)[None, :]
    ext[:, :, 1:] = _gated_scores(loglik, gate, log_extra, p_detect, clutter_density, allowed)
    # only the hypotheses whose pairs some row allows can have mass
    some = np.logical_or.reduce(np.isfinite(ext), axis=0)
    hyp = hyp[some[np.arange(T)[None, :], hyp].all(axis=1)]
    if U * hyp.shape[0] > _EXACT_WORK:
        return None
    logl = ext[:, np.arange(T)[None, :], hyp].sum(axis=2)              # (U, H)
    # a row's weight is its particles' (relative to the largest; never 0 for a
    # row that has particles, floored against underflow)
    wr = np.bincount(inverse, weights=np.exp(log_weight - log_weight.max()), minlength=U)
    total = np.log(np.maximum(wr, 1e-300))[:, None] + logl
    mass = np.exp(total - total.max()).sum(axis=0)
    k = int(mass.argmax())
    return hyp[k] - 1, float(mass[k] / mass.sum())


def rbmcdaf_step(ps: ParticleSet, stamp_ns: int, z: ArrayLike, R: ArrayLike, *, q: float,
                 rng: np.random.Generator, params: RBMCDAFParams,
                 log_extra: FloatArray | None = None,
                 p_detect: FloatArray | float | None = None,
                 clutter_density: float = 1e-2,
                 allowed: BoolArray | None = None,
                 log_coherency: LogCoherency | None = None,
                 reference: FloatArray | None = None,
                 fallback: IntArray | None = None,
                 moments: bool = True) -> GroupStep:
    """One full RBMC-DAF step for one group: predict, sample, weight, update, resample.

    Parameters
    ----------
    ps : ParticleSet
        The group's belief at its last stamp.
    stamp_ns : int
        Time of the measurements.
    z : (M, 2) ndarray
    R : (M, 2, 2) or (T, M, 2, 2) ndarray
    q : float
        Process noise spectral density (m² s⁻³), as in :func:`kalman.predict`.
    rng : numpy.random.Generator
    params : RBMCDAFParams
    log_extra, p_detect, clutter_density, allowed
        See :func:`sample_associations`; ``p_detect`` defaults to
        ``params.p_detect``.
    log_coherency : callable, optional
        ``log_coherency(start (K, 2), end (K, 2)) -> (K,)``, ``ln Z_coherency``.
        With particles that carry anchors, each particle's coherency term is
        computed from *its* last foot of each target and added to
        ``log_extra`` (which must then exclude coherency).
    reference : (T, 4) ndarray, optional
        The tracker's predicted means (for ``align_reference = "prior"`` and
        ``relabel``).
    fallback : (T,) int ndarray, optional
        The independent assignment of the group (local measurement indices,
        ``-1`` none), reported instead of the mode when the mode holds less
        than ``override_mass`` (used here only with ``prune``; otherwise the
        caller applies the override).
    moments : bool
        Compute ``GroupStep.mean``/``cov`` (the particles' moments) and, with
        ``report = "mode"``, ``marginal``; default True.  A caller that reports
        the Kalman filter of the chosen association (``estimate =
        "map_kalman"``) does not use them: False leaves them NaN (shared
        read-only arrays; the particles and the random stream are the same
        either way).

    Returns
    -------
    GroupStep

    Notes
    -----
    [C] eq. 19–24 (SPEC.md §5.4).
    """
    zz = np.asarray(z, dtype=np.float64).reshape(-1, 2)
    RR = np.asarray(R, dtype=np.float64)
    n_p, n_t = ps.n_particles, ps.n_targets
    # everything is computed on the set's distinct particles, the rows (row by
    # row the same numbers as particle by particle); particle p's is inverse[p].
    # Only the kept set is laid out over the particles
    first_r, inverse_r, mean_r, cov_r = _predicted_rows(ps, stamp_ns, q)
    anchor = ps.anchor
    if params.relabel and reference is not None and n_t > 1:
        # identity continuity: relabel each particle's targets to match the
        # tracker's prediction before sampling.  Two people walking side by side
        # are exchangeable; left alone the particles drift to a 50/50 mix of
        # the two labellings, and every reported quantity (mode, marginals,
        # mean) flips or coalesces with them
        # (aligned once per row: copies get the same relabelling, and stay copies)
        which = _align_index(mean_r, reference)
        if which.any():
            relab = _permutations(n_t).take(which, axis=0)
            rows_r = np.arange(first_r.size)[:, None]
            mean_r, cov_r = mean_r[rows_r, relab], cov_r[rows_r, relab]
            if anchor is not None:
                anchor = anchor[np.arange(n_p)[:, None], relab[inverse_r]]
    order = None
    if params.randomise_order and params.order == "particle":
        order = rng.random((n_p, n_t)).argsort(axis=1)
    elif params.randomise_order and params.order == "random":
        order = rng.permutation(n_t)
    # the innovations, shared by the likelihoods and the Kalman updates
    nu, S, Si, det = _pair_terms(mean_r, cov_r, zz, _as_shape(RR, (n_t, zz.shape[0], 2, 2)))
    loglik, gate = _loglik_and_gate(nu, S, det, params.gate_chi2)
    inverse_s = inverse_r
    if log_coherency is not None and anchor is not None and zz.shape[0]:
        # the sampling rows: particles with one Gaussian row and the same anchors
        first_s, inverse_s, log_extra = _coherency_rows(anchor, zz, log_extra, log_coherency,
                                                        inverse_r)
        row_s = inverse_r.take(first_s)
        loglik, gate = loglik.take(row_s, axis=0), gate.take(row_s, axis=0)
    pd = _as_shape(params.p_detect if p_detect is None else p_detect, (n_t,))
    sa = _sample_rows(loglik, gate, inverse_s, rng, log_extra=log_extra, p_detect=pd,
                      clutter_density=clutter_density, order=order, allowed=allowed,
                      strongest_first=params.order == "strongest", probabilities=False)
    logw = ps.log_weight + sa.log_increment
    top = logw.max()
    logw = logw - (top + np.log(np.exp(logw - top).sum()))
    # weighted frequencies of the sampled choices: a target's proposal
    # probabilities ignore the targets after it in the sequence, so only the
    # reweighted samples estimate the posterior marginals
    # (a bincount sums each bin in the same order as np.add.at: particle by particle)
    width = zz.shape[0] + 1
    if moments or params.report == "marginal":
        marginal: FloatArray = np.bincount(
            (np.arange(n_t)[None, :] * width + sa.assoc + 1).reshape(-1),
            weights=np.repeat(np.exp(logw), n_t),
            minlength=n_t * width).astype(np.float64, copy=False).reshape(n_t, width)
    else:
        marginal = _nan((n_t, width))
    # each hypothesis as one integer when there are few (the mode below)
    direct = params.report != "marginal" and width**n_t <= _DIRECT_CODES
    distinct: tuple[IntArray, IntArray] | None = None
    if direct:
        code = (sa.assoc + 1) @ (width ** np.arange(n_t, dtype=np.int64))
        # copies that drew the same hypothesis get the same updates: the
        # updated set's copies, known without hashing it next step
        distinct = _classes(inverse_r * width**n_t + code, first_r.size * width**n_t)
    # every (row, target, measurement) update computed once; particle p's target
    # t is the table's row `slot[p, t]` (its row's, after its sampled choice)
    slot = (inverse_r * (n_t * width))[:, None] + (np.arange(n_t) * width + 1) + sa.assoc
    if first_r.size * width <= n_p:
        tab_m, tab_P = _update_table(mean_r, cov_r, nu, Si)
    else:
        # many distinct rows (a big group's diverse hypotheses): the whole table
        # would be rows × targets × measurements updates, most never drawn
        tab_m, tab_P, slot = _drawn_updates(mean_r, cov_r, nu, Si, slot)
    if anchor is not None and zz.shape[0]:
        # the anchors, which copies need not share, set on every particle
        pi, ti = np.nonzero(sa.assoc >= 0)
        anchor = anchor.copy()
        anchor[pi, ti] = zz[sa.assoc[pi, ti]]
    ess = effective_sample_size(logw)
    if moments and (reference is None or params.align_reference == "best"):
        reference = tab_m[slot[int(np.argmax(logw))]]
    prune_to: IntArray | None = None
    exact = (_exact_mode(loglik, gate, inverse_s, ps.log_weight, log_extra, pd,
                         clutter_density, allowed)
             if params.report == "exact" else None)
    if exact is not None:
        best, mode_mass = exact
    elif params.report != "marginal":
        # the joint hypothesis with the most weight among the particles' draws:
        # per-target marginals can combine into an assignment no particle holds
        if direct:
            # few possible hypotheses: the weights summed per code directly (a
            # bincount adds them particle by particle, as on unique's inverse),
            # the first code of the largest mass decoded (argmax: the lowest, as
            # among unique's sorted codes)
            mass = np.bincount(code, weights=np.exp(logw))
            c = int(mass.argmax())
            best = np.array([(c // width**t) % width - 1 for t in range(n_t)], dtype=np.int64)
        elif n_t * np.log2(max(width, 2)) < 62:
            # each hypothesis as one integer: a 1-D unique is far cheaper than axis=0
            code = (sa.assoc + 1) @ (width ** np.arange(n_t, dtype=np.int64))
            ucode, first, inv = np.unique(code, return_index=True, return_inverse=True)
            mass = np.bincount(inv.reshape(-1), weights=np.exp(logw), minlength=ucode.size)
            best = sa.assoc[first[int(np.argmax(mass))]].astype(np.int64)
        else:
            uniq, inv = np.unique(sa.assoc, axis=0, return_inverse=True)
            mass = np.bincount(inv.reshape(-1), weights=np.exp(logw), minlength=uniq.shape[0])
            best = uniq[int(np.argmax(mass))].astype(np.int64)
        mode_mass = float(mass.max())
    else:
        best = map_assignment(marginal)
        mode_mass = 1.0
    if fallback is not None and mode_mass < params.override_mass:
        fb = np.asarray(fallback, dtype=np.int64)
        if fb.shape == best.shape:
            best = fb
    prune_to = best
    consistent = None
    if params.estimate == "map_consistent":
        # per target, only the particles whose hypothesis agrees with the MAP
        consistent = _consistent_moments(
            ParticleSet(tab_m.take(slot, axis=0), tab_P.take(slot, axis=0), logw, int(stamp_ns),
                        anchor), sa.assoc, best)
    if prune_to is not None and params.prune < 1.0:
        # condition the particles on what the tracker is told: hypotheses that
        # disagree with the reported association keep a fraction of their
        # weight, so the particles cannot drift away from the reported tracks
        agree = (sa.assoc == prune_to[None, :]).all(axis=1)
        if agree.any():
            logw = logw + np.where(agree, 0.0, np.log(max(params.prune, 1e-300)))
            logw = logw - (np.max(logw) + np.log(np.sum(np.exp(logw - np.max(logw)))))
            ess = effective_sample_size(logw)
    resampled = ess < params.resample_threshold * n_p
    if resampled:
        # the draws' slots: the kept set is laid out once
        idx = systematic_resample(np.exp(logw), rng)
        slot, logw = slot.take(idx, axis=0), np.full(n_p, -np.log(n_p))
        anchor = None if anchor is None else anchor.take(idx, axis=0)
        distinct = (None if distinct is None
                    else _classes(distinct[1].take(idx), distinct[0].size))
    upd = ParticleSet(tab_m.take(slot, axis=0), tab_P.take(slot, axis=0), logw, int(stamp_ns),
                      anchor, distinct)
    if consistent is not None:
        mean, cov = consistent
    elif not moments:
        mean, cov = _nan((n_t, 4)), _nan((n_t, 4, 4))
    else:
        # the moments of the set that is kept, so that the tracker's Gaussian and
        # the particles stay one belief between steps
        # (reference is set: moments is True here)
        perm = (align_to(upd, reference) if params.align_estimate and reference is not None
                else None)
        mean, cov = collapse(upd, perm)
    return GroupStep(upd, best, mean, cov, ess, bool(resampled), marginal, mode_mass)


def _particle_coherency(anchor: FloatArray, z: FloatArray, base: FloatArray | None,
                        log_coherency: LogCoherency) -> FloatArray:
    """``base`` (T, M) plus each particle's ``ln Z_coherency`` from its own anchors: (P, T, M).

    The anchors of one target take few distinct values over the particles
    (the feet it was given), so the line integrals are evaluated once per
    distinct (anchor, measurement) pair.  The distinct anchors are those of
    a per-target ``np.unique`` of ``x + iy`` (sorted by target, ``x``, ``y``),
    found for all targets with one sort.
    """
    lc, inv, _ = _anchor_lines(anchor, z, base, log_coherency)
    Pn, T = anchor.shape[0], anchor.shape[1]
    out: FloatArray = lc[inv.reshape(-1)].reshape(Pn, T, z.shape[0])
    if base is not None:
        out = out + np.asarray(base, dtype=np.float64)[None]
    return out


def _anchor_lines(anchor: FloatArray, z: FloatArray, base: FloatArray | None,
                  log_coherency: LogCoherency) -> tuple[FloatArray, IntArray, IntArray]:
    """The line integrals of :func:`_particle_coherency` per distinct anchor.

    Returns ``lc (U, M)`` (``ln Z_coherency`` from each distinct anchor to each
    measurement; 0 where ``base`` is ``-inf``), ``inv (P, T)`` (each
    particle's anchor of each target, into ``lc``'s rows, which are sorted by
    target) and ``count (T,)`` (the distinct anchors of each target).
    """
    Pn, T = anchor.shape[0], anchor.shape[1]
    M = z.shape[0]
    key = (anchor[:, :, 0] + 1j * anchor[:, :, 1]).T.reshape(-1)     # (T·P,) target-major
    owner_all = np.repeat(np.arange(T), Pn)
    order = np.lexsort((key.imag, key.real, owner_all))
    ks, os_ = key.take(order), owner_all.take(order)
    new = np.empty(T * Pn, dtype=bool)
    new[0] = True
    np.not_equal(ks[1:], ks[:-1], out=new[1:])
    new[1:] |= os_[1:] != os_[:-1]
    uniq = np.stack([ks.real[new], ks.imag[new]], axis=1)            # (U, 2)
    slot = np.empty(T * Pn, dtype=np.int64)
    slot[order] = np.cumsum(new) - 1
    inv = slot.reshape(T, Pn).T                                      # (P, T) into uniq
    U = uniq.shape[0]
    start, end = np.repeat(uniq, M, axis=0), np.tile(z, (U, 1))      # (U·M, 2)
    need = None
    if base is not None:
        # a pair outside the gate has base −inf and stays −inf whatever its
        # coherency: only the gated pairs need the line integral
        owner = os_[new]                                                 # (U,) target
        need = np.isfinite(np.asarray(base, dtype=np.float64)[owner]).reshape(-1)
    if need is None or need.all():
        lc = np.asarray(log_coherency(start, end), dtype=np.float64).reshape(U, M)
    else:
        flat = np.zeros(U * M)
        if need.any():
            # the longest line of the full batch stays in it: every line is
            # padded to the batch's longest, and the padded length decides
            # how numpy sums a line's log intensities (so no bit changes)
            need[int(np.argmax(np.hypot(*(end - start).T)))] = True
            flat[need] = np.asarray(log_coherency(start[need], end[need]), dtype=np.float64)
        lc = flat.reshape(U, M)
    return lc, inv, np.bincount(os_[new], minlength=T)


def _coherency_rows(anchor: FloatArray, z: FloatArray, base: FloatArray | None,
                    log_coherency: LogCoherency, rows: IntArray
                    ) -> tuple[IntArray, IntArray, FloatArray]:
    """:func:`_particle_coherency` once per distinct (Gaussian row, anchors) particle.

    ``rows (P,)``: each particle's distinct Gaussians.  Returns ``first (C,)``
    (one particle of each class), ``inverse (P,)`` (each particle's class) and
    the classes' terms ``(C, T, M)`` — particle ``p``'s are class
    ``inverse[p]``'s, bit for bit: particles with one row and one anchor per
    target are one sampling problem, and a set holds a few.
    """
    lc, inv, count = _anchor_lines(anchor, z, base, log_coherency)
    Pn, T = inv.shape
    # a class as mixed-radix digits: the row, then each target's anchor among
    # its own (the last target's digit the lowest)
    weight = [1] * T
    for t in range(T - 2, -1, -1):
        weight[t] = weight[t + 1] * int(count[t + 1])
    per_row = weight[0] * int(count[0])
    span = (int(rows.max()) + 1) * per_row
    if span < 2**62:
        label = rows * per_row + (inv - (np.cumsum(count) - count)) @ np.array(weight)
        first, inverse = _classes(label, span)
    else:
        # (too many combinations for one integer: a class per particle)
        first = inverse = np.arange(Pn)
    out: FloatArray = lc.take(inv.take(first, axis=0).reshape(-1), axis=0).reshape(
        first.size, T, z.shape[0])
    if base is not None:
        out = out + np.asarray(base, dtype=np.float64)[None]
    return first, inverse, out


def _consistent_moments(ps: ParticleSet, assoc: IntArray, best: IntArray
                        ) -> tuple[FloatArray, FloatArray]:
    """Per target, weighted moments over the particles whose choice equals ``best``."""
    W = ps.weights[:, None] * (assoc == best[None, :])          # (P, T)
    tot = W.sum(axis=0)
    W = np.where(tot[None, :] > 0, W / np.maximum(tot, 1e-300)[None, :], ps.weights[:, None])
    mbar = np.einsum("pt,pti->ti", W, ps.mean)
    d = ps.mean - mbar[None]
    cov = np.einsum("pt,ptij->tij", W, ps.cov) + np.einsum("pt,pti,ptj->tij", W, d, d)
    return mbar, 0.5 * (cov + np.swapaxes(cov, -1, -2))


_NONE = np.full(1, -1, dtype=np.int64)


class _Observed(NamedTuple):
    """A particle set that :meth:`JointAssociation.observe` updates."""

    dt: float                   # from the set's stamp to the measurements'
    key: tuple[int, ...]
    ps: ParticleSet
    first: IntArray             # its distinct particles (``ParticleSet.distinct``)
    inverse: IntArray
    cols: list[int]             # the observed targets' columns in the set
    rows: list[int]             # their rows in the measurements


@dataclass(frozen=True, eq=False)
class JointResult:
    """What :meth:`JointAssociation.step` decided for the targets it handled.

    Attributes
    ----------
    labels : (T,) int ndarray
        Component of each target in the correlation graph.
    joint : (T,) bool ndarray
        True for targets in a component of ≥ 2 (handled here); the rest are
        left for the independent path.
    assoc : (T,) int ndarray
        For joint targets the measurement they took (``-1`` none); ``-2`` for
        targets left to the independent path.
    mean : (T, 4) ndarray
        Posterior means of joint targets; the input prediction elsewhere
        (and, after a step with ``defer_update``, on the ``kalman`` rows).
    cov : (T, 4, 4) ndarray
    taken : (M,) bool ndarray
        Measurements taken by joint targets (not available to the others).
    n_groups : int
        Components of size ≥ 2 this step.
    kalman : (T,) bool ndarray, optional
        Joint targets whose posterior is the Kalman update of their prediction
        with ``assoc`` (their prediction for ``-1``); the other joint targets
        hold their particles' moments.
    """

    labels: IntArray
    joint: BoolArray
    assoc: IntArray
    mean: FloatArray
    cov: FloatArray
    taken: BoolArray
    n_groups: int
    kalman: BoolArray | None = None


@dataclass(eq=False)
class JointAssociation:
    """RBMC-DAF for every correlated group, across steps (the stateful part).

    Holds one :class:`ParticleSet` per group, keyed by the sorted tuple of its
    members' track ids.  The caller (the tracker) holds each target's
    collapsed Gaussian, predicts it every frame, and writes back the means and
    covariances this returns.

    Parameters
    ----------
    params : RBMCDAFParams
    graph : GraphParams
    rng : numpy.random.Generator
    """

    params: RBMCDAFParams = field(default_factory=RBMCDAFParams)
    graph: GraphParams = field(default_factory=GraphParams)
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    sets: dict[tuple[int, ...], ParticleSet] = field(default_factory=dict)
    _returned: dict[tuple[int, ...], FloatArray] = field(default_factory=dict, repr=False)
    _pending: list[tuple[tuple[int, ...], IntArray]] = field(default_factory=list, repr=False)

    def step(self, ids: ArrayLike, mean: ArrayLike, cov: ArrayLike, stamp_ns: int,
             z: ArrayLike, R: ArrayLike, *, q: float,
             log_extra: FloatArray | None = None,
             p_detect: FloatArray | float | None = None,
             clutter_density: float = 1e-2,
             gated: BoolArray | None = None,
             prior_mean: FloatArray | None = None,
             claims: IntArray | None = None,
             anchor: FloatArray | None = None,
             coherency_term: FloatArray | None = None,
             log_coherency: LogCoherency | None = None,
             defer_update: bool = False,
             log_gauss: FloatArray | None = None) -> JointResult:
        """Build the correlation graph and run RBMC-DAF on every group of ≥ 2.

        Parameters
        ----------
        ids : (T,) int ndarray
            Track ids (stable keys of the groups).
        mean : (T, 4) ndarray
            The tracker's predicted means at ``stamp_ns``.
        cov : (T, 4, 4) ndarray
            Its predicted covariances.
        stamp_ns : int
        z : (M, 2) ndarray
            This step's measurements.
        R : (M, 2, 2) or (T, M, 2, 2) ndarray
        q : float
            Process noise spectral density.
        log_extra : (T, M) ndarray, optional
            ``ln Z_coherency`` etc.
        p_detect : float or (T,) ndarray, optional
        clutter_density : float
        gated : (T, M) bool ndarray, optional
            The caller's gate on the predicted Gaussians (default: squared
            Mahalanobis distance below ``params.gate_chi2``).  It decides the
            graph's shared-measurement links and which measurements a group
            is offered; each particle is gated again on its own Gaussians.
        prior_mean : (T, 4) ndarray, optional
            The caller's posteriors of the previous step.  A group whose
            members' posteriors are not the ones this returned last time (the
            caller changed them, e.g. a standing person's keep-alive update)
            is rebuilt from the caller's Gaussians instead of trusting stale
            particles.
        claims : (T,) int ndarray, optional
            A preliminary assignment of every target (e.g. the independent
            MAP, ``-1`` none).  Measurements it gives to targets that end up
            alone in the graph are not offered to the groups: without
            shared-measurement links a singleton may gate a group's
            measurement, and the one that explains it best should keep it.
        anchor : (T, 2) ndarray, optional
            Each target's last foot (start of its coherency line).
        coherency_term : (T, M) ndarray, optional
            The part of ``log_extra`` that is ``ln Z_coherency`` from
            ``anchor``.
        log_coherency : callable, optional
            ``log_coherency(start (K, 2), end (K, 2)) -> (K,)``.  With all three,
            particles carry their own anchors and each particle's coherency
            replaces ``coherency_term`` ([C] eq. 16 per hypothesis).
        defer_update : bool
            Leave the Kalman updates of the ``JointResult.kalman`` rows to the
            caller, who updates them (with the same numbers) together with its
            other targets and then hands the posterior means to :meth:`settle`
            (default False: done here).
        log_gauss : (T, M) ndarray, optional
            ``ln N(z_m; H x_t, H P Hᵀ + R_tm)`` of the gated pairs (any value
            elsewhere), when the caller's gate computed it with the same
            numbers (:func:`crowdscan.tracking.association.gate`): the
            one-to-one shortcut reads it instead of evaluating it again.

        Returns
        -------
        JointResult

        Notes
        -----
        Groups are processed largest first; a measurement taken by an
        earlier group's best hypothesis is not offered to later groups (only
        possible when ``max_group`` split a component).  A group whose
        members gate no measurement is left untouched (lazy prediction, see
        the module docstring).
        """
        id_arr = np.asarray(ids, dtype=np.int64).reshape(-1)
        if prior_mean is not None:
            prior_mean = np.asarray(prior_mean, dtype=np.float64).reshape(-1, 4)
        m = np.asarray(mean, dtype=np.float64).reshape(-1, 4)
        P = np.asarray(cov, dtype=np.float64).reshape(-1, 4, 4)
        zz = np.asarray(z, dtype=np.float64).reshape(-1, 2)
        T, M = m.shape[0], zz.shape[0]
        Rb = _as_shape(R, (T, M, 2, 2))
        pd_all = _as_shape(self.params.p_detect if p_detect is None else p_detect, (T,))
        if gated is not None:
            gated = np.asarray(gated, dtype=bool).reshape(T, M)
        elif M:
            d2 = kalman.mahalanobis2(m[:, None, :], P[:, None], zz[None], Rb)
            gated = d2 < self.params.gate_chi2
            if log_extra is not None:
                gated &= np.isfinite(np.asarray(log_extra))
        else:
            gated = np.zeros((T, 0), dtype=bool)
        # the bookkeeping below walks Python lists and sets: a frame has a few
        # gated pairs, a handful of groups and a few dozen targets, and each numpy
        # call on its (T, M) masks cost more than the walk
        label_list, comps = partition(m, P, self.graph, gated)
        labels = np.array(label_list, dtype=np.int64)
        members = [c for c in comps if len(c) >= 2]
        joint_l = [len(comps[lab]) >= 2 for lab in label_list]
        joint = np.array(joint_l, dtype=bool)
        out_assoc = np.full(T, -2, dtype=np.int64)
        out_assoc[joint] = -1
        kalman_t = joint.copy()
        out_m, out_P = m.copy(), P.copy()
        # the gated measurements of each target, ascending (row-major pairs)
        row_js: dict[int, list[int]] = {}
        pt, pj = gated.nonzero()
        for t, j in zip(pt.tolist(), pj.tolist(), strict=True):
            row_js.setdefault(t, []).append(j)
        c = None if claims is None else np.asarray(claims, dtype=np.int64).reshape(T)
        reserved: set[int] = set()
        if c is not None and M:
            reserved = {x for x, jt in zip(c.tolist(), joint_l, strict=True) if x >= 0 and not jt}
        taken: set[int] = set()
        id_list = id_arr.tolist()
        # a group none of whose members gates a measurement or has particles (or
        # could inherit them) only gets "none" (set just above): most groups of a
        # frame; skipping them saves the loop's per-group work
        in_set: set[int] = set()
        unchanged = None
        if self.sets:
            row_of = dict(zip(id_list, range(T), strict=True))
            in_set = {row_of[i] for key in self.sets for i in key if i in row_of}
            # the sets whose members' posteriors are the ones returned last time,
            # for every set at once (one comparison per group was most of the
            # loop's work on the groups that only keep their particles)
            if prior_mean is not None:
                unchanged = self._unchanged(row_of, prior_mean)
        upd_rows: list[int] = []
        upd_cols: list[int] = []
        # one batch for every group that is no joint problem (most groups of a
        # frame): no member has particles, each member gates at most one free
        # measurement and each of those is gated by no other joint target.  The
        # loop below would only have taken each such pair when its posterior odds
        # beat "none" (the one-to-one case of skip_unambiguous); its measurements
        # are no other group's, so the order of the groups cannot matter and no
        # random number is drawn.  The loop then visits only the other groups
        # (the labels in ``hard``).
        hard: set[int] | None = None
        if M and self.params.skip_unambiguous and not self.params.inherit:
            gf = [(t, j) for t, js in row_js.items() if joint_l[t]
                  for j in js if j not in reserved]
            hard = {label_list[t] for t in in_set}
            # the rows with two free measurements, the measurements of two rows
            seen_t: set[int] = set()
            seen_j: set[int] = set()
            multi: set[int] = set()
            shared: set[int] = set()
            for t, j in gf:
                (multi if t in seen_t else seen_t).add(t)
                (shared if j in seen_j else seen_j).add(j)
            hard.update(label_list[t] for t, j in gf if t in multi or j in shared)
            easy = [(t, j) for t, j in gf if label_list[t] not in hard]
            if easy:
                self._one_to_one(easy, m, P, zz, Rb, log_extra, pd_all, clutter_density,
                                 log_gauss, out_assoc, taken, upd_rows, upd_cols)
        # largest first (a stable sort, as before)
        order = sorted(range(len(members)), key=lambda k: -len(members[k]))
        live: dict[tuple[int, ...], ParticleSet] = {}
        returned: dict[tuple[int, ...], FloatArray] = {}
        # the particles' moments are reported only with estimate = "mean"
        moments = self.params.estimate == "mean"
        pending: list[tuple[tuple[int, ...], IntArray]] = []
        # groups that keep their particles untouched: their means are gathered
        # after the loop in one call
        kept: list[tuple[tuple[int, ...], list[int]]] = []
        for gl in (members[k] for k in order):
            if hard is not None and label_list[gl[0]] not in hard:
                continue
            if not any(t in row_js or t in in_set for t in gl):
                continue
            # sorted ids make the key independent of the caller's track order
            gl.sort(key=id_list.__getitem__)
            key = tuple(id_list[i] for i in gl)
            ps = self.sets.get(key)
            if ps is not None and unchanged is not None and key not in unchanged:
                ps = None
            if ps is None and self.params.inherit:
                ps = self._inherit(key, m[gl], P[gl], stamp_ns, q,
                                   None if prior_mean is None else prior_mean[gl],
                                   None if anchor is None else np.asarray(anchor)[gl])
            # the members' gated measurements still free (not reserved, not taken
            # by an earlier group), row by row in the group's order
            sub = [(t, j) for t in gl for j in row_js.get(t, ())
                   if j not in reserved and j not in taken]
            if not sub:
                # a group without particles yet gets them when a measurement
                # comes: until then they would all equal the tracker's Gaussians
                if ps is not None:
                    live[key] = ps
                    kept.append((key, gl))
                continue
            sel_l = sorted({j for _, j in sub})
            # one-to-one (no measurement twice, no member twice): no joint problem
            if (ps is None and self.params.skip_unambiguous and len(sel_l) == len(sub)
                    and len({t for t, _ in sub}) == len(sub)):
                self._one_to_one(sub, m, P, zz, Rb, log_extra, pd_all, clutter_density,
                                 log_gauss, out_assoc, taken, upd_rows, upd_cols)
                continue
            g = np.array(gl, dtype=np.int64)
            sel = np.array(sel_l, dtype=np.int64)
            # (rows g, columns sel): one gather each
            gsel = (g[:, None], sel)
            extra = None if log_extra is None else np.asarray(log_extra)[gsel]
            mg = m[g]
            per_particle = (anchor is not None and coherency_term is not None
                            and log_coherency is not None and extra is not None)
            if ps is None:
                ps = init_particles(mg, P[g], self.params.particles_for(g.size), stamp_ns,
                                    np.asarray(anchor)[g] if per_particle else None)
            fb_local = None
            if c is not None and self.params.prune < 1.0:
                ca = c[g]
                pos = np.full(M, -1, dtype=np.int64)
                pos[sel] = np.arange(sel.size)
                loc = np.where(ca >= 0, pos[np.maximum(ca, 0)], -1)
                if not ((ca >= 0) & (loc < 0)).any():
                    fb_local = loc
            step_coherency = None
            if per_particle and ps.anchor is not None and extra is not None:
                # each particle's coherency from its own anchors replaces the term
                # from the tracker's
                assert coherency_term is not None
                extra = extra - np.asarray(coherency_term)[gsel]
                step_coherency = log_coherency
            res = rbmcdaf_step(ps, stamp_ns, zz[sel], Rb[gsel], q=q,
                               rng=self.rng, params=self.params, log_extra=extra,
                               p_detect=pd_all[g], clutter_density=clutter_density,
                               log_coherency=step_coherency, reference=mg,
                               fallback=fb_local, moments=moments)
            live[key] = res.particles
            # local → global measurement indices; -1 (none) picks the appended -1
            a = np.concatenate((sel, _NONE))[res.assoc]
            fallback = False
            if res.mode_mass < self.params.override_mass and c is not None:
                # the particles are not sure: keep the independent path's decision
                # (its Kalman update exactly); they overrule it only with
                # evidence gathered over steps (a crossing's velocities, a
                # coherent stride), not on one step's coin toss
                ca = c[g]
                if not any(x in taken for x in ca.tolist() if x >= 0):
                    a, fallback = ca, True
            out_assoc[g] = a
            hits = [(t, x) for t, x in zip(gl, a.tolist(), strict=True) if x >= 0]
            taken.update(x for _, x in hits)
            if fallback or self.params.estimate == "map_kalman":
                # the particles settle who took which foot; the reported Gaussian
                # is the Kalman filter of that decision (no mixture spread)
                # (all groups' Kalman updates are one batch after the loop: row by
                # row the same numbers; later groups read only the inputs)
                upd_rows += [t for t, _ in hits]
                upd_cols += [x for _, x in hits]
                pending.append((key, g))
            else:
                out_m[g], out_P[g] = res.mean, res.cov
                returned[key] = res.mean
                kalman_t[g] = False
        if kept:
            rows_kept = m.take([i for _, gl in kept for i in gl], axis=0)
            end = 0
            for key, gl in kept:
                returned[key] = rows_kept[end:end + len(gl)]
                end += len(gl)
        # sets of groups that dissolved are dropped: their members already hold
        # the moment-matched Gaussians the last step returned
        self.sets = live
        self._returned = returned
        self._pending = pending
        taken_arr = np.zeros(M, dtype=bool)
        taken_arr[list(taken)] = True
        result = JointResult(labels, joint, out_assoc, out_m, out_P, taken_arr, len(members),
                             kalman_t)
        if defer_update:
            return result
        if upd_rows:
            rows, cols_ = np.array(upd_rows, dtype=np.int64), np.array(upd_cols, dtype=np.int64)
            out_m[rows], out_P[rows] = kalman.update(m[rows], P[rows], zz[cols_],
                                                     Rb[rows, cols_])
        self.settle(out_m)
        return result

    def _unchanged(self, row_of: dict[int, int], prior_mean: FloatArray
                   ) -> set[tuple[int, ...]]:
        """The keys of :attr:`sets` whose members are all present (rows ``row_of``)
        with ``prior_mean (T, 4)`` within 1e-9 of what the last step returned."""
        keys: list[tuple[int, ...]] = []
        rows: list[int] = []
        starts: list[int] = []
        before: list[FloatArray] = []
        for key in self.sets:
            b = self._returned.get(key)
            rk = [row_of.get(i, -1) for i in key]
            if b is not None and -1 not in rk:
                keys.append(key)
                starts.append(len(rows))
                rows += rk
                before.append(b)
        if not keys:
            return set()
        dev = np.abs(prior_mean.take(rows, axis=0) - np.concatenate(before)).ravel()
        # each set's largest deviation over its rows' four components; a NaN
        # deviation counts as unchanged, as ``max > 1e-9`` is False for it
        worst: list[float] = np.maximum.reduceat(dev, [4 * s for s in starts]).tolist()
        return {k for k, w in zip(keys, worst, strict=True) if not w > 1e-9}

    def settle(self, mean: ArrayLike) -> None:
        """Remember the posterior means of the last :meth:`step`'s Kalman-updated groups.

        ``mean (T, 4)``: every target of that step, in its order.  The next
        step compares its ``prior_mean`` with them to tell whether the caller
        changed a group's Gaussians.  :meth:`step` calls it itself unless
        ``defer_update``.
        """
        mm = np.asarray(mean, dtype=np.float64).reshape(-1, 4)
        for key, g in self._pending:
            self._returned[key] = mm[g]
        self._pending = []

    def observe(self, ids: ArrayLike, z: ArrayLike, R: ArrayLike, *, lead: float, q: float,
                stamp_ns: int, mean: ArrayLike, cov: ArrayLike
                ) -> tuple[FloatArray, FloatArray]:
        """Condition the caller's Gaussians and every group's particles on measurements
        of known origin.

        ``z[k]`` measures the body centre of target ``ids[k]`` — the state
        moved back by ``lead`` seconds (exact: a linear map without process
        noise).  Each particle's Gaussian of that target gets the Kalman
        update — in the particles in which that target is the one nearest to
        the body centre (each hypothesis splits the points by nearest target,
        as the caller did with its estimates); the weights do not change.
        The measurement's origin was decided from the caller's collapsed
        estimates (the body points are split by the nearest track), so it is
        no independent evidence about the labelling: weighting the particles
        by its likelihood counted the caller's decision again and, measured,
        lost people (one scanner at 10 Hz: MOTA 0.87 → 0.68).  The
        nearest-target rule, against updating every particle: two scanners at
        40 Hz MOTA 0.86 → 0.92, ``hall`` seed 2 13 → 11 ID switches.
        ``mean[k], cov[k]`` are the caller's Gaussian of ``ids[k]``; their
        update (:func:`kalman.update_lagged`) is returned — ``(K, 4)`` means and
        ``(K, 4, 4)`` covariances — and its means are what the next
        :meth:`step` compares with.  The caller's rows and the particles' take
        their Kalman updates in one batch (row by row the same numbers).
        """
        mm = np.asarray(mean, dtype=np.float64).reshape(-1, 4)
        cc = np.asarray(cov, dtype=np.float64).reshape(-1, 4, 4)
        zz = np.asarray(z, dtype=np.float64).reshape(-1, 2)
        RR = np.asarray(R, dtype=np.float64).reshape(-1, 2, 2)
        if not self.sets:
            return kalman.update_lagged(mm, cc, zz, RR, lead)
        id_list = np.asarray(ids, dtype=np.int64).reshape(-1).tolist()
        row_of = {i: k for k, i in enumerate(id_list)}
        # One batch over all observed sets: the distinct particles of every set
        # (exact, see _distinct_particles) stacked as one table of Gaussian rows,
        # sets with equal dt adjacent; the per-set calls were the cost (2.5 sets a
        # frame on hall, a dozen small numpy calls each).  Row by row the same
        # numbers as set by set.
        todo: list[_Observed] = []
        for key, ps in self.sets.items():  # a loop over groups: bookkeeping only
            cols = [j for j, i in enumerate(key) if i in row_of]
            if cols:
                dt = max(0.0, (int(stamp_ns) - ps.stamp_ns) / NS_PER_S)
                first, inverse = _distinct_of(ps)
                todo.append(_Observed(dt, key, ps, first, inverse, cols,
                                      [row_of[key[j]] for j in cols]))
        if not todo:
            return kalman.update_lagged(mm, cc, zz, RR, lead)
        todo.sort(key=lambda o: o.dt)            # stable: equal dt stay in set order
        tm = np.concatenate([o.ps.mean[o.first].reshape(-1, 4) for o in todo])
        tc = np.concatenate([o.ps.cov[o.first].reshape(-1, 4, 4) for o in todo])
        n_rows = [o.first.size * o.ps.n_targets for o in todo]
        ends = list(itertools.accumulate(n_rows))
        # the same prediction as predict_particles, one call per distinct dt
        start = 0
        for dt, run in itertools.groupby(zip(todo, ends, strict=True), key=lambda x: x[0].dt):
            end = list(run)[-1][1]
            if dt != 0.0:
                tm[start:end], tc[start:end] = kalman.predict(tm[start:end], tc[start:end], dt, q)
            start = end
        # the observed rows: (distinct particle, observed target) of each set, each
        # with the rows of its particle's targets (padded to the widest set with a
        # row of infinite distance) for the nearest-target test
        width = max(o.ps.n_targets for o in todo)
        obs: list[int] = []
        meas: list[int] = []
        col: list[int] = []
        cand: list[list[int]] = []
        for o, end, n in zip(todo, ends, n_rows, strict=True):
            n_t = o.ps.n_targets
            pad = [ends[-1]] * (width - n_t)
            for base in range(end - n, end, n_t):
                targets = list(range(base, base + n_t)) + pad
                for j, r in zip(o.cols, o.rows, strict=True):
                    obs.append(base + j)
                    meas.append(r)
                    col.append(j)
                    cand.append(targets)
        # each particle splits the body points by its own nearest target, as the
        # caller did with its estimates: a particle whose labelling puts another
        # of its targets nearer to the body centre does not give it to this one
        body = tm[:, 0:2] - lead * tm[:, 2:4]
        if any(o.ps.n_targets < width for o in todo):
            body = np.concatenate([body, np.full((1, 2), np.inf)])    # the padding row
        zt = zz[meas]                                                  # (K, 2)
        d2 = np.sum((body[cand] - zt[:, None, :]) ** 2, axis=-1)      # (K, width)
        take = np.argmin(d2, axis=1) == np.array(col)
        if take.any():
            # the body-centre update of the caller's rows and of the particle rows
            # that take it, one batch (three Kalman calls fewer than two batches)
            hit = np.array(obs)[take]
            k = mm.shape[0]
            um, uc = kalman.update_lagged(np.concatenate((mm, tm[hit])),
                                          np.concatenate((cc, tc[hit])),
                                          np.concatenate((zz, zt[take])),
                                          np.concatenate((RR, RR[meas][take])), lead)
            tm[hit], tc[hit] = um[k:], uc[k:]
            post, post_cov = um[:k], uc[:k]
        else:
            post, post_cov = kalman.update_lagged(mm, cc, zz, RR, lead)
        for o, end, n in zip(todo, ends, n_rows, strict=True):
            shape = (o.first.size, o.ps.n_targets)
            self.sets[o.key] = ParticleSet(tm[end - n:end].reshape(*shape, 4)[o.inverse],
                                           tc[end - n:end].reshape(*shape, 4, 4)[o.inverse],
                                           o.ps.log_weight, int(stamp_ns), o.ps.anchor,
                                           (o.first, o.inverse))
            before = self._returned.get(o.key)
            if before is not None:
                before = before.copy()
                before[o.cols] = post[o.rows]
                self._returned[o.key] = before
        return post, post_cov

    def _inherit(self, key: tuple[int, ...], mean: FloatArray, cov: FloatArray, stamp_ns: int,
                 q: float, prior: FloatArray | None, anchor: FloatArray | None
                 ) -> ParticleSet | None:
        """Particles of a group whose membership changed, from its members' old sets.

        Each old set that shares members with ``key`` is predicted to
        ``stamp_ns`` and resampled to the new particle count (in a random
        order, the old sets being independent); the new set takes the shared
        members' columns of it.  Members from no old set (or whose Gaussians
        the caller changed) get the caller's Gaussian in every particle.  So a
        merge or split keeps each member's hypotheses and per-particle anchors
        instead of collapsing them to one Gaussian.  ``None`` when no member
        comes from an old set.
        """
        pos = {tid: k for k, tid in enumerate(key)}
        n = self.params.particles_for(len(key))
        out_m = np.broadcast_to(mean, (n, *mean.shape)).copy()
        out_P = np.broadcast_to(cov, (n, *cov.shape)).copy()
        out_a = None if anchor is None else np.broadcast_to(anchor, (n, *anchor.shape)).copy()
        found = False
        for old_key, ps in self.sets.items():
            shared = [(i, pos[t]) for i, t in enumerate(old_key) if t in pos]
            if not shared:
                continue
            before = self._returned.get(old_key)
            if prior is not None:
                if before is None:
                    continue
                shared = [(i, j) for i, j in shared
                          if float(np.max(np.abs(prior[j] - before[i]))) <= 1e-9]
                if not shared:
                    continue
            src = np.array([i for i, _ in shared], dtype=np.int64)
            dst = np.array([j for _, j in shared], dtype=np.int64)
            pred = predict_particles(ps, stamp_ns, q)
            u = (self.rng.random() + np.arange(n)) / n
            cdf = np.cumsum(pred.weights)
            cdf[-1] = 1.0
            idx = self.rng.permutation(np.searchsorted(cdf, u, side="right"))
            out_m[:, dst] = pred.mean[idx][:, src]
            out_P[:, dst] = pred.cov[idx][:, src]
            if out_a is not None and pred.anchor is not None:
                out_a[:, dst] = pred.anchor[idx][:, src]
            found = True
        if not found:
            return None
        return ParticleSet(out_m, out_P, np.full(n, -np.log(n)), int(stamp_ns), out_a)

    @staticmethod
    def _one_to_one(pairs: list[tuple[int, int]], mean: FloatArray, cov: FloatArray,
                    z: FloatArray, R: FloatArray, log_extra: ArrayLike | None, pd: FloatArray,
                    clutter_density: float, log_gauss: FloatArray | None,
                    assoc: IntArray, taken: set[int], rows: list[int], cols: list[int]
                    ) -> None:
        """Take the ``pairs`` ``(t, j)`` (no conflicts) whose posterior odds beat "none".

        ``mean (T, 4)``, ``cov (T, 4, 4)``, ``z (M, 2)``, ``R (T, M, 2, 2)``, ``pd (T,)``
        are the whole problem's; ``log_extra (T, M)`` the further log-likelihood terms;
        ``log_gauss (T, M)`` the Gaussian log-likelihoods when known.  Each accepted
        pair is written to ``assoc[t] = j``, added to ``taken`` and appended to
        ``rows`` / ``cols`` (the Kalman updates to make).
        """
        t = np.array([p[0] for p in pairs], dtype=np.int64)
        j = np.array([p[1] for p in pairs], dtype=np.int64)
        if log_gauss is None:
            ll = kalman.log_likelihood(mean[t], cov[t], z[j], R[t, j])
        else:
            ll = log_gauss[t, j]
        pt = pd[t]
        odds = ll + np.log(pt) - np.log1p(-pt) - np.log(clutter_density)
        if log_extra is not None:
            odds = odds + np.asarray(log_extra)[t, j]
        ok = odds > 0.0
        if ok.any():
            t, j = t[ok], j[ok]
            assoc[t] = j
            tl, jl = t.tolist(), j.tolist()
            taken.update(jl)
            rows += tl
            cols += jl


class RBMCDAF:
    """The tracker's association strategy: RBMC-DAF for groups, independent MAP for the rest.

    Implements :class:`crowdscan.tracking.association.AssociationStrategy`.
    Each step: gate and score all pairs exactly as the independent strategy
    does (Mahalanobis and Euclidean gates, ``Z_position``, ``Z_coherency``,
    existence, ``P_D``, clutter); build the correlation graph on the predicted
    targets (:mod:`crowdscan.tracking.graph`); run :class:`JointAssociation`
    on every component of ≥ 2; the remaining targets keep their part of the
    independent MAP assignment of all targets ([C] §6.2) — the measurements it
    gives them are withheld from the groups, so the two never conflict.

    Parameters
    ----------
    params : RBMCDAFParams
    graph : GraphParams
    rng : numpy.random.Generator
        The only source of randomness (seeded runs are reproducible).

    Notes
    -----
    ``params.gate_chi2`` is replaced by the problem's ``gate_d2`` so both
    paths gate alike; everything in the independent path's log odds besides
    ``Z_position``, ``P_D`` and ``λ`` (``Z_coherency``, the measurement's
    existence, the scorer's normalisation of coherency) enters the sampling
    as ``log_extra``, so that fresh particles weigh each pair exactly as the
    independent path does.  The strategy keeps a clock advanced by
    the largest ``problem.dt`` of each call (every track is stepped each
    frame), which dates the groups' lazily predicted particles.
    """

    def __init__(self, params: RBMCDAFParams | None = None, graph: GraphParams | None = None,
                 rng: np.random.Generator | None = None) -> None:
        self.params = params if params is not None else RBMCDAFParams()
        self.graph = graph if graph is not None else GraphParams()
        self._seed_rng = rng if rng is not None else np.random.default_rng(0)
        self.joint = JointAssociation(self.params, self.graph, self._seed_rng)
        self._clock_ns = 0
        self._last: tuple[JointResult, FloatArray, FloatArray] | None = None

    @property
    def last(self) -> JointResult | None:
        """The last :meth:`associate`'s :class:`JointResult` (posteriors of the joint targets).

        Built when asked: the step deferred its Kalman updates to
        :meth:`associate`, whose posteriors are kept with it.
        """
        if self._last is None:
            return None
        jr, mean, cov = self._last
        joint = jr.joint[:, None]
        return dataclasses.replace(jr, mean=np.where(joint, mean, jr.mean),
                                   cov=np.where(joint[:, :, None], cov, jr.cov))

    def reset(self) -> None:
        """Forget every group's particles (the rng stream continues)."""
        self.joint.sets = {}
        self.joint._returned = {}
        self.joint._pending = []
        self._clock_ns = 0
        self._last = None

    def observe(self, ids: IntArray, z: FloatArray, R: FloatArray, *, lead: float, q: float,
                mean: FloatArray, cov: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The tracks' and the groups' particles' body-centre updates (see
        :meth:`JointAssociation.observe`)."""
        return self.joint.observe(ids, z, R, lead=lead, q=q, stamp_ns=self._clock_ns,
                                  mean=mean, cov=cov)

    def associate(self, problem: AssociationProblem) -> AssociationResult:
        """Joint association for groups, independent MAP for singletons."""
        n, m = problem.n_targets, problem.n_measurements
        if n:
            dt = float(problem.dt.max())
            if math.isfinite(dt) and dt > 0.0:
                self._clock_ns += round(dt * NS_PER_S)
        pairs = gate(problem)
        gated = np.zeros((n, m), dtype=bool)
        gated[pairs.rows, pairs.cols] = True
        # Everything in the independent path's log odds except the Gaussian and
        # the P_D / clutter terms the sampler adds itself (coherency, existence,
        # any normalisation the scorer applies): with fresh particles the joint
        # path then weighs each pair exactly as the independent one does.
        # np.clip as its two ufuncs: the same values, a third of the overhead
        pd = np.minimum(np.maximum(problem.p_detect, 1e-9), 1.0 - 1e-9)
        clutter = max(problem.clutter, 1e-300)
        extra = np.full((n, m), -np.inf)
        pr = pd[pairs.rows]
        extra[pairs.rows, pairs.cols] = (pairs.log_ratio - pairs.log_position - np.log(pr)
                                         + np.log1p(-pr) + np.log(clutter))
        R = problem.R_meas[None, :, :, :] + problem.R_target[:, None, :, :]
        params = self.params
        if params.gate_chi2 != problem.gate_d2:
            params = dataclasses.replace(params, gate_chi2=float(problem.gate_d2))
            self.joint.params = params
        claims = assign_max_ratio(pairs, n, m)
        log_gauss = np.zeros((n, m))
        log_gauss[pairs.rows, pairs.cols] = pairs.log_position
        coh_term = None
        log_coh: LogCoherency | None = None
        if problem.coherency is not None and self.params.particle_coherency:
            coh_term = np.zeros((n, m))
            coh_term[pairs.rows, pairs.cols] = pairs.log_coherency
            fn, floor = problem.coherency, problem.coherency_floor

            def log_coh(start: FloatArray, end: FloatArray) -> FloatArray:
                return lc_of(fn, start, end, floor)

        jr = self.joint.step(problem.ids, problem.mean, problem.cov, self._clock_ns,
                             problem.z, R, q=problem.q, log_extra=extra, p_detect=pd,
                             clutter_density=clutter, gated=gated,
                             prior_mean=problem.prior_mean, claims=claims,
                             anchor=problem.anchor, coherency_term=coh_term,
                             log_coherency=log_coh, defer_update=True, log_gauss=log_gauss)
        # singletons keep their part of the independent MAP assignment: groups
        # were not offered the measurements it gives them
        assigned = np.where(jr.joint, jr.assoc, claims)
        # one Kalman update for every assigned target, the groups' included (the
        # step deferred its own: the same rows and numbers, one call fewer)
        res = result_from_assignment(problem, pairs, assigned)
        mean, cov = res.mean, res.cov       # fresh arrays of this call (result_from_assignment)
        assert jr.kalman is not None
        own = jr.joint & ~jr.kalman
        if own.any():
            mean[own], cov[own] = jr.mean[own], jr.cov[own]
        self.joint.settle(mean)
        # copies: the caller owns (and may later change) the arrays it is given
        self._last = (jr, mean.copy(), cov.copy())
        return AssociationResult(assigned, mean, cov, res.log_ratio, res.log_coherency,
                                 res.log_position)
