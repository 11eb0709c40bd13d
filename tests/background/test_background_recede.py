"""Receding reference background: the index-array bookkeeping against a per-beam oracle."""

from __future__ import annotations

import numpy as np
from bgsynth import make_scanner, scan_at

from crowdscan.background import ReferenceBackground, ReferenceParams
from crowdscan.types import FloatArray

NO_CANDIDATE, NO_RETURN = -1.0e12, 1.0e12


class Oracle:
    """The recede rule of ReferenceParams, beam by beam in plain Python (slow, obvious)."""

    def __init__(self, bg: FloatArray, params: ReferenceParams, range_max: float,
                 n: int, n_inf: int) -> None:
        self.p, self.range_max, self.n, self.n_inf = params, range_max, n, n_inf
        self.bg = [float(b) for b in bg]
        self.cand = [NO_CANDIDATE] * len(self.bg)
        self.count = [0] * len(self.bg)

    def bounds(self, b: int) -> tuple[float, float]:
        bg = self.bg[b]
        if not np.isfinite(bg):
            return np.inf, np.inf
        m = self.p.margin + self.p.range_factor * bg
        return bg - m, bg + m

    def step(self, r: FloatArray) -> list[bool]:
        for b, x in enumerate(r.tolist()):
            lo, hi = self.bounds(b)
            if self.count[b] and lo <= x <= hi:
                self.count[b] = 0
            if x > hi:
                xf = min(x, NO_RETURN)
                if abs(xf - self.cand[b]) <= self.p.margin / 2:
                    self.count[b] += 1
                else:
                    self.count[b], self.cand[b] = 1, xf
                slow = xf == NO_RETURN and self.bg[b] > self.p.limit_fraction * self.range_max
                if self.count[b] >= (self.n_inf if slow else self.n):
                    self.bg[b] = np.inf if self.cand[b] == NO_RETURN else self.cand[b]
                    self.count[b], self.cand[b] = 0, NO_CANDIDATE
        return [x < self.bounds(b)[0] for b, x in enumerate(r.tolist())]


def test_recede_matches_per_beam_oracle() -> None:
    rng = np.random.default_rng(7)
    sc = make_scanner(n_beams=40, range_max=10.0)            # 10 Hz
    params = ReferenceParams(recede_time=0.3, recede_inf_time=0.6)   # 3 and 6 scans
    model = ReferenceBackground([sc], params)
    wall = np.where(np.arange(40) < 10, 9.5, 5.0)            # beams 0-9 near the range limit
    learn = np.tile(wall, (20, 1))
    learn[:, 20:25] = 2.0                                    # someone stood there while learning
    model.learn(scan_at(sc, k, row) for k, row in enumerate(learn))
    oracle = Oracle(model.background("/scan"), params, sc.range_max, 3, 6)
    adopted = 0
    for k in range(400):
        r = wall + rng.normal(0.0, 0.005, 40)
        r[20:25] = np.where(rng.random(5) < 0.8, r[20:25], 1.5)   # gone, now and then occluded
        r[:10] = np.where(rng.random(10) < 0.6, np.inf, r[:10])    # the far wall flickers
        r[30:35] = np.where(rng.random(5) < 0.5, 7.0 + rng.random(5) * 0.1, r[30:35])
        r[rng.random(40) < 0.05] = np.nan
        r[rng.random(40) < 0.1] = 1.0                                # people
        before = model.background("/scan")
        fg = model.foreground(scan_at(sc, 20 + k, r))
        adopted += before is not model.background("/scan")
        assert fg.tolist() == oracle.step(r), k
        np.testing.assert_array_equal(model.background("/scan"), oracle.bg)
    assert adopted >= 3                                      # the stream did recede
    assert np.all(model.background("/scan")[20:25] > 4.9)    # the stander's beams repaired


def test_frame_pass_matches_per_scan_oracles() -> None:
    # two scanners at different rates (other recede counts), one pass over both, now and
    # then a scan on its own: the shared counts must stay those of the per-beam oracle
    rng = np.random.default_rng(11)
    a = make_scanner("/a", n_beams=30, range_max=10.0, rate=10.0)     # 3 / 6 scans
    b = make_scanner("/b", n_beams=20, range_max=10.0, rate=20.0)     # 6 / 12 scans
    params = ReferenceParams(recede_time=0.3, recede_inf_time=0.6)
    model = ReferenceBackground([a, b], params)
    walls = {"/a": np.where(np.arange(30) < 8, 9.5, 5.0), "/b": np.full(20, 6.0)}
    learn = {"/a": np.tile(walls["/a"], (20, 1)), "/b": np.tile(walls["/b"], (20, 1))}
    learn["/a"][:, 15:20] = 2.0
    learn["/b"][:, 5:10] = 3.0
    for sc in (a, b):
        model.learn(scan_at(sc, k, row) for k, row in enumerate(learn[sc.name]))
    learned = [model.background(sc.name) for sc in (a, b)]
    oracles = {sc.name: Oracle(model.background(sc.name), params, 10.0, n, 2 * n)
               for sc, n in ((a, 3), (b, 6))}
    assert model.foreground_frame([scan_at(b, 0, walls["/b"])]) is None
    assert model.foreground_frame([scan_at(b, 0, walls["/b"]),
                                   scan_at(a, 0, walls["/a"])]) is None
    for k in range(300):
        scans = []
        for sc in (a, b):
            n = sc.n_beams
            r = walls[sc.name] + rng.normal(0.0, 0.005, n)
            r = np.where(rng.random(n) < 0.3, np.inf, r)
            r = np.where(rng.random(n) < 0.2, 7.5 + 0.01 * rng.random(n), r)
            r[rng.random(n) < 0.1] = np.nan
            r[rng.random(n) < 0.1] = 1.0
            scans.append(scan_at(sc, 20 + k, r))
        want = [oracles[s.scanner.name].step(s.ranges) for s in scans]
        if k % 7 == 3:
            got = [model.foreground(s).tolist() for s in scans]
        else:
            whole = model.foreground_frame(scans)
            assert whole is not None
            ranges, fg, parts = whole
            assert ranges.tobytes() == np.concatenate([s.ranges for s in scans]).tobytes()
            got = [fg[p].tolist() for p in parts]
        assert got == want, k
        for sc in (a, b):
            np.testing.assert_array_equal(model.background(sc.name), oracles[sc.name].bg)
    for sc, first in zip((a, b), learned, strict=True):
        assert np.count_nonzero(model.background(sc.name) != first) >= 3   # both receded
