"""The shortcuts between RBMCDAF.associate and JointAssociation.step, bit for bit.

``step(defer_update=True)`` + the caller's Kalman update + ``settle`` against
``step`` doing the update itself; ``log_gauss`` against evaluating the Gaussian
again; ``sample_associations(distinct=...)`` against every particle alone; and
the pair order that ``result_from_assignment``'s lookup relies on.
"""

from __future__ import annotations

import numpy as np

from crowdscan.tracking import kalman
from crowdscan.tracking.association import AssociationProblem, gate, result_from_assignment
from crowdscan.tracking.rbmcdaf import (
    JointAssociation,
    PairEvidence,
    init_particles,
    sample_associations,
)
from crowdscan.types import NS_PER_S

FRAME = NS_PER_S // 30


def _crowd(rng: np.random.Generator, n_pairs: int = 5, n_alone: int = 4, gap: float = 0.3,
           pos_var: float = 0.02) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairs of targets ``gap`` apart (correlated) and lone targets, walking in x."""
    n = n_pairs + n_alone
    centres = rng.uniform(0, 20, (n, 2)) + 3.0 * np.arange(n)[:, None]
    pos = [c + d for c in centres[:n_pairs] for d in ((0.0, 0.0), (gap, 0.05))]
    pos += list(centres[n_pairs:])
    mean = np.zeros((len(pos), 4))
    mean[:, 0:2] = pos
    mean[:, 2] = 1.0
    cov = np.broadcast_to(np.diag([pos_var, pos_var, 0.1, 0.1]), (len(pos), 4, 4)).copy()
    ids = np.arange(10, 10 + len(pos), dtype=np.int64)
    return ids, mean, cov


def _measure(rng: np.random.Generator, mean: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    seen = rng.random(mean.shape[0]) < 0.85
    z = mean[seen, 0:2] + rng.normal(0, 0.08, (int(seen.sum()), 2))
    z = z[rng.permutation(z.shape[0])]
    return z, np.broadcast_to(np.eye(2) * 0.01, (z.shape[0], 2, 2)).copy()


def test_deferred_update_and_settle_equal_the_direct_step() -> None:
    rng = np.random.default_rng(3)
    ids, mean, cov = _crowd(rng)
    direct = JointAssociation(rng=np.random.default_rng(8))
    deferred = JointAssociation(rng=np.random.default_rng(8))
    truth = mean.copy()
    prior = None
    n_joint_updates = 0
    for k in range(1, 12):
        truth[:, 0] += 1.0 / 30
        pm, pc = kalman.predict(mean, cov, 1.0 / 30, 0.5)
        z, R = _measure(rng, truth)
        r1 = direct.step(ids, pm, pc, k * FRAME, z, R, q=0.5, prior_mean=prior)
        r2 = deferred.step(ids, pm, pc, k * FRAME, z, R, q=0.5, prior_mean=prior,
                           defer_update=True)
        np.testing.assert_array_equal(r1.assoc, r2.assoc)
        # the caller's update of the rows the step left to it
        rows = np.flatnonzero(r2.joint & (r2.assoc >= 0))
        n_joint_updates += rows.size
        post_m, post_c = r2.mean.copy(), r2.cov.copy()
        cols = r2.assoc[rows]
        post_m[rows], post_c[rows] = kalman.update(pm[rows], pc[rows], z[cols], R[cols])
        deferred.settle(post_m)
        joint = r1.joint
        assert post_m[joint].tobytes() == r1.mean[joint].tobytes()
        assert post_c[joint].tobytes() == r1.cov[joint].tobytes()
        assert sorted(direct.returned) == sorted(deferred.returned)
        for key, value in direct.returned.items():
            assert value.tobytes() == deferred.returned[key].tobytes()
        mean, cov = post_m, post_c
        prior = mean
    assert n_joint_updates > 10


def test_log_gauss_equals_evaluating_the_gaussian() -> None:
    # pairs 0.8 m apart with tight gates: linked, but each member gates only its
    # own measurement (the one-to-one shortcut that reads log_gauss)
    rng = np.random.default_rng(4)
    ids, mean, cov = _crowd(rng, gap=0.8, pos_var=0.002)
    taken = 0
    plain = JointAssociation(rng=np.random.default_rng(2))
    given = JointAssociation(rng=np.random.default_rng(2))
    for k in range(1, 8):
        pm, pc = kalman.predict(mean, cov, 1.0 / 30, 0.5)
        z, R = _measure(rng, pm)
        Rb = np.broadcast_to(R, (ids.size, *R.shape))
        lg = kalman.log_likelihood(pm[:, None], pc[:, None], z[None], Rb)
        r1 = plain.step(ids, pm, pc, k * FRAME, z, R, q=0.5)
        r2 = given.step(ids, pm, pc, k * FRAME, z, R, q=0.5, evidence=PairEvidence(log_gauss=lg))
        np.testing.assert_array_equal(r1.assoc, r2.assoc)
        assert r1.mean.tobytes() == r2.mean.tobytes()
        assert not plain.sets                       # no joint problem: no particles
        taken += int(np.count_nonzero(r1.joint & (r1.assoc >= 0)))
        mean, cov = r1.mean, r1.cov
    assert taken > 20


def test_sample_associations_on_distinct_particles_equal_all() -> None:
    rng = np.random.default_rng(6)
    _, mean, cov = _crowd(rng, n_pairs=2, n_alone=0)
    ps = init_particles(mean, cov, 40, 0)
    # three hypotheses, copied over the particles
    hyp = mean[None] + rng.normal(0, 0.05, (3, *mean.shape))
    pick = rng.integers(0, 3, 40)
    pm = hyp[pick]
    z, R = _measure(rng, mean)
    uniq, first, inverse = np.unique(pick, return_index=True, return_inverse=True)
    outs = []
    for distinct in (None, (first, inverse.reshape(-1))):
        outs.append(sample_associations(pm, ps.cov, z, R, np.random.default_rng(1),
                                        clutter_density=0.05, distinct=distinct))
    a, b = outs
    np.testing.assert_array_equal(a.assoc, b.assoc)
    assert a.log_increment.tobytes() == b.log_increment.tobytes()
    assert uniq.size == 3 and (a.assoc >= 0).any()


def test_gate_pairs_sorted_and_scores_looked_up() -> None:
    rng = np.random.default_rng(7)
    n, m = 30, 40
    mean = np.zeros((n, 4))
    mean[:, 0:2] = rng.uniform(0, 5, (n, 2))
    cov = np.broadcast_to(np.eye(4) * 0.05, (n, 4, 4)).copy()
    z = rng.uniform(0, 5, (m, 2))
    problem = AssociationProblem(
        np.arange(n), mean, cov, np.full(n, 0.1), 0.5, mean, cov, mean[:, 0:2], z,
        np.broadcast_to(np.eye(2) * 0.01, (m, 2, 2)).copy(), np.zeros((n, 2, 2)),
        np.ones(m), None, np.full(n, 0.9), 0.05, 11.8, 1.5)
    pairs = gate(problem)
    key = pairs.rows * m + pairs.cols
    assert pairs.rows.size > 20 and (np.diff(key) > 0).all()
    # any valid assignment: each target its first gated measurement not yet taken
    assigned = np.full(n, -1, dtype=np.int64)
    used: set[int] = set()
    for r, c in zip(pairs.rows.tolist(), pairs.cols.tolist(), strict=True):
        if assigned[r] < 0 and c not in used:
            assigned[r] = c
            used.add(c)
    res = result_from_assignment(problem, pairs, assigned)
    score = {(r, c): k for k, (r, c) in enumerate(zip(pairs.rows.tolist(), pairs.cols.tolist(),
                                                      strict=True))}
    for t in range(n):
        if assigned[t] >= 0:
            k = score[(t, int(assigned[t]))]
            assert res.log_ratio[t] == pairs.log_ratio[k]
            assert res.log_position[t] == pairs.log_position[k]
        else:
            assert res.log_ratio[t] == 0.0
