"""RBMC-DAF's fast paths give bit-identical results to the general ones."""

from __future__ import annotations

import numpy as np

from crowdscan.tracking import kalman
from crowdscan.tracking.rbmcdaf import (
    GroupProblem,
    JointAssociation,
    PairEvidence,
    RBMCDAFParams,
    group_step,
    init_particles,
)
from crowdscan.tracking.rbmcdaf.particles import classes


def test_classes_groups_equal_labels() -> None:
    label = np.array([5, 2, 5, 9, 2, 2])
    first, inverse = classes(label, 10)
    assert inverse.tolist() == [1, 0, 1, 2, 0, 0]
    assert (label[first[inverse]] == label).all()


def test_step_carries_true_copies() -> None:
    rng = np.random.default_rng(3)
    mean = np.array([[0.0, 0.0, 1.0, 0.0], [0.3, 0.0, -1.0, 0.0]])
    cov = np.broadcast_to(np.diag([0.02, 0.02, 0.2, 0.2]), (2, 4, 4)).copy()
    ps = init_particles(mean, cov, 64, 0)
    params = RBMCDAFParams()
    for k in range(1, 8):
        z = np.array([[0.033 * k, 0.01], [0.3 - 0.033 * k, -0.01]])[: 1 + k % 2]
        R = np.broadcast_to(np.eye(2) * 0.01, (z.shape[0], 2, 2))
        res = group_step(ps, GroupProblem(k * 33_000_000, z, R, 0.5, 0.9, reference=mean),
                         params, rng)
        ps = res.particles
        assert ps.distinct is not None
        first, inverse = ps.distinct
        rep = first[inverse]
        assert ps.mean[rep].tobytes() == ps.mean.tobytes()
        assert ps.cov[rep].tobytes() == ps.cov.tobytes()


def test_one_to_one_batch_equals_the_plain_odds() -> None:
    # pairs of linked targets (0.8 m apart), each member gating at most its own
    # measurement: the step's one-to-one batch takes a pair exactly when the
    # plain posterior odds against "none" are positive, and draws no number
    rng = np.random.default_rng(11)
    n_pairs = 12
    xy = np.array([(3.0 * k + d, 0.0) for k in range(n_pairs) for d in (0.0, 0.8)])
    T = xy.shape[0]
    mean = np.concatenate([xy, np.zeros((T, 2))], axis=1)
    cov = np.broadcast_to(np.diag([0.002, 0.002, 0.1, 0.1]), (T, 4, 4)).copy()
    seen = rng.random(T) < 0.7                         # the others miss
    z = xy[seen] + rng.normal(0.0, 0.03, (int(seen.sum()), 2))
    R = np.broadcast_to(np.eye(2) * 0.01, (z.shape[0], 2, 2)).copy()
    pd = rng.uniform(0.02, 0.98, T)
    clutter = 0.5
    ja = JointAssociation(rng=np.random.default_rng(3))
    before = ja.rng.bit_generator.state
    res = ja.step(np.arange(T) + 100, mean, cov, 0, z, R, q=0.5,
                  evidence=PairEvidence(p_detect=pd, clutter_density=clutter))
    assert ja.rng.bit_generator.state == before and not ja.sets
    assert res.joint.all() and res.n_groups == n_pairs
    rows = np.flatnonzero(seen)
    ll = kalman.log_likelihood(mean[rows], cov[rows], z, R)
    odds = ll + np.log(pd[rows]) - np.log1p(-pd[rows]) - np.log(clutter)
    expect = np.full(T, -1)
    expect[rows[odds > 0.0]] = np.flatnonzero(odds > 0.0)
    assert 0 < np.count_nonzero(odds > 0.0) < rows.size   # both outcomes occur
    np.testing.assert_array_equal(res.assoc, expect)
    np.testing.assert_array_equal(res.taken, odds > 0.0)
    upd = expect >= 0
    um, uc = kalman.update(mean[upd], cov[upd], z[expect[upd]], R[expect[upd]])
    assert res.mean[upd].tobytes() == um.tobytes() and res.cov[upd].tobytes() == uc.tobytes()
    assert res.mean[~upd].tobytes() == mean[~upd].tobytes()
