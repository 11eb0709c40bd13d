"""One RBMC-DAF step of one group ([C] §6.3.2, eq. 19–24).

Predict every particle's Gaussians (eq. 19–20); relabel each particle's
targets to the tracker's prediction; sample one valid association per
particle, target by target (eq. 23, :mod:`.sampler`); weight each particle
by the normaliser of its proposal; Kalman-update each particle's targets with
its sampled measurements (eq. 24, :mod:`.update`); resample when the
effective sample size drops; and report the joint hypothesis of most
posterior mass (:mod:`.report`).

Everything is computed on the set's distinct particles, the rows (row by row
the same numbers as particle by particle), and only the kept set is laid out
over the particles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdscan.tracking.rbmcdaf.coherency import LogCoherency, coherency_rows
from crowdscan.tracking.rbmcdaf.params import RBMCDAFParams
from crowdscan.tracking.rbmcdaf.particles import (
    ParticleSet,
    Rows,
    as_shape,
    classes,
    effective_sample_size,
    permutations,
    predicted_rows,
    relabelling,
    systematic_resample,
)
from crowdscan.tracking.rbmcdaf.report import DIRECT_CODES, exact_mode, sampled_mode
from crowdscan.tracking.rbmcdaf.sampler import (
    SampledAssociation,
    loglik_and_gate,
    pair_terms,
    sample_rows,
)
from crowdscan.tracking.rbmcdaf.update import drawn_updates, update_table
from crowdscan.types import FloatArray, IntArray


@dataclass(frozen=True, eq=False)
class GroupProblem:
    """One group's association problem in one step.

    Attributes
    ----------
    stamp_ns : int
        Time of the measurements.
    z : (M, 2) ndarray
        The measurements offered to the group.
    R : (M, 2, 2) or (T, M, 2, 2) ndarray
        Their noise (per target when the caller's model depends on it).
    q : float
        Process noise spectral density (m² s⁻³), as in :func:`kalman.predict`.
    p_detect : float or (T,) ndarray
        Probability of a measurement from each target, in ``(0, 1)``.
    clutter_density : float
        ``λ`` (m⁻²), density of false measurements.
    log_extra : (T, M) ndarray, optional
        Further log-likelihood terms of each pair (``-inf`` forbids it).
    log_coherency : callable, optional
        ``ln Z_coherency`` of lines (:data:`.coherency.LogCoherency`): with
        particles that carry anchors, each particle's coherency is computed
        from *its* last foot of each target and added to ``log_extra``
        (which must then exclude coherency).
    reference : (T, 4) ndarray, optional
        The tracker's predicted means, which the particles are relabelled to.
    """

    stamp_ns: int
    z: FloatArray
    R: FloatArray
    q: float
    p_detect: FloatArray | float
    clutter_density: float = 1e-2
    log_extra: FloatArray | None = None
    log_coherency: LogCoherency | None = None
    reference: FloatArray | None = None


@dataclass(frozen=True, eq=False)
class GroupStep:
    """What one RBMC-DAF step made of one group.

    Attributes
    ----------
    particles : ParticleSet
        Posterior (after resampling, if it happened).
    assoc : (T,) int ndarray
        The joint hypothesis of most posterior mass (measurement per target,
        ``-1`` none): what the tracker is told.
    ess : float
        Effective sample size before resampling.
    resampled : bool
    mode_mass : float
        The posterior mass of ``assoc``.
    """

    particles: ParticleSet
    assoc: IntArray
    ess: float
    resampled: bool
    mode_mass: float


def group_step(ps: ParticleSet, problem: GroupProblem, params: RBMCDAFParams,
               rng: np.random.Generator) -> GroupStep:
    """One RBMC-DAF step of one group: predict, relabel, sample, weight, update, resample.

    ``rng`` draws each particle's order of its targets, the sequential
    choices and the resampling spin, in that order.

    Notes
    -----
    [C] eq. 19–24 (SPEC.md §5.4).
    """
    z = np.asarray(problem.z, dtype=np.float64).reshape(-1, 2)
    n_p, n_t, n_m = ps.n_particles, ps.n_targets, z.shape[0]
    R = as_shape(np.asarray(problem.R, dtype=np.float64), (n_t, n_m, 2, 2))
    pd = as_shape(problem.p_detect, (n_t,))
    # eq. 19–20: every distinct particle's Gaussians predicted
    rows = predicted_rows(ps, problem.stamp_ns, problem.q)
    anchor = ps.anchor
    if params.relabel and problem.reference is not None and n_t > 1:
        # identity continuity: two people walking side by side are exchangeable;
        # left alone the particles drift to a 50/50 mix of the two labellings
        rows, anchor = _relabelled(rows, anchor, problem.reference)
    # eq. 23: one association per particle, its targets in its own order
    order = rng.random((n_p, n_t)).argsort(axis=1)
    nu, S, Si, det = pair_terms(rows.mean, rows.cov, z, R)
    loglik, gate = loglik_and_gate(nu, S, det, params.gate_chi2)
    log_extra, inverse_s = problem.log_extra, rows.inverse
    if problem.log_coherency is not None and anchor is not None and n_m:
        # the sampling rows: particles with one Gaussian row and the same anchors
        first_s, inverse_s, log_extra = coherency_rows(anchor, z, log_extra,
                                                       problem.log_coherency, rows.inverse)
        row_s = rows.inverse.take(first_s)
        loglik, gate = loglik.take(row_s, axis=0), gate.take(row_s, axis=0)
    sa = sample_rows(loglik, gate, inverse_s, order, rng, log_extra=log_extra, p_detect=pd,
                     clutter_density=problem.clutter_density)
    # weight: the proposal's normaliser is the optimal proposal's incremental weight
    logw = ps.log_weight + sa.log_increment
    top = logw.max()
    logw = logw - (top + np.log(np.exp(logw - top).sum()))
    # eq. 24: each particle's targets updated with their sampled measurements
    slot, tab_m, tab_P, distinct = _updates(rows, nu, Si, sa, n_m)
    if anchor is not None and n_m:
        # the anchors, which copies need not share, set on every particle
        pi, ti = np.nonzero(sa.assoc >= 0)
        anchor = anchor.copy()
        anchor[pi, ti] = z[sa.assoc[pi, ti]]
    ess = effective_sample_size(logw)
    kept = logw
    resampled = ess < params.resample_threshold * n_p
    if resampled:
        # the draws' slots: the kept set is laid out once
        idx = systematic_resample(np.exp(logw), rng)
        slot, kept = slot.take(idx, axis=0), np.full(n_p, -np.log(n_p))
        anchor = None if anchor is None else anchor.take(idx, axis=0)
        distinct = None if distinct is None else classes(distinct[1].take(idx),
                                                         distinct[0].size)
    upd = ParticleSet(tab_m.take(slot, axis=0), tab_P.take(slot, axis=0), kept,
                      int(problem.stamp_ns), anchor, distinct)
    # the report: exact over the rows' hypotheses; the draws' mode when too costly
    exact = exact_mode(loglik, gate, inverse_s, ps.log_weight, log_extra, pd,
                       problem.clutter_density)
    best, mass = exact if exact is not None else sampled_mode(sa.assoc, logw, n_m)
    return GroupStep(upd, best, ess, bool(resampled), mass)


def _relabelled(rows: Rows, anchor: FloatArray | None, reference: FloatArray
                ) -> tuple[Rows, FloatArray | None]:
    """Each row's targets relabelled to best match ``reference (T, 4)``, and the anchors.

    Aligned once per row: copies get the same relabelling, and stay copies.
    """
    which = relabelling(rows.mean, reference)
    if not which.any():
        return rows, anchor
    relab = permutations(rows.mean.shape[1]).take(which, axis=0)
    rows_r = np.arange(rows.first.size)[:, None]
    rows = Rows(rows.first, rows.inverse, rows.mean[rows_r, relab], rows.cov[rows_r, relab])
    if anchor is not None:
        anchor = anchor[np.arange(anchor.shape[0])[:, None], relab[rows.inverse]]
    return rows, anchor


def _updates(rows: Rows, nu: FloatArray, Si: FloatArray, sa: SampledAssociation, n_m: int
             ) -> tuple[IntArray, FloatArray, FloatArray, tuple[IntArray, IntArray] | None]:
    """The Kalman updates the particles drew: ``slot (P, T)`` into the table ``tab_m``,
    ``tab_P``, and the updated set's copies when known.

    Every (row, target, measurement) update is computed once; particle ``p``'s
    target ``t`` is the table's row ``slot[p, t]`` (its row's, after its choice).
    """
    n_p, n_t = sa.assoc.shape
    width = n_m + 1
    distinct = None
    if width**n_t <= DIRECT_CODES:
        # copies that drew the same hypothesis get the same updates: the
        # updated set's copies, known without hashing it next step
        code = (sa.assoc + 1) @ (width ** np.arange(n_t, dtype=np.int64))
        distinct = classes(rows.inverse * width**n_t + code, rows.first.size * width**n_t)
    slot = (rows.inverse * (n_t * width))[:, None] + (np.arange(n_t) * width + 1) + sa.assoc
    if rows.first.size * width <= n_p:
        tab_m, tab_P = update_table(rows.mean, rows.cov, nu, Si)
    else:
        # many distinct rows (a big group's diverse hypotheses): the whole table
        # would be rows × targets × measurements updates, most never drawn
        tab_m, tab_P, slot = drawn_updates(rows.mean, rows.cov, nu, Si, slot)
    return slot, tab_m, tab_P, distinct
