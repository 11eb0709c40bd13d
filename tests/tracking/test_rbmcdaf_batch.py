"""The batched RBMC-DAF paths against particle-by-particle oracles, bit for bit.

``JointAssociation.observe`` works on the distinct particles of all sets in one
batch, and ``predict_particles`` / the relabelling on the distinct particles
(``ParticleSet.distinct``); the oracles here compute every particle alone.
"""

from __future__ import annotations

import numpy as np

from crowdscan.tracking import kalman
from crowdscan.tracking.rbmcdaf import JointAssociation, ParticleSet, predict_particles
from crowdscan.tracking.rbmcdaf.particles import distinct_particles, permutations, relabelling
from crowdscan.types import NS_PER_S

FRAME = NS_PER_S // 30
LEAD, Q = 0.12, 0.5


def _set(rng: np.random.Generator, n_t: int, n_hyp: int, stamp: int, known: bool) -> ParticleSet:
    """100 particles, copies of ``n_hyp`` random joint hypotheses of ``n_t`` targets."""
    hm = rng.normal(size=(n_hyp, n_t, 4)) * [1.0, 1.0, 0.5, 0.5]
    hm[:, :, 0] += 0.4 * np.arange(n_t)                 # targets near each other
    A = rng.normal(size=(n_hyp, n_t, 4, 4)) * 0.1
    hc = A @ np.swapaxes(A, -1, -2) + 0.05 * np.eye(4)
    pick = rng.integers(0, n_hyp, size=100)
    w = rng.random(100)
    lw = np.log(w / w.sum())
    distinct = None
    if known:
        first = np.array([np.flatnonzero(pick == h)[0] for h in np.unique(pick)])
        inverse = np.searchsorted(np.unique(pick), pick)
        distinct = (first, inverse)
    return ParticleSet(hm[pick], hc[pick], lw, stamp, None, distinct)


def _oracle(ps: ParticleSet, obs: dict[int, tuple[np.ndarray, np.ndarray]], stamp: int
            ) -> tuple[np.ndarray, np.ndarray]:
    """observe's documented rule, one particle at a time."""
    dt = max(0.0, (stamp - ps.stamp_ns) / NS_PER_S)
    mean, cov = ps.mean.copy(), ps.cov.copy()
    for p in range(ps.n_particles):
        m, P = mean[p], cov[p]
        if dt != 0.0:
            m, P = kalman.predict(m, P, dt, Q)
        body = m[:, 0:2] - LEAD * m[:, 2:4]
        new_m, new_P = m.copy(), P.copy()
        for t, (z, R) in obs.items():
            d2 = np.sum((body - z[None, :]) ** 2, axis=-1)
            if int(np.argmin(d2)) != t:
                continue                       # another target of this particle is nearer
            mo, co = kalman.predict(m[t:t + 1], P[t:t + 1], -LEAD, 0.0)
            mo, co = kalman.update(mo, co, z[None], R[None])
            new_m[t:t + 1], new_P[t:t + 1] = kalman.predict(mo, co, LEAD, 0.0)
        mean[p], cov[p] = new_m, new_P
    return mean, cov


def test_observe_batch_equals_particle_by_particle() -> None:
    rng = np.random.default_rng(7)
    now = 10 * FRAME
    # sets of 2, 3 and 4 targets, last stepped now, one frame and two frames ago;
    # one does not know its copies (found by hashing)
    sets = {(1, 2): _set(rng, 2, 3, now - FRAME, True),
            (3, 4, 5): _set(rng, 3, 2, now, False),
            (6, 7, 8, 9): _set(rng, 4, 4, now - 2 * FRAME, True),
            (10, 11): _set(rng, 2, 2, now - FRAME, True)}       # nobody observed
    ids = np.array([9, 1, 4, 2, 6, 7])
    # each body centre near its target's position in one of the hypotheses, so
    # that particles disagree about who is nearest
    z = np.empty((ids.size, 2))
    for k, i in enumerate(ids.tolist()):
        key = next(key for key in sets if i in key)
        ps, t = sets[key], key.index(i)
        z[k] = ps.mean[k % ps.n_particles, t, 0:2] + 0.05 * rng.normal(size=2)
    R = np.broadcast_to(0.02 * np.eye(2), (ids.size, 2, 2)).copy()
    track_m = rng.normal(size=(ids.size, 4))
    track_c = np.broadcast_to(np.diag([0.05, 0.05, 0.3, 0.3]), (ids.size, 4, 4)).copy()
    ja = JointAssociation(rng=np.random.default_rng(0))
    ja.sets = dict(sets)
    ja.returned = {key: np.zeros((len(key), 4)) for key in sets}
    post, post_cov = ja.observe(ids, z, R, lead=LEAD, q=Q, stamp_ns=now, mean=track_m,
                                cov=track_c)
    # the caller's rows, updated in the particles' batch, are bit for bit their own
    # update
    want_m, want_c = kalman.update_lagged(track_m, track_c, z, R, LEAD)
    assert post.tobytes() == want_m.tobytes()
    assert post_cov.tobytes() == want_c.tobytes()
    took = 0
    for key, ps in sets.items():
        obs = {key.index(i): (z[k], R[k]) for k, i in enumerate(ids.tolist()) if i in key}
        out = ja.sets[key]
        if not obs:
            assert out is ps                    # untouched, still at its own stamp
            continue
        mean, cov = _oracle(ps, obs, now)
        assert out.mean.tobytes() == mean.tobytes()
        assert out.cov.tobytes() == cov.tobytes()
        assert out.stamp_ns == now
        assert out.log_weight is ps.log_weight
        # the carried copies are true copies
        assert out.distinct is not None
        first, inverse = out.distinct
        assert out.mean[first[inverse]].tobytes() == out.mean.tobytes()
        assert out.cov[first[inverse]].tobytes() == out.cov.tobytes()
        # the caller's posteriors are what the next step compares with
        for k, i in enumerate(ids.tolist()):
            if i in key:
                assert ja.returned[key][key.index(i)].tobytes() == post[k].tobytes()
        took += int((out.mean != ps.mean).any(axis=2).sum())
    assert took > 0


def test_observe_one_set_at_a_time_equals_the_batch() -> None:
    rng = np.random.default_rng(11)
    now = 5 * FRAME
    sets = {(1, 2, 3): _set(rng, 3, 3, now - FRAME, True),
            (4, 5): _set(rng, 2, 3, now - FRAME, False)}
    ids = np.array([1, 3, 5, 4])
    z = rng.normal(size=(4, 2))
    R = np.broadcast_to(0.05 * np.eye(2), (4, 2, 2)).copy()
    track_m = np.zeros((4, 4))
    track_c = np.broadcast_to(np.eye(4), (4, 4, 4)).copy()
    batch = JointAssociation(rng=np.random.default_rng(0))
    batch.sets = dict(sets)
    batch.observe(ids, z, R, lead=LEAD, q=Q, stamp_ns=now, mean=track_m, cov=track_c)
    for key, ps in sets.items():
        alone = JointAssociation(rng=np.random.default_rng(0))
        alone.sets = {key: ps}
        alone.observe(ids, z, R, lead=LEAD, q=Q, stamp_ns=now, mean=track_m, cov=track_c)
        assert alone.sets[key].mean.tobytes() == batch.sets[key].mean.tobytes()
        assert alone.sets[key].cov.tobytes() == batch.sets[key].cov.tobytes()


def test_distinct_particles_and_predict() -> None:
    rng = np.random.default_rng(3)
    ps = _set(rng, 3, 4, 0, False)
    first, inverse = distinct_particles(ps.mean, ps.cov)
    assert first.size == np.unique(ps.mean.reshape(100, -1), axis=0).shape[0]
    assert ps.mean[first[inverse]].tobytes() == ps.mean.tobytes()
    assert ps.cov[first[inverse]].tobytes() == ps.cov.tobytes()
    pred = predict_particles(ps, FRAME, Q)
    m, P = kalman.predict(ps.mean, ps.cov, FRAME / NS_PER_S, Q)   # every particle
    assert pred.mean.tobytes() == m.tobytes() and pred.cov.tobytes() == P.tobytes()
    assert pred.distinct is not None
    # one particle changed by a bit: it is no copy any more
    mean = ps.mean.copy()
    mean[first[0] if first[0] != 0 else 1, 0, 0] = np.nextafter(mean[0, 0, 0], np.inf)
    f2, _ = distinct_particles(mean, ps.cov)
    assert f2.size == first.size + 1


def test_relabelling_per_particle() -> None:
    rng = np.random.default_rng(5)
    ps = _set(rng, 3, 5, 0, True)
    ref = ps.mean[0][[2, 0, 1]]
    which = relabelling(ps.mean, ref)
    for p in range(ps.n_particles):
        assert which[p] == relabelling(ps.mean[p:p + 1], ref)[0]
    assert permutations(3)[which[0]].tolist() == [2, 0, 1]
