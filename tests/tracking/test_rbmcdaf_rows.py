"""RBMC-DAF on a set's distinct particles (rows) is bit for bit the per-particle step."""

from __future__ import annotations

import numpy as np
import pytest
from rbmcdaf_cases import particle_problem

from crowdscan.tracking.rbmcdaf import (
    GroupProblem,
    ParticleSet,
    RBMCDAFParams,
    group_step,
    init_particles,
    sample_associations,
    sampler,
    update_particles,
)
from crowdscan.tracking.rbmcdaf.coherency import coherency_rows, particle_coherency
from crowdscan.tracking.rbmcdaf.sampler import pair_terms
from crowdscan.tracking.rbmcdaf.update import drawn_updates, update_table


@pytest.mark.parametrize(("n_t", "n_m", "n_u"), [(2, 1, 1), (2, 1, 3), (3, 2, 4), (4, 3, 2),
                                                 (2, 2, 30)])
@pytest.mark.parametrize("extra", ["none", "target", "particle"])
@pytest.mark.parametrize("orders", ["one", "per particle"])
def test_table_of_proposals_matches_the_loop(n_t: int, n_m: int, n_u: int, extra: str,
                                             orders: str,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    """The tabulated draws are bit for bit the per-target loop's, with one sequence of
    the targets for all particles or one per particle."""
    mean, cov, z, R = particle_problem(n_t * 100 + n_m * 10 + n_u, n_u, n_t, n_m)
    pick = np.random.default_rng(2).integers(0, n_u, 30)
    pick[:n_u] = np.arange(n_u)
    _, first, inverse = np.unique(pick, return_index=True, return_inverse=True)
    distinct = (first, inverse.reshape(-1))
    rng = np.random.default_rng(5)
    log_extra = {"none": None, "target": rng.normal(0, 1, (n_t, n_m)),
                 "particle": rng.normal(0, 1, (30, n_t, n_m))}[extra]
    order = (np.random.default_rng(1).permutation(n_t) if orders == "one"
             else np.random.default_rng(1).random((30, n_t)).argsort(axis=1))
    outs = []
    for share in (1e9, 0.0):                         # the table, then the loop
        monkeypatch.setattr(sampler, "TABLE_SHARE", share)
        for d in (distinct, None):
            outs.append(sample_associations(mean[pick], cov[pick], z, R,
                                            np.random.default_rng(7), gate_chi2=20.0,
                                            order=order, distinct=d, log_extra=log_extra,
                                            clutter_density=0.5))
    for o in outs[1:]:
        assert o.assoc.tobytes() == outs[0].assoc.tobytes()
        assert o.log_increment.tobytes() == outs[0].log_increment.tobytes()
    assert (outs[0].assoc >= 0).any() and (outs[0].assoc < 0).any()


@pytest.mark.parametrize(("n_t", "n_m", "n_u"), [(2, 1, 1), (3, 2, 4), (4, 5, 3)])
def test_update_table_is_update_particles(n_t: int, n_m: int, n_u: int) -> None:
    """Each particle's slot of the (row, target, choice) table is its Kalman update bit for bit."""
    mean, cov, z, _ = particle_problem(n_t + n_m + n_u, n_u, n_t, n_m)
    rng = np.random.default_rng(4)
    cov = cov * rng.uniform(0.5, 2.0, (n_u, n_t, 1, 1))
    R = np.broadcast_to(np.eye(2) * 0.01, (n_t, n_m, 2, 2)) * rng.uniform(0.5, 2, (n_t, n_m, 1, 1))
    inverse = rng.integers(0, n_u, 40)
    assoc = rng.integers(-1, n_m, (40, n_t))
    ps = ParticleSet(mean[inverse], cov[inverse], np.zeros(40), 0)
    plain = update_particles(ps, assoc, z, R)
    nu, _, Si, _ = pair_terms(mean, cov, z, R)
    tab_m, tab_P = update_table(mean, cov, nu, Si)
    slot = (inverse * (n_t * (n_m + 1)))[:, None] + (np.arange(n_t) * (n_m + 1) + 1) + assoc
    assert tab_m[slot].tobytes() == plain.mean.tobytes()
    assert tab_P[slot].tobytes() == plain.cov.tobytes()


@pytest.mark.parametrize(("n_t", "n_m", "n_u"), [(2, 1, 3), (4, 5, 30), (8, 9, 60)])
def test_drawn_updates_are_the_tables_entries(n_t: int, n_m: int, n_u: int) -> None:
    """Only the drawn slots, renumbered: the same entries as the whole table, bit for bit."""
    mean, cov, z, R = particle_problem(n_t * n_m + n_u, n_u, n_t, n_m)
    rng = np.random.default_rng(5)
    nu, _, Si, _ = pair_terms(mean, cov, z, np.broadcast_to(R, (n_t, n_m, 2, 2)))
    inverse = rng.integers(0, n_u, 100)
    assoc = rng.integers(-1, n_m, (100, n_t))
    slot = (inverse * (n_t * (n_m + 1)))[:, None] + (np.arange(n_t) * (n_m + 1) + 1) + assoc
    tab_m, tab_P = update_table(mean, cov, nu, Si)
    got_m, got_P, got_slot = drawn_updates(mean, cov, nu, Si, slot)
    assert got_m.shape[0] == np.unique(slot).size <= tab_m.shape[0]
    assert got_m[got_slot].tobytes() == tab_m[slot].tobytes()
    assert got_P[got_slot].tobytes() == tab_P[slot].tobytes()


def test_coherency_rows_are_the_particles_terms() -> None:
    """Per (Gaussian row, anchors) class, the particles' coherency terms bit for bit."""
    rng = np.random.default_rng(8)
    feet = rng.uniform(0, 2, (4, 2))
    anchor = feet[rng.integers(0, 3, (40, 3))]
    rows = rng.integers(0, 3, 40)
    z = rng.uniform(0, 2, (5, 2))
    base = rng.normal(size=(3, 5))
    base[1, 2] = -np.inf

    def lc(start: np.ndarray, end: np.ndarray) -> np.ndarray:
        return -np.hypot(*(end - start).T)

    plain = particle_coherency(anchor, z, base, lc)
    first, inverse, out = coherency_rows(anchor, z, base, lc, rows)
    assert out[inverse].tobytes() == plain.tobytes()
    assert (rows[first][inverse] == rows).all()
    assert (anchor[first][inverse] == anchor).all()
    assert first.size < 40


@pytest.mark.parametrize("coherency", [False, True])
def test_step_on_distinct_rows_equals_every_particle_its_own_row(coherency: bool) -> None:
    """group_step on the distinct particles is bit for bit the step particle by particle."""
    mean = np.array([[0.0, 0.0, 1.0, 0.0], [0.3, 0.0, -1.0, 0.0], [0.1, 0.4, 0.0, -1.0]])
    cov = np.broadcast_to(np.diag([0.02, 0.02, 0.2, 0.2]), (3, 4, 4)).copy()
    params = RBMCDAFParams()

    def lc(start: np.ndarray, end: np.ndarray) -> np.ndarray:
        return -np.hypot(*(end - start).T)

    runs = []
    masses: list[float] = []
    for plain in (False, True):
        rng = np.random.default_rng(11)
        ps = init_particles(mean, cov, 50, 0, mean[:, 0:2] if coherency else None)
        out = []
        for k in range(1, 12):
            z = np.array([[0.033 * k, 0.01], [0.3 - 0.033 * k, -0.01], [0.1, 0.4 - 0.03 * k]])
            z = z[: 1 + k % 3]
            R = np.broadcast_to(np.eye(2) * 0.01, (z.shape[0], 2, 2))
            if plain:                                  # every particle its own row
                every = np.arange(ps.n_particles)
                ps = ParticleSet(ps.mean, ps.cov, ps.log_weight, ps.stamp_ns, ps.anchor,
                                 (every, every))
            problem = GroupProblem(k * 33_000_000, z, R, 0.5, 0.9, reference=mean,
                                   log_extra=np.zeros((3, z.shape[0])) if coherency else None,
                                   log_coherency=lc if coherency else None)
            res = group_step(ps, problem, params, rng)
            ps = res.particles
            out.append((res.assoc.tobytes(), ps.mean.tobytes(), ps.cov.tobytes(),
                        ps.log_weight.tobytes(), res.ess, res.resampled,
                        None if ps.anchor is None else ps.anchor.tobytes()))
            masses.append(res.mode_mass)
        runs.append(out)
    assert runs[0] == runs[1]
    # the exact report sums the weights per row, not per particle: equal to rounding
    assert masses[:11] == pytest.approx(masses[11:], rel=1e-12)
