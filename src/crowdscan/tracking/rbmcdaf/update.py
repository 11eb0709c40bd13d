"""The Kalman updates of a group's particles with their sampled associations ([C] eq. 24).

:func:`update_particles` states the update particle by particle; the group
step uses :func:`update_table` (every (row, target, measurement) update
once, when the rows are few) or :func:`drawn_updates` (only the drawn
ones), which give bit for bit the same numbers.
"""

from __future__ import annotations

import numpy as np

from crowdscan.tracking import kalman
from crowdscan.tracking.rbmcdaf.particles import ParticleSet, as_shape
from crowdscan.types import FloatArray, IntArray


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
        Same weights and stamp; the anchors of the updated targets moved to
        their measurements.
    """
    T = assoc.shape[1]
    M = z.shape[0]
    if M == 0 or not (assoc >= 0).any():
        return ps
    Rb = as_shape(R, (T, M, 2, 2))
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


def update_table(mean: FloatArray, cov: FloatArray, nu: FloatArray, Si: FloatArray
                 ) -> tuple[FloatArray, FloatArray]:
    """Every row's targets predicted and updated with every measurement, as one table.

    ``mean (U, T, 4)``, ``cov (U, T, 4, 4)``, ``nu (U, T, M, 2)`` and ``Si
    (U, T, M, 2, 2)`` (:func:`~crowdscan.tracking.rbmcdaf.sampler.pair_terms`) →
    ``(U · T · (M + 1), 4)`` and ``(U · T · (M + 1), 4, 4)``: row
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


def drawn_updates(mean: FloatArray, cov: FloatArray, nu: FloatArray, Si: FloatArray,
                  slot: IntArray) -> tuple[FloatArray, FloatArray, IntArray]:
    """The entries of :func:`update_table` that ``slot (P, T)`` refers to, and ``slot``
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
