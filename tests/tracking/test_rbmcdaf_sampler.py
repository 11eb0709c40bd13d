"""RBMC-DAF's sequential sampling ([C] eq. 23): valid hypotheses, the posterior, orders."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crowdscan.tracking import kalman
from crowdscan.tracking.rbmcdaf import (
    GroupProblem,
    RBMCDAFParams,
    group_step,
    init_particles,
    sample_associations,
)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n_t=st.integers(1, 6), n_m=st.integers(0, 8),
       n_p=st.integers(1, 30))
def test_sampled_associations_always_valid(seed: int, n_t: int, n_m: int, n_p: int) -> None:
    rng = np.random.default_rng(seed)
    # everything in one metre so that gates overlap heavily
    mean = np.concatenate([rng.uniform(0, 1, (n_p, n_t, 2)), rng.normal(0, 1, (n_p, n_t, 2))],
                          axis=2)
    cov = np.broadcast_to(np.diag([0.05, 0.05, 0.1, 0.1]), (n_p, n_t, 4, 4))
    z = rng.uniform(0, 1, (n_m, 2))
    R = np.broadcast_to(np.eye(2) * 0.01, (n_m, 2, 2))
    gate = 4.0
    sa = sample_associations(mean, cov, z, R, rng, p_detect=0.8, clutter_density=0.1,
                             gate_chi2=gate, order=rng.random((n_p, n_t)).argsort(axis=1))
    assert sa.assoc.shape == (n_p, n_t)
    assert np.isfinite(sa.log_increment).all()
    for p in range(n_p):
        taken = sa.assoc[p][sa.assoc[p] >= 0]
        assert len(set(taken.tolist())) == taken.size          # no measurement to two targets
        assert ((sa.assoc[p] >= -1) & (sa.assoc[p] < n_m)).all()
        for t in np.flatnonzero(sa.assoc[p] >= 0):
            d2 = kalman.mahalanobis2(mean[p, t], cov[p, t], z[sa.assoc[p, t]], R[0])
            assert d2 < gate                                    # only gated measurements


def test_marginals_match_exact_enumeration() -> None:
    # three targets and three measurements, all in every gate: enumerate the
    # valid hypotheses and compare with the reweighted samples
    T, M, P = 3, 3, 4000
    mean = np.zeros((T, 4))
    mean[:, 0] = [0.0, 0.3, 0.6]
    cov = np.broadcast_to(np.diag([0.05, 0.05, 0.1, 0.1]), (T, 4, 4)).copy()
    z = np.array([[0.1, 0.05], [0.35, -0.1], [0.7, 0.0]])
    R = np.broadcast_to(np.eye(2) * 0.02, (M, 2, 2))
    pd, lam = np.array([0.3, 0.6, 0.5]), 0.5
    ll = kalman.log_likelihood(mean[:, None], cov[:, None], z[None], R[None])
    exact = np.zeros((T, M + 1))
    for h in itertools.product(range(-1, M), repeat=T):
        taken = [x for x in h if x >= 0]
        if len(taken) != len(set(taken)):
            continue
        w = np.prod([(1 - pd[t]) if x < 0 else pd[t] * np.exp(ll[t, x]) / lam
                     for t, x in enumerate(h)])
        for t, x in enumerate(h):
            exact[t, x + 1] += w
    exact /= exact[0].sum()
    rng = np.random.default_rng(0)
    sa = sample_associations(np.broadcast_to(mean, (P, T, 4)), np.broadcast_to(cov, (P, T, 4, 4)),
                             z, R, rng, p_detect=pd, clutter_density=lam, gate_chi2=1e9,
                             order=rng.random((P, T)).argsort(axis=1))
    w = np.exp(sa.log_increment - sa.log_increment.max())
    w /= w.sum()
    marginal = np.zeros((T, M + 1))
    for t in range(T):
        np.add.at(marginal[t], sa.assoc[:, t] + 1, w)
    np.testing.assert_allclose(marginal, exact, atol=0.03)
    np.testing.assert_allclose(marginal.sum(axis=1), 1.0)


def test_per_particle_orders_estimate_who_owns_a_shared_measurement() -> None:
    # one measurement gated by two targets, target 0 nearer: exactly,
    # P(0 takes) / P(1 takes) = N_0 / N_1 (the P_D and clutter factors cancel).
    # With one order for all 100 particles, the first in it takes the measurement
    # in nearly every particle (its proposal ignores the other's claim) and the
    # weights have nothing to correct; with an order per particle half the
    # particles let target 0 choose first and the weighted draws estimate it
    mean = np.zeros((2, 4))
    mean[:, 1] = [0.30, -0.25]
    cov = np.broadcast_to(np.diag([0.013, 0.013, 0.2, 0.2]), (2, 4, 4)).copy()
    z = np.array([[0.0, 0.08]])
    R = np.broadcast_to(np.eye(2) * 0.0144, (1, 2, 2))
    d2 = (z[0, 1] - mean[:, 1]) ** 2 / (0.013 + 0.0144)
    exact = 1.0 / (1.0 + np.exp(-(d2[1] - d2[0]) / 2))        # P(target 0 takes | 0 or 1 does)
    P = 100
    pm, pc = np.broadcast_to(mean, (P, 2, 4)), np.broadcast_to(cov, (P, 2, 4, 4))
    share: dict[str, list[float]] = {"one": [], "per particle": []}
    for seed in range(40):
        rng = np.random.default_rng(seed)
        for name, order in (("one", np.array([1, 0])),
                            ("per particle", rng.random((P, 2)).argsort(axis=1))):
            sa = sample_associations(pm, pc, z, R, rng, p_detect=0.9, clutter_density=0.05,
                                     order=order)
            w = np.exp(sa.log_increment - sa.log_increment.max())
            took0, took1 = w[sa.assoc[:, 0] == 0].sum(), w[sa.assoc[:, 1] == 0].sum()
            share[name].append(took0 / (took0 + took1))
    assert 0.6 < exact < 0.9
    assert np.median(share["one"]) < 0.05           # target 1 chose first, and took it
    assert abs(np.mean(share["per particle"]) - exact) < 0.05
    assert np.median(np.abs(np.array(share["per particle"]) - exact)) < 0.1


def test_group_steps_give_valid_hypotheses_and_normalised_weights() -> None:
    mean = np.zeros((3, 4))
    mean[:, 0] = 0.3 * np.arange(3)
    mean[:, 2] = 1.0
    cov = np.broadcast_to(np.diag([0.02, 0.02, 0.1, 0.1]), (3, 4, 4)).copy()
    ps = init_particles(mean, cov, 50, 0)
    rng = np.random.default_rng(2)
    for k in range(1, 8):
        z = mean[:, :2] + rng.normal(0, 0.1, (3, 2))
        problem = GroupProblem(k * 100_000_000, z, np.broadcast_to(np.eye(2) * 0.01, (3, 2, 2)),
                               0.5, 0.9, clutter_density=0.05, reference=mean)
        out = group_step(ps, problem, RBMCDAFParams(), rng)
        taken = out.assoc[out.assoc >= 0]
        assert len(set(taken.tolist())) == taken.size
        assert 0.0 < out.mode_mass <= 1.0
        assert np.exp(out.particles.log_weight).sum() == pytest.approx(1.0, abs=1e-12)
        assert np.isfinite(out.particles.mean).all()
        ps = out.particles
