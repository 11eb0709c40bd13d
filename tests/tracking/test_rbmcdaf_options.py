"""RBMC-DAF options: the reported hypothesis (exact), relabelling, inheritance, orders."""

from __future__ import annotations

import numpy as np
import pytest

from crowdscan.errors import ConfigError
from crowdscan.tracking.rbmcdaf import (
    JointAssociation,
    RBMCDAFParams,
    init_particles,
    rbmcdaf_step,
    sample_associations,
)


def _group(n: int = 3) -> tuple[np.ndarray, np.ndarray]:
    mean = np.zeros((n, 4))
    mean[:, 0] = 0.3 * np.arange(n)
    mean[:, 2] = 1.0
    cov = np.broadcast_to(np.diag([0.02, 0.02, 0.1, 0.1]), (n, 4, 4)).copy()
    return mean, cov


@pytest.mark.parametrize("params", [
    RBMCDAFParams(), RBMCDAFParams(report="marginal"), RBMCDAFParams(order="strongest"),
    RBMCDAFParams(relabel=True), RBMCDAFParams(estimate="mean"), RBMCDAFParams(prune=0.1),
])
def test_options_give_valid_hypotheses_and_normalised_weights(params: RBMCDAFParams) -> None:
    rng = np.random.default_rng(4)
    mean, cov = _group()
    ps = init_particles(mean, cov, 50, 0)
    for k in range(1, 6):
        z = mean[:, 0:2] + rng.normal(0, 0.1, (3, 2)) + [0.1 * k, 0.0]
        R = np.broadcast_to(np.eye(2) * 0.01, (3, 2, 2))
        out = rbmcdaf_step(ps, k * 100_000_000, z, R, q=0.5, rng=rng, params=params,
                           clutter_density=0.05, reference=mean)
        ps = out.particles
        hit = out.assoc[out.assoc >= 0]
        assert len(set(hit.tolist())) == hit.size          # no measurement twice
        assert np.isclose(np.exp(ps.log_weight).sum(), 1.0)
        assert np.all(np.isfinite(out.mean))


def test_strongest_first_takes_the_strong_claim() -> None:
    # target 0 is a weak claimant of measurement 0 (far), target 1 a strong one
    mean = np.zeros((1, 2, 4))
    mean[0, 0, 0:2] = [0.5, 0.0]
    cov = np.broadcast_to(np.diag([0.04, 0.04, 0.1, 0.1]), (1, 2, 4, 4)).copy()
    z = np.array([[0.0, 0.0]])
    R = np.broadcast_to(np.eye(2) * 0.01, (1, 2, 2))
    mean = np.broadcast_to(mean, (200, 2, 4)).copy()
    cov = np.broadcast_to(cov, (200, 2, 4, 4)).copy()
    sa = sample_associations(mean, cov, z, R, np.random.default_rng(0), clutter_density=0.05,
                             gate_chi2=50.0, order=np.array([0, 1]))
    sb = sample_associations(mean, cov, z, R, np.random.default_rng(0), clutter_density=0.05,
                             gate_chi2=50.0, strongest_first=True)
    # with target 0 first most particles give it the foot; strongest first, target 1
    assert (sb.assoc[:, 1] == 0).mean() > 0.9 > (sa.assoc[:, 1] == 0).mean()


def test_inherit_keeps_members_particles_on_merge() -> None:
    rng = np.random.default_rng(2)
    ja = JointAssociation(RBMCDAFParams(inherit=True, skip_unambiguous=False), rng=rng)
    mean, cov = _group(2)
    ids = np.array([1, 2])
    z = mean[:, 0:2] + 0.02
    R = np.broadcast_to(np.eye(2) * 0.01, (2, 2, 2))
    jr = ja.step(ids, mean, cov, 100_000_000, z, R, q=0.5, clutter_density=0.05)
    old = ja.sets[(1, 2)]
    # a third person joins: the new group's particles for 1 and 2 come from the old set
    m3 = np.concatenate([jr.mean, [[0.6, 0.0, 1.0, 0.0]]])
    c3 = np.concatenate([jr.cov, cov[:1]])
    got = ja._inherit((1, 2, 3), m3, c3, old.stamp_ns, 0.5, None, None)
    assert got is not None and got.n_targets == 3
    rows = {tuple(r) for r in np.round(old.mean[:, 0, 0:2], 12).tolist()}
    assert {tuple(r) for r in np.round(got.mean[:, 0, 0:2], 12).tolist()} <= rows
    np.testing.assert_allclose(got.mean[:, 2], np.broadcast_to(m3[2], (got.n_particles, 4)))


def test_bad_option_values() -> None:
    for kw in ({"report": "best"}, {"order": "sorted"}, {"align_reference": "x"},
               {"estimate": "median"}, {"prune": 0.0}, {"override_mass": 1.5}):
        with pytest.raises(ConfigError):
            RBMCDAFParams(**kw)  # type: ignore[arg-type,unused-ignore]


def test_side_by_side_pairs_flip_less_than_before_the_fix() -> None:
    # two exchangeable walkers 0.4 m apart: the old settings (mixture mean, marginal
    # MAP, no override, no relabel) coalesce them; measured 20 seeds: 138 flips
    # before, 48 with one sampling order per step, 38 now, independent 28
    # (benchmarks/bench_rbmcdaf.py side_by_side)
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_rbmcdaf.py"
    spec = importlib.util.spec_from_file_location("bench_rbmcdaf_for_test", path)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    got = bench.side_by_side(n=8)
    assert got["flips_rbmcdaf"] < 0.6 * got["flips_rbmcdaf_before"]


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
                                     order=order, probabilities=False)
            w = np.exp(sa.log_increment - sa.log_increment.max())
            took0, took1 = w[sa.assoc[:, 0] == 0].sum(), w[sa.assoc[:, 1] == 0].sum()
            share[name].append(took0 / (took0 + took1))
    assert 0.6 < exact < 0.9
    assert np.median(share["one"]) < 0.05           # target 1 chose first, and took it
    assert abs(np.mean(share["per particle"]) - exact) < 0.05
    assert np.median(np.abs(np.array(share["per particle"]) - exact)) < 0.1


def test_per_particle_order_gives_valid_steps() -> None:
    mean, cov = _group(3)
    params = RBMCDAFParams(order="particle")
    ps = init_particles(mean, cov, 50, 0)
    rng = np.random.default_rng(2)
    for k in range(1, 8):
        z = mean[:, :2] + rng.normal(0, 0.1, (3, 2))
        out = rbmcdaf_step(ps, k * 100_000_000, z, np.broadcast_to(np.eye(2) * 0.01, (3, 2, 2)),
                           q=0.5, rng=rng, params=params)
        taken = out.assoc[out.assoc >= 0]
        assert len(set(taken.tolist())) == taken.size
        assert np.exp(out.particles.log_weight).sum() == pytest.approx(1.0, abs=1e-12)
        ps = out.particles


def test_exact_report_is_the_enumerated_mixture_posterior() -> None:
    # brute force: every valid joint hypothesis of every particle, weighted by the
    # particle's weight and Π_t (P_D N(z; x_t) / λ or 1 − P_D), summed per hypothesis
    import itertools

    from crowdscan.tracking import kalman
    from crowdscan.tracking.rbmcdaf import _exact_mode, _loglik_and_gate, _pair_terms

    rng = np.random.default_rng(8)
    n_p, n_t, n_m = 12, 3, 2
    rows = rng.integers(0, 4, n_p)                        # 4 distinct particles, copied
    base = np.concatenate([rng.uniform(0, 0.6, (4, n_t, 2)), rng.normal(0, 1, (4, n_t, 2))], 2)
    mean = base[rows]
    cov = np.broadcast_to(np.diag([0.03, 0.03, 0.2, 0.2]), (n_p, n_t, 4, 4))
    z = rng.uniform(0, 0.6, (n_m, 2))
    R = np.broadcast_to(np.eye(2) * 0.01, (n_t, n_m, 2, 2))
    log_w = np.log(rng.uniform(0.1, 1.0, n_p))
    pd, lam = np.array([0.9, 0.8, 0.7]), 0.05
    first, inverse = np.unique(rows, return_index=True, return_inverse=True)[1:]
    nu, S, _, det = _pair_terms(mean[first], cov[first], z, R)
    loglik, gate = _loglik_and_gate(nu, S, det, 11.8)
    best, mass = _exact_mode(loglik, gate, inverse.reshape(-1), log_w, None, pd, lam, None)
    total: dict[tuple[int, ...], float] = {}
    for h in itertools.product(range(-1, n_m), repeat=n_t):
        taken = [j for j in h if j >= 0]
        if len(set(taken)) < len(taken):
            continue
        acc = 0.0
        for p in range(n_p):
            f = np.exp(log_w[p])
            for t, j in enumerate(h):
                if j < 0:
                    f *= 1 - pd[t]
                elif kalman.mahalanobis2(mean[p, t], cov[p, t], z[j], R[t, j]) >= 11.8:
                    f = 0.0
                else:
                    Sm = cov[p, t, :2, :2] + R[t, j]
                    d = z[j] - mean[p, t, :2]
                    f *= pd[t] * np.exp(-0.5 * d @ np.linalg.solve(Sm, d)) / (
                        2 * np.pi * np.sqrt(np.linalg.det(Sm))) / lam
            acc += f
        total[h] = acc
    top = max(total, key=total.__getitem__)
    assert tuple(best.tolist()) == top
    assert mass == pytest.approx(total[top] / sum(total.values()), rel=1e-9)
    assert 0.0 < mass < 1.0
