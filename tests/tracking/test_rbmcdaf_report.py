"""RBMC-DAF's report: the exact joint mode against enumeration; the sampled fallback."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from crowdscan.tracking import kalman
from crowdscan.tracking.rbmcdaf.report import exact_mode, sampled_mode
from crowdscan.tracking.rbmcdaf.sampler import loglik_and_gate, pair_terms


def test_exact_report_is_the_enumerated_mixture_posterior() -> None:
    # brute force: every valid joint hypothesis of every particle, weighted by the
    # particle's weight and Π_t (P_D N(z; x_t) / λ or 1 − P_D), summed per hypothesis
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
    nu, S, _, det = pair_terms(mean[first], cov[first], z, R)
    loglik, gate = loglik_and_gate(nu, S, det, 11.8)
    got = exact_mode(loglik, gate, inverse.reshape(-1), log_w, None, pd, lam)
    assert got is not None
    best, mass = got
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


def test_exact_report_declines_when_too_costly() -> None:
    # 6 targets, 6 measurements: 7⁶ candidate hypotheses, beyond the enumeration
    loglik = np.zeros((1, 6, 6))
    gate = np.ones((1, 6, 6), dtype=bool)
    assert exact_mode(loglik, gate, np.zeros(5, dtype=np.int64), np.zeros(5), None,
                      np.full(6, 0.9), 0.05) is None


@pytest.mark.parametrize(("n_t", "n_m"), [(2, 3), (5, 6), (20, 9)])
def test_sampled_mode_is_the_heaviest_draw(n_t: int, n_m: int) -> None:
    # the three ways of summing the draws' weights per hypothesis (codes counted
    # directly, codes made unique, rows made unique) against a dictionary
    rng = np.random.default_rng(n_t * n_m)
    hyp = np.full((4, n_t), -1, dtype=np.int64)
    k = min(n_t, n_m) - 1
    for h in hyp:
        h[rng.choice(n_t, k, replace=False)] = rng.permutation(n_m)[:k]
    assoc = hyp[rng.integers(0, 4, 60)]
    logw = np.log(rng.uniform(0.1, 1.0, 60))
    logw -= np.log(np.exp(logw).sum())
    mass: dict[tuple[int, ...], float] = {}
    for a, w in zip(assoc.tolist(), np.exp(logw).tolist(), strict=True):
        mass[tuple(a)] = mass.get(tuple(a), 0.0) + w
    assert assoc.shape == (60, n_t) and len(mass) > 1
    best, got = sampled_mode(assoc, logw, n_m)
    top = max(mass, key=mass.__getitem__)
    assert tuple(best.tolist()) == top
    assert got == pytest.approx(mass[top], rel=1e-12)
