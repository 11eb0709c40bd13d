"""Measurements of known origin conditioning the groups' particles (body-centre updates).

After the association the tracker updates each person with the centre of
their body points (SPEC.md §5.6); :func:`observe_sets` gives every group's
particles the same update — in the particles in which that target is the one
nearest to the body centre (each hypothesis splits the points by nearest
target, as the caller did with its estimates).  The weights do not change:
the measurement's origin was decided from the caller's estimates, so it is no
independent evidence about the labelling.
"""

from __future__ import annotations

import itertools
from typing import NamedTuple

import numpy as np

from crowdscan.tracking import kalman
from crowdscan.tracking.rbmcdaf.particles import ParticleSet, distinct_of
from crowdscan.types import NS_PER_S, FloatArray, IntArray


class _Observed(NamedTuple):
    """A particle set that :func:`observe_sets` updates."""

    dt: float                   # from the set's stamp to the measurements'
    key: tuple[int, ...]
    ps: ParticleSet
    first: IntArray             # its distinct particles (``ParticleSet.distinct``)
    inverse: IntArray
    cols: list[int]             # the observed targets' columns in the set
    rows: list[int]             # their rows in the measurements


class Observation(NamedTuple):
    """The body-centre measurements of one step: ``z[k]`` of target ``ids[k]``."""

    ids: list[int]
    z: FloatArray               # (K, 2) body centres
    R: FloatArray               # (K, 2, 2)
    lead: float                 # s: the body centre is the state moved back by this
    q: float
    stamp_ns: int


def observe_sets(sets: dict[tuple[int, ...], ParticleSet], obs: Observation,
                 mean: FloatArray, cov: FloatArray
                 ) -> tuple[FloatArray, FloatArray, dict[tuple[int, ...], ParticleSet],
                            dict[tuple[int, ...], tuple[list[int], list[int]]]]:
    """The caller's and every observed set's body-centre updates, in one batch.

    ``mean (K, 4)``, ``cov (K, 4, 4)`` are the caller's Gaussians of
    ``obs.ids``.  Returns their update (:func:`kalman.update_lagged`), the
    observed sets updated (keyed like ``sets``; unobserved sets are not in
    it) and, per observed set, its observed columns and their rows in
    ``obs``.  The distinct particles of all sets are stacked as one table of
    Gaussian rows, sets with equal ``dt`` adjacent (one prediction per
    distinct ``dt``); the caller's rows and the particles' take their Kalman
    updates in one call — row by row the same numbers as set by set.
    """
    todo = _observed(sets, obs)
    if not todo:
        post, post_cov = kalman.update_lagged(mean, cov, obs.z, obs.R, obs.lead)
        return post, post_cov, {}, {}
    tm, tc, ends, n_rows = _predicted_table(todo, obs.q)
    rows, meas, col, cand, padded = _candidates(todo, ends, n_rows)
    # each particle splits the body points by its own nearest target, as the
    # caller did with its estimates: a particle whose labelling puts another
    # of its targets nearer to the body centre does not give it to this one
    body = tm[:, 0:2] - obs.lead * tm[:, 2:4]
    if padded:
        body = np.concatenate([body, np.full((1, 2), np.inf)])    # the padding row
    zt = obs.z[meas]                                               # (K, 2)
    d2 = np.sum((body[cand] - zt[:, None, :]) ** 2, axis=-1)      # (K, width)
    take = np.argmin(d2, axis=1) == np.array(col)
    if take.any():
        # the body-centre update of the caller's rows and of the particle rows
        # that take it, one batch (three Kalman calls fewer than two batches)
        hit = np.array(rows)[take]
        k = mean.shape[0]
        um, uc = kalman.update_lagged(np.concatenate((mean, tm[hit])),
                                      np.concatenate((cov, tc[hit])),
                                      np.concatenate((obs.z, zt[take])),
                                      np.concatenate((obs.R, obs.R[meas][take])), obs.lead)
        tm[hit], tc[hit] = um[k:], uc[k:]
        post, post_cov = um[:k], uc[:k]
    else:
        post, post_cov = kalman.update_lagged(mean, cov, obs.z, obs.R, obs.lead)
    out: dict[tuple[int, ...], ParticleSet] = {}
    where: dict[tuple[int, ...], tuple[list[int], list[int]]] = {}
    for o, end, n in zip(todo, ends, n_rows, strict=True):
        shape = (o.first.size, o.ps.n_targets)
        out[o.key] = ParticleSet(tm[end - n:end].reshape(*shape, 4)[o.inverse],
                                 tc[end - n:end].reshape(*shape, 4, 4)[o.inverse],
                                 o.ps.log_weight, int(obs.stamp_ns), o.ps.anchor,
                                 (o.first, o.inverse))
        where[o.key] = (o.cols, o.rows)
    return post, post_cov, out, where


def _observed(sets: dict[tuple[int, ...], ParticleSet], obs: Observation) -> list[_Observed]:
    """The sets with an observed member, sorted by ``dt`` (stable: equal ``dt`` in set order)."""
    row_of = {i: k for k, i in enumerate(obs.ids)}
    todo: list[_Observed] = []
    for key, ps in sets.items():  # a loop over groups: bookkeeping only
        cols = [j for j, i in enumerate(key) if i in row_of]
        if cols:
            dt = max(0.0, (int(obs.stamp_ns) - ps.stamp_ns) / NS_PER_S)
            first, inverse = distinct_of(ps)
            todo.append(_Observed(dt, key, ps, first, inverse, cols,
                                  [row_of[key[j]] for j in cols]))
    todo.sort(key=lambda o: o.dt)
    return todo


def _predicted_table(todo: list[_Observed], q: float
                     ) -> tuple[FloatArray, FloatArray, list[int], list[int]]:
    """Every observed set's distinct particles' Gaussians, stacked and predicted.

    Returns the rows' means ``(N, 4)`` and covariances ``(N, 4, 4)`` (set by
    set, distinct particle by distinct particle, target by target), where each
    set's rows end and how many it has.  The same prediction as
    :func:`.particles.predict_particles`, one call per distinct ``dt``.
    """
    tm = np.concatenate([o.ps.mean[o.first].reshape(-1, 4) for o in todo])
    tc = np.concatenate([o.ps.cov[o.first].reshape(-1, 4, 4) for o in todo])
    n_rows = [o.first.size * o.ps.n_targets for o in todo]
    ends = list(itertools.accumulate(n_rows))
    start = 0
    for dt, run in itertools.groupby(zip(todo, ends, strict=True), key=lambda x: x[0].dt):
        end = list(run)[-1][1]
        if dt != 0.0:
            tm[start:end], tc[start:end] = kalman.predict(tm[start:end], tc[start:end], dt, q)
        start = end
    return tm, tc, ends, n_rows


def _candidates(todo: list[_Observed], ends: list[int], n_rows: list[int]
                ) -> tuple[list[int], list[int], list[int], list[list[int]], bool]:
    """The observed rows (distinct particle, observed target) of every set.

    Per observed row: its table row, its measurement, its target's column, and
    the table rows of its particle's targets (padded to the widest set with
    the row after the table, of infinite distance) for the nearest-target
    test; and whether any padding was needed.
    """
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
    return obs, meas, col, cand, any(o.ps.n_targets < width for o in todo)
