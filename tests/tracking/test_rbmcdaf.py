"""RBMC-DAF ([C] §6.3): Kalman equivalence, weights, relabelling, seeds, crossings, merges."""

from __future__ import annotations

import numpy as np
import pytest

from crowdscan.tracking import kalman
from crowdscan.tracking.association import AssociationProblem, IndependentMAP
from crowdscan.tracking.rbmcdaf import (
    RBMCDAF,
    GroupProblem,
    JointAssociation,
    ParticleSet,
    RBMCDAFParams,
    group_step,
    init_particles,
    systematic_resample,
)
from crowdscan.tracking.rbmcdaf.coherency import particle_coherency
from crowdscan.tracking.rbmcdaf.particles import permutations, relabelling

NS = 1_000_000_000


def _gauss(xy: np.ndarray, v: np.ndarray, s: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    mean = np.concatenate([xy, v], axis=1)
    cov = np.broadcast_to(np.diag([s**2, s**2, 0.1, 0.1]), (len(xy), 4, 4)).copy()
    return mean, cov


def test_one_particle_no_ambiguity_equals_kalman() -> None:
    xy = np.array([[0.0, 0.0], [5.0, 0.0]])
    mean, cov = _gauss(xy, np.array([[1.0, 0.0], [0.0, 1.0]]))
    z = np.array([[5.02, 0.09], [0.11, -0.02]])      # each target's own, far from the other
    R = np.broadcast_to(np.eye(2) * 0.01, (2, 2, 2))
    params = RBMCDAFParams(n_particles=1, p_detect=1.0 - 1e-12)
    ps = init_particles(mean, cov, 1, 0)
    out = group_step(ps, GroupProblem(NS // 10, z, R, 0.5, params.p_detect), params,
                     np.random.default_rng(1))
    pm, pc = kalman.predict(mean, cov, 0.1, 0.5)
    km, kc = kalman.update(pm, pc, z[[1, 0]], R)
    assert out.assoc.tolist() == [1, 0]
    assert out.mode_mass == pytest.approx(1.0)
    np.testing.assert_allclose(out.particles.mean[0], km, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out.particles.cov[0], kc, rtol=0, atol=1e-12)
    assert out.particles.weights.sum() == pytest.approx(1.0)


def test_no_measurement_is_pure_prediction() -> None:
    mean, cov = _gauss(np.array([[0.0, 0.0], [0.3, 0.0]]), np.ones((2, 2)))
    ps = init_particles(mean, cov, 20, 0)
    out = group_step(ps, GroupProblem(NS, np.zeros((0, 2)), np.zeros((0, 2, 2)), 0.3, 0.9),
                     RBMCDAFParams(), np.random.default_rng(0))
    pm, pc = kalman.predict(mean, cov, 1.0, 0.3)
    np.testing.assert_allclose(out.particles.mean, np.broadcast_to(pm, (20, 2, 4)), atol=1e-12)
    np.testing.assert_allclose(out.particles.cov, np.broadcast_to(pc, (20, 2, 4, 4)),
                               atol=1e-12)
    assert (out.assoc == -1).all()


def test_weights_normalised_and_resampling() -> None:
    rng = np.random.default_rng(5)
    mean, cov = _gauss(np.array([[0.0, 0.0], [0.25, 0.0], [0.1, 0.3]]), np.zeros((3, 2)))
    ps = init_particles(mean, cov, 100, 0)
    params = RBMCDAFParams(resample_threshold=1.0)   # always resample
    for k in range(1, 6):
        z = rng.uniform(-0.2, 0.4, (3, 2))
        problem = GroupProblem(k * NS // 30, z, np.broadcast_to(np.eye(2) * 0.01, (3, 2, 2)),
                               0.5, 0.9)
        out = group_step(ps, problem, params, rng)
        assert np.exp(out.particles.log_weight).sum() == pytest.approx(1.0, abs=1e-12)
        assert 1.0 <= out.ess <= 100.0 + 1e-9
        ps = out.particles
    idx = systematic_resample(np.array([0.5, 0.25, 0.25, 0.0]), np.random.default_rng(0))
    assert np.bincount(idx, minlength=4).tolist() == [2, 1, 1, 0]


def test_relabelling_undoes_label_swaps() -> None:
    ref = np.array([[0.0, 0.0, 1.0, 0.0], [0.3, 0.0, -1.0, 0.0]])
    m = np.stack([ref, ref[::-1]])                  # particle 1 has the labels swapped
    perm = permutations(2).take(relabelling(m, ref), axis=0)
    assert perm.tolist() == [[0, 1], [1, 0]]
    np.testing.assert_array_equal(m[np.arange(2)[:, None], perm], np.stack([ref, ref]))


@pytest.mark.parametrize("relabel", [True, False])
def test_step_relabels_particles_to_the_reference(relabel: bool) -> None:
    # half the particles hold the swapped labelling: relabelled to the tracker's
    # prediction before sampling, every particle then holds the same one
    ref = np.array([[0.0, 0.0, 1.0, 0.0], [0.3, 0.0, -1.0, 0.0]])
    P = np.broadcast_to(np.eye(4) * 0.01, (2, 2, 4, 4)).copy()
    ps = ParticleSet(np.stack([ref, ref[::-1]]), P, np.log(np.array([0.5, 0.5])), 0)
    problem = GroupProblem(0, np.zeros((0, 2)), np.zeros((0, 2, 2)), 0.5, 0.9, reference=ref)
    out = group_step(ps, problem, RBMCDAFParams(relabel=relabel), np.random.default_rng(0))
    swapped = out.particles.mean[:, 0, 2] < 0               # target 0 walking backwards
    assert swapped.any() != relabel


def _crossing(seed: int, n_steps: int = 80, dt: float = 0.1, sigma: float = 0.12,
              angle: float = 0.35, speed: float = 1.2
              ) -> tuple[np.ndarray, list[np.ndarray], np.ndarray]:
    """Two walkers crossing at the origin; shuffled noisy detections with misses."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_steps) * dt - n_steps * dt / 2
    vel = speed * np.array([[np.cos(angle), np.sin(angle)], [np.cos(angle), -np.sin(angle)]])
    pos = t[:, None, None] * vel[None]
    zs = []
    for k in range(n_steps):
        seen = rng.random(2) < 0.9
        z = pos[k][seen] + rng.normal(0, sigma, (int(seen.sum()), 2))
        zs.append(z[rng.permutation(len(z))])
    return pos, zs, vel


def _track(strategy: IndependentMAP | RBMCDAF, pos: np.ndarray, zs: list[np.ndarray],
           vel: np.ndarray, dt: float = 0.1, sigma: float = 0.12, q: float = 0.5) -> bool:
    """Run two fixed tracks through the detections; True when their ids end swapped."""
    mean, cov = _gauss(pos[0], vel, sigma)
    ids = np.array([1, 2])
    for z in zs[1:]:
        pm, pc = kalman.predict(mean, cov, dt, q)
        m = len(z)
        prob = AssociationProblem(
            ids, mean, cov, np.full(2, dt), q, pm, pc, mean[:, :2], z,
            np.broadcast_to(np.eye(2) * sigma**2, (m, 2, 2)).copy(), np.zeros((2, 2, 2)),
            np.ones(m), None, np.full(2, 0.9), 0.05, 11.8, 1.5)
        res = strategy.associate(prob)
        assigned = res.assigned[res.assigned >= 0]
        assert len(set(assigned.tolist())) == assigned.size
        mean, cov = res.mean, res.cov
    same = np.linalg.norm(mean[:, :2] - pos[-1], axis=1).sum()
    swap = np.linalg.norm(mean[:, :2] - pos[-1][::-1], axis=1).sum()
    return bool(swap < same)


def test_crossing_independent_swaps_rbmcdaf_does_not() -> None:
    # detections of seed 14: the independent MAP filters swap the two ids at the
    # crossing; RBMC-DAF keeps them with every particle seed (measured 0-9; with
    # the detections of seed 9, 8 of those 10 particle seeds)
    pos, zs, vel = _crossing(14)
    assert _track(IndependentMAP(), pos, zs, vel)
    for seed in range(5):
        assert not _track(RBMCDAF(rng=np.random.default_rng(seed)), pos, zs, vel)


def test_crossings_fewer_swaps_than_independent() -> None:
    swaps_ind = swaps_rb = 0
    for seed in range(20):
        pos, zs, vel = _crossing(seed)
        swaps_ind += _track(IndependentMAP(), pos, zs, vel)
        swaps_rb += _track(RBMCDAF(rng=np.random.default_rng(seed)), pos, zs, vel)
    assert swaps_rb < swaps_ind


def test_seeded_runs_reproducible() -> None:
    pos, zs, vel = _crossing(3)
    outs = []
    for _ in range(2):
        ja = JointAssociation(rng=np.random.default_rng(42))
        mean, cov = _gauss(pos[0], vel)
        trace = []
        for k, z in enumerate(zs[1:], start=1):
            pm, pc = kalman.predict(mean, cov, 0.1, 0.5)
            r = ja.step([7, 9], pm, pc, k * NS // 10, z,
                        np.broadcast_to(np.eye(2) * 0.0144, (len(z), 2, 2)), q=0.5)
            mean, cov = r.mean, r.cov
            trace.append(np.concatenate([mean.ravel(), r.assoc.astype(float)]))
        outs.append(np.concatenate(trace))
    np.testing.assert_array_equal(outs[0], outs[1])


def test_merge_and_split_keep_ids() -> None:
    ja = JointAssociation(rng=np.random.default_rng(0))
    # 1 and 2 close → one group; 3 far away → independent
    mean, cov = _gauss(np.array([[0.0, 0.0], [0.3, 0.0], [9.0, 0.0]]), np.zeros((3, 2)))
    R = np.broadcast_to(np.eye(2) * 0.01, (3, 2, 2))
    z = np.array([[0.02, 0.0], [0.31, 0.01], [9.0, 0.05]])
    r = ja.step([1, 2, 3], mean, cov, NS // 30, z, R, q=0.5)
    assert r.joint.tolist() == [True, True, False]
    assert sorted(ja.sets) == [(1, 2)]
    assert set(r.assoc[:2].tolist()) <= {0, 1, -1}
    assert r.assoc[2] == -2
    # 3 joins: the group (1, 2) dissolves into (1, 2, 3), rebuilt from the members' Gaussians
    mean2 = mean.copy()
    mean2[2, 0] = 0.6
    r2 = ja.step([3, 1, 2], mean2[[2, 0, 1]], cov[[2, 0, 1]], 2 * NS // 30, np.zeros((0, 2)),
                 np.zeros((0, 2, 2)), q=0.5)
    assert r2.joint.all() and r2.n_groups == 1
    np.testing.assert_allclose(r2.mean, mean2[[2, 0, 1]])     # no measurement: prediction kept
    assert ja.sets == {}                                       # particles wait for a measurement
    r2b = ja.step([3, 1, 2], mean2[[2, 0, 1]], cov[[2, 0, 1]], 3 * NS // 30,
                  np.array([[0.61, 0.0]]), np.eye(2)[None] * 0.01, q=0.5)
    assert sorted(ja.sets) == [(1, 2, 3)]
    assert r2b.assoc.tolist() == [0, -1, -1]                  # id 3 sits on it
    # split: everyone far apart → no groups left, everyone independent
    far = mean.copy()
    far[:, 0] = [0.0, 5.0, 10.0]
    r3 = ja.step([1, 2, 3], far, cov, 4 * NS // 30, np.zeros((0, 2)), np.zeros((0, 2, 2)), q=0.5)
    assert not r3.joint.any()
    assert ja.sets == {}


def test_particle_coherency_uses_each_particles_anchor() -> None:
    rng = np.random.default_rng(4)
    # 30 particles × 3 targets whose anchors take a few distinct feet
    feet = rng.uniform(0, 2, (4, 2))
    anchor = feet[rng.integers(0, 4, (30, 3))]
    z = rng.uniform(0, 2, (5, 2))
    calls: list[int] = []

    def lc(start: np.ndarray, end: np.ndarray) -> np.ndarray:
        calls.append(start.shape[0])
        return -np.linalg.norm(end - start, axis=1)     # any function of both ends

    base = rng.normal(size=(3, 5))
    out = particle_coherency(anchor, z, base, lc)
    brute = -np.linalg.norm(z[None, None] - anchor[:, :, None], axis=3) + base[None]
    np.testing.assert_allclose(out, brute, atol=1e-12)
    assert sum(calls) <= 3 * 4 * 5                    # once per distinct (anchor, foot)
