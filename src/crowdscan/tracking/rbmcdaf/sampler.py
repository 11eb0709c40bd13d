"""The sequential sampling of one association hypothesis per particle ([C] eq. 23).

Each particle's targets choose in turn (in the particle's own random order),
each among its gated measurements not taken by the targets before it, or
none, with probability ∝ the Rao-Blackwellised predictive likelihood::

    π(t → m) ∝ P_D · N(z_m; H x⁻, H P⁻ Hᵀ + R) · Z_extra(t, m) / λ
    π(t → ∅) ∝ 1 − P_D

(``λ`` the clutter density: a measurement explained by a target instead of
clutter trades a factor ``λ`` for the target's likelihood; ``Z_extra`` the
coherency and whatever else the caller's scorer adds) — so every sampled
hypothesis is valid.  Each choice is drawn from its exact conditional (the
locally optimal proposal), so a particle's incremental weight is the
product of its proposals' normalisers.

Two implementations draw the same numbers: a table of every (row, target,
taken set) proposal when the rows are few (:func:`sample_by_table`), and a
loop over the targets vectorised over the particles (:func:`sample_by_loop`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdscan.tracking import kalman
from crowdscan.tracking.rbmcdaf.particles import as_shape
from crowdscan.types import BoolArray, FloatArray, IntArray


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
    """

    assoc: IntArray
    log_increment: FloatArray


def pair_terms(mean: FloatArray, cov: FloatArray, z: FloatArray, R: FloatArray
               ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Innovation terms of all rows × targets × measurements.

    mean (U, T, 4), cov (U, T, 4, 4), z (M, 2), R (T, M, 2, 2) → ``nu (U, T, M, 2)``,
    ``S (U, T, M, 2, 2)``, ``S⁻¹`` and ``det S (U, T, M)``: what the
    likelihoods and the Kalman updates share (computed once for both).
    """
    nu = z[None, None, :, :] - mean[:, :, None, 0:2]
    S = cov[:, :, None, 0:2, 0:2] + R[None]
    # kalman.inv2: the same quotients d/det, −b/det, −c/det, a/det in fewer calls
    Si, det = kalman.inv2(S)
    return nu, S, Si, det


def loglik_and_gate(nu: FloatArray, S: FloatArray, det: FloatArray, gate_chi2: float
                    ) -> tuple[FloatArray, BoolArray]:
    """``ln N(z_m; H x_ut, S_utm)`` and the gate, from :func:`pair_terms`: (U, T, M) twice."""
    a, b, c, d = S[..., 0, 0], S[..., 0, 1], S[..., 1, 0], S[..., 1, 1]
    x, y = nu[..., 0], nu[..., 1]
    d2 = (d * x * x - (b + c) * x * y + a * y * y) / det
    return kalman.log_density(d2, det), d2 < gate_chi2


def gated_scores(loglik: FloatArray, gate: BoolArray, log_extra: FloatArray | None,
                 p_detect: FloatArray, clutter_density: float) -> FloatArray:
    """``ln(P_D N / λ) + log_extra`` of every gated (row, target, measurement), ``-inf``
    elsewhere: the log of the sequential proposal's unnormalised "take" term
    ([C] eq. 23); "none" is ``ln(1 − P_D)``."""
    score = loglik + (np.log(p_detect) - np.log(clutter_density))[None, :, None]
    if log_extra is not None:
        le = np.asarray(log_extra, dtype=np.float64)
        score = score + (le if le.ndim == 3 else le[None])
    return np.where(gate, score, -np.inf)


def sample_associations(mean: FloatArray, cov: FloatArray, z: FloatArray, R: FloatArray,
                        rng: np.random.Generator, *, log_extra: FloatArray | None = None,
                        p_detect: FloatArray | float = 0.9, clutter_density: float = 1e-2,
                        gate_chi2: float = 11.8, order: IntArray | None = None,
                        distinct: tuple[IntArray, IntArray] | None = None
                        ) -> SampledAssociation:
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
    order : (P, T) or (T,) int ndarray, optional
        The sequence in which each particle's targets choose (default
        ``0 … T−1``; one sequence is every particle's).
    distinct : (first (U,), inverse (P,)) int ndarrays, optional
        Which particles are copies (:attr:`ParticleSet.distinct`): the
        Gaussian terms are evaluated once per distinct particle (element by
        element the same numbers; with a per-particle ``log_extra``, per
        particle).

    Returns
    -------
    SampledAssociation

    Notes
    -----
    [C] eq. 23 and the "practical heuristics" of §6.3.2: gating, and
    sequential sampling conditional on earlier targets so that a measurement
    taken earlier is no candidate — only valid hypotheses are drawn.
    """
    per_particle = log_extra is not None and np.ndim(log_extra) == 3
    inverse = None
    if distinct is not None and distinct[0].size < mean.shape[0] and not per_particle:
        # a set holds a few distinct particles (resampling copies them): the
        # Gaussian terms are their copies
        first, inverse = distinct
        mean, cov = mean[first], cov[first]
    Rb = as_shape(R, (mean.shape[1], z.shape[0], 2, 2))
    nu, S, _, det = pair_terms(mean, cov, z, Rb)
    loglik, gate = loglik_and_gate(nu, S, det, gate_chi2)
    n_p = loglik.shape[0] if inverse is None else inverse.size
    o = np.arange(mean.shape[1]) if order is None else np.asarray(order, dtype=np.int64)
    return sample_rows(loglik, gate, inverse, np.broadcast_to(o, (n_p, mean.shape[1])), rng,
                       log_extra=log_extra, p_detect=p_detect, clutter_density=clutter_density)


# the sampling tabulates every (row, target, taken set) when there are at most
# this many per particle (rows · 2^M / P): measured, the table beats the
# per-target loop up to about as many table rows per target as particles
TABLE_SHARE = 1.0
_MASKS: dict[int, tuple[BoolArray, IntArray]] = {}


def sample_rows(loglik: FloatArray, gate: BoolArray, inverse: IntArray | None, order: IntArray,
                rng: np.random.Generator, *, log_extra: FloatArray | None,
                p_detect: FloatArray | float, clutter_density: float) -> SampledAssociation:
    """:func:`sample_associations` of particles given by rows.

    ``loglik``, ``gate`` (:func:`loglik_and_gate`) and a 3-D ``log_extra``,
    all ``(U, T, M)``: one row per distinct particle, particle ``p``'s the
    row ``inverse[p]`` (``None``: a row per particle).  ``order (P, T)``:
    each particle's sequence of its targets.
    """
    Pn = loglik.shape[0] if inverse is None else inverse.size
    T, M = loglik.shape[1], loglik.shape[2]
    log_inc = np.zeros(Pn)
    if T == 0:
        return SampledAssociation(np.full((Pn, T), -1, dtype=np.int64), log_inc)
    pd = as_shape(p_detect, (T,))
    log_miss = np.log1p(-pd)
    if M == 0:
        return SampledAssociation(np.full((Pn, T), -1, dtype=np.int64),
                                  np.full(Pn, float(log_miss.sum())))
    # every target's column is drawn below, the table's or the loop's
    assoc = np.empty((Pn, T), dtype=np.int64)
    score = gated_scores(loglik, gate, log_extra, pd, clutter_density)
    if score.shape[0] << M <= TABLE_SHARE * Pn:
        sample_by_table(score, inverse, log_miss, order, rng.random((T, Pn)), assoc, log_inc)
    else:
        sample_by_loop(score if inverse is None else score[inverse], log_miss, order, rng,
                       assoc, log_inc)
    return SampledAssociation(assoc, log_inc)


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


def sample_by_table(score: FloatArray, inverse: IntArray | None, log_miss: FloatArray,
                    order: IntArray, draws: FloatArray, assoc: IntArray,
                    log_inc: FloatArray) -> None:
    """The sequential draws of all particles, from a table of proposals.

    ``score (U, T, M)`` holds the gated pair scores of ``U`` rows (particle
    ``p``'s row ``inverse[p]``, or ``p``); ``order (P, T)`` each particle's
    sequence of its targets; ``draws (T, P)`` the uniforms of the turns.
    Fills ``assoc`` and ``log_inc`` in place.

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
    tot = tot.reshape(-1)
    row = (np.arange(draws.shape[1]) if inverse is None else inverse) * (T * n_mask)
    mask = row
    rows = np.arange(draws.shape[1])
    # a proposal depends on the target and the taken set, not on the order: the
    # target of a turn is a column of particles
    for k, t in enumerate(order.T):  # one iteration per target, vectorised over particles
        # this target's proposal: its row's, given the set the targets before took
        # (take, not fancy indexing: the same gathers at half the cost)
        s = row + t * n_mask if k == 0 else (row + t * n_mask) + mask
        u = draws[k] * tot.take(s)
        pick = (cdf.take(s, axis=1) <= u).sum(axis=0)  # 1 + measurement, 0 none
        log_inc += inc.take(s)
        assoc[rows, t] = pick - 1
        if k + 1 < T:
            mask = bits.take(pick) if k == 0 else mask | bits.take(pick)


def sample_by_loop(score: FloatArray, log_miss: FloatArray, order: IntArray,
                   rng: np.random.Generator, assoc: IntArray, log_inc: FloatArray) -> None:
    """The sequential draws of all particles, one target's turn at a time.

    ``score (P, T, M)`` the gated pair scores of every particle, ``order (P, T)``
    each particle's sequence of its targets; one ``rng.random(P)`` per turn.
    Fills ``assoc`` and ``log_inc`` in place.
    """
    Pn, T, M = score.shape
    rows = np.arange(Pn)
    taken = np.zeros((Pn, M), dtype=bool)
    for k in range(T):  # one iteration per target, vectorised over particles × measurements
        t = order[:, k]                                # (P,) whose turn it is, per particle
        logits = np.empty((Pn, M + 1))
        logits[:, 0] = log_miss[t]
        logits[:, 1:] = np.where(taken, -np.inf, score[rows, t, :])
        top = logits.max(axis=1)                       # finite: the miss term always is
        p = np.exp(logits - top[:, None])
        tot = p.sum(axis=1)
        log_inc += top + np.log(tot)
        cdf = np.cumsum(p, axis=1)
        u = rng.random(Pn) * tot
        choice = np.minimum((cdf <= u[:, None]).sum(axis=1), M) - 1
        # a zero-probability column can never be drawn: cdf is flat across it
        assoc[rows, t] = choice
        hit = choice >= 0
        taken[rows[hit], choice[hit]] = True
