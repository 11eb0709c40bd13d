"""The vectorised measures against plain per-row loops, on random walks (hypothesis)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from crowdscan.analytics.crossings import crossings
from crowdscan.analytics.density import density_map
from crowdscan.analytics.occupancy import inside_zones, occupancy, visits
from crowdscan.analytics.samples import Bins, Samples, Timeline
from crowdscan.analytics.zones import Line, Zone

FRAME = 0.1


def _walks(seed: int, people: int, frames: int) -> Samples:
    """Random walks on a 0.1 s grid of frames, each person present for a random span."""
    rng = np.random.default_rng(seed)
    rows = []
    for p in range(people):
        a = int(rng.integers(0, frames - 2))
        b = int(rng.integers(a + 2, frames + 1))
        xy = rng.uniform(-2, 2, 2) + np.cumsum(rng.normal(0, 0.25, (b - a, 2)), axis=0)
        t = FRAME * np.arange(a, b)
        keep = rng.random(b - a) > 0.1             # the track is not reported in some frames
        keep[0] = True
        v = rng.normal(0, 1, (b - a, 2))
        rows += [(p + 10, t[k], *xy[k], *v[k]) for k in np.flatnonzero(keep)]
    arr = np.array(rows)
    return Samples.of(arr[:, 0].astype(np.int64), arr[:, 1], arr[:, 2], arr[:, 3], arr[:, 4],
                      arr[:, 5])


def _reference_crossings(s: Samples, line: Line, h: float) -> list[tuple[int, bool, float]]:
    """One person at a time, one row at a time: (person, forward, time)."""
    d = (line.b - line.a) / line.length
    n = np.array([-d[1], d[0]])
    out = []
    for p in np.unique(s.person):
        idx = np.flatnonzero(s.person == p)
        side, through_t = 0, None
        prev = None
        for i in idx:
            pos = np.array([s.x[i], s.y[i]])
            sd, u = float(n @ (pos - line.a)), float(d @ (pos - line.a))
            if prev is not None:
                ps, pu, pt = prev
                if (ps >= 0) != (sd >= 0):
                    f = ps / (ps - sd)
                    if 0 <= pu + f * (u - pu) <= line.length:
                        through_t = pt + f * (s.time[i] - pt)
            prev = (sd, u, s.time[i])
            st_ = 1 if sd > h else -1 if sd < -h else 0
            if st_ == 0:
                continue
            if side != 0 and st_ != side and through_t is not None:
                out.append((int(p), st_ > 0, float(through_t)))
            side, through_t = st_, None
    return out


@settings(max_examples=60)
@given(st.integers(0, 10_000), st.integers(1, 6), st.floats(0.0, 0.5))
def test_crossings_agree_with_a_per_row_loop(seed: int, people: int, h: float) -> None:
    s = _walks(seed, people, 120)
    line = Line("l", np.array([-1.0, -1.5]), np.array([0.5, 1.5]))
    got = crossings(s, (line,), h)
    ref = sorted(_reference_crossings(s, line, h), key=lambda r: r[2])
    assert [(int(p), bool(f)) for p, f in zip(got.person, got.forward, strict=True)] == \
        [(p, f) for p, f, _ in ref]
    np.testing.assert_allclose(got.time, [t for _, _, t in ref], atol=1e-9)
    # binning: every crossing in exactly one bin of its direction
    tl = Timeline.of(np.arange(0, 12.0, FRAME))
    counts = got.binned(1, Bins.of(tl, 2.5))
    assert counts[0, :, 0].sum() == sum(f for _, f, _ in ref)
    assert counts[0, :, 1].sum() == sum(not f for _, f, _ in ref)


def _reference_visits(s: Samples, inside: np.ndarray, gap: float
                      ) -> list[tuple[int, float, float, bool]]:
    out = []
    for p in np.unique(s.person):
        idx = np.flatnonzero(s.person == p)
        runs: list[list[int]] = []
        for k, i in enumerate(idx):
            if inside[i] and (k == 0 or not inside[idx[k - 1]]):
                runs.append([k, k])
            elif inside[i]:
                runs[-1][1] = k
        merged: list[list[int]] = []
        for r in runs:
            if merged and s.time[idx[r[0]]] - s.time[idx[merged[-1][1]]] < gap:
                merged[-1][1] = r[1]
            else:
                merged.append(list(r))
        for a, b in merged:
            out.append((int(p), float(s.time[idx[a]]), float(s.time[idx[b]]),
                        a > 0 and b < len(idx) - 1))
    return out


@settings(max_examples=60)
@given(st.integers(0, 10_000), st.integers(1, 6), st.floats(0.0, 1.0))
def test_visits_and_occupancy_agree_with_loops(seed: int, people: int, gap: float) -> None:
    s = _walks(seed, people, 120)
    zone = Zone("z", np.array([[-1.0, -1.0], [1.5, -0.5], [1.0, 1.5], [-0.5, 0.8]]))
    inside = inside_zones(s, (zone,))
    v = visits(s, inside, gap)
    ref = _reference_visits(s, inside[0], gap)
    assert [(int(p), float(a), float(b), bool(c)) for p, a, b, c in
            zip(v.person, v.entry, v.exit, v.complete, strict=True)] == ref
    tl = Timeline.of(np.arange(0, 12.0, FRAME))
    bins = Bins.of(tl, 2.5)
    occ = occupancy(s, inside, tl, bins)
    for f, t in enumerate(tl.times):
        at = np.abs(s.time - t) < 1e-9
        assert occ.per_frame[0, f] == int((at & inside[0]).sum())
    for b in range(len(bins)):
        sel = (tl.times >= bins.start[b]) & (tl.times < bins.end[b])
        assert occ.bin_max[0, b] == occ.per_frame[0, sel].max()
        np.testing.assert_allclose(occ.bin_mean[0, b], occ.per_frame[0, sel].mean())
    # person-seconds: every row inside stands for one frame
    np.testing.assert_allclose(occ.person_seconds.sum(), inside[0].sum() * FRAME)


def test_density_map_counts_time_per_cell() -> None:
    s = _walks(3, 5, 100)
    tl = Timeline.of(np.arange(0, 10.0, FRAME))
    dm = density_map(s, tl, (-20.0, 20.0, -20.0, 20.0), 0.5)
    assert dm.outside == 0.0
    np.testing.assert_allclose(dm.person_seconds, len(s) * FRAME)
    # the cell of one row
    i, j = int(np.floor((s.x[0] + 20) / 0.5)), int(np.floor((s.y[0] + 20) / 0.5))
    assert dm.value[j, i] >= FRAME / 0.25 - 1e-12
    small = density_map(s, tl, (-0.5, 0.5, -0.5, 0.5), 0.5)
    np.testing.assert_allclose(small.person_seconds + small.outside, len(s) * FRAME)


def test_bins_are_aligned_and_clipped() -> None:
    tl = Timeline.of(np.arange(12.3, 130.0, 0.5))
    b = Bins.of(tl, 60.0)
    assert b.start.tolist() == [12.3, 60.0, 120.0]
    assert b.end.tolist()[:2] == [60.0, 120.0]
    assert abs(b.end[-1] - 130.3) < 1e-9            # the last frame (129.8) + its period
    assert b.index(np.array([12.3, 59.99, 60.0, 129.6])).tolist() == [0, 0, 1, 2]
