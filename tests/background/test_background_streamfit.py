"""The stream's refits: StreamFit against background_ranges, replay_recede against the oracle."""

from __future__ import annotations

import numpy as np
import pytest
from bgsynth import make_scanner, scan_at
from test_background_recede import Oracle

from crowdscan.background import ReferenceBackground, ReferenceParams
from crowdscan.background.ranges import background_ranges
from crowdscan.background.recede import replay_recede
from crowdscan.background.streamfit import StreamFit
from crowdscan.types import FloatArray


def _scene(rng: np.random.Generator, n_scans: int, n_beams: int) -> FloatArray:
    """Walls seen through passers-by, flickering no-returns, standers who leave, NaN; float32."""
    wall = rng.uniform(2.0, 9.8, n_beams)
    r = wall + rng.normal(0.0, 0.01, (n_scans, n_beams))
    r = np.where(rng.random((n_scans, n_beams)) < 0.3, rng.uniform(0.5, 9.0, r.shape), r)
    r[:, : n_beams // 5] = np.where(rng.random((n_scans, n_beams // 5)) < 0.5, np.inf,
                                    r[:, : n_beams // 5])
    stand = rng.integers(0, n_scans, n_beams)                 # someone there until this scan
    r = np.where(np.arange(n_scans)[:, None] < stand[None, :], wall * 0.4, r)
    # a far surface at drifting ranges: the candidate changes now and then
    drift = wall + 0.5 + np.cumsum(rng.normal(0.0, 0.02, (n_scans, n_beams)), axis=0)
    r = np.where(rng.random(r.shape) < 0.15, drift, r)
    r[rng.random(r.shape) < 0.05] = np.nan
    r[:, -2] = np.nan                                         # a dead beam
    r[:, -1] = np.inf                                         # a beam into open space
    return r.astype(np.float32).astype(np.float64)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_stream_fit_is_background_ranges_of_every_scan_so_far(seed: int) -> None:
    rng = np.random.default_rng(seed)
    params = ReferenceParams()
    stack = _scene(rng, 400, 50)
    fit = StreamFit(50, params.margin)
    k = 0
    while k < stack.shape[0]:
        step = int(rng.integers(1, 60))
        for row in stack[k:k + step]:
            fit.add(row, 0)
        k = min(k + step, stack.shape[0])
        np.testing.assert_array_equal(fit.fit(params), background_ranges(stack[:k], params))
        np.testing.assert_array_equal(fit.rows(), stack[:k])
    # a larger return than any before re-keys the sorted returns
    far = stack[:30] * 40.0
    for row in far:
        fit.add(row, 0)
    np.testing.assert_array_equal(fit.fit(params),
                                  background_ranges(np.vstack([stack, far]), params))
    assert not fit.all_nan() and StreamFit(3, 0.08).fit(params).tolist() == [np.inf] * 3


@pytest.mark.parametrize("seed", [4, 5, 6, 7])
def test_replay_recede_is_the_rule_scan_by_scan(seed: int) -> None:
    rng = np.random.default_rng(seed)
    params = ReferenceParams(recede_time=0.3, recede_inf_time=0.6)
    range_max = 10.0
    stack = _scene(rng, 300, 60)
    bg = background_ranges(stack[:40], params)
    bg[rng.random(60) < 0.3] = 1.0                            # some backgrounds far too near
    for n, n_inf in ((3, 6), (5, 5), (30, 150)):
        oracle = Oracle(bg, params, range_max, n, n_inf)
        for row in stack:
            oracle.step(row)
        got = replay_recede(stack, bg, params, range_max, n, n_inf)
        np.testing.assert_array_equal(got, oracle.bg)
        assert np.sum(got != bg) >= (5 if n <= 5 else 1)      # it did recede


def test_frame_pass_while_learning_is_the_per_scan_path() -> None:
    # the stream learns (bootstrap, refits every second, the last at learn_time) while the
    # frames are judged in one pass: the same foreground and backgrounds as scan by scan
    rng = np.random.default_rng(9)
    a, b = make_scanner("/a", n_beams=40, range_max=10.0), make_scanner("/b", n_beams=30,
                                                                          range_max=10.0)
    params = ReferenceParams(learn_time=3.0, bootstrap_time=0.5)
    whole, single = ReferenceBackground([a, b], params), ReferenceBackground([a, b], params)
    stacks = {sc.name: _scene(rng, 60, sc.n_beams) for sc in (a, b)}
    passes = 0
    for k in range(60):
        scans = [scan_at(sc, k, stacks[sc.name][k]) for sc in (a, b)]
        want = [single.foreground(s) for s in scans]
        got = whole.foreground_frame(scans)
        if got is None:
            masks = [whole.foreground(s) for s in scans]
        else:
            passes += 1
            masks = [got[1][part] for part in got[2]]
        for m, w in zip(masks, want, strict=True):
            np.testing.assert_array_equal(m, w)
    for sc in (a, b):
        np.testing.assert_array_equal(whole.background(sc.name), single.background(sc.name))
    assert passes >= 50 and not whole._n_learning      # one pass from the bootstrap on


def test_when_the_scans_are_merged_changes_no_fit() -> None:
    rng = np.random.default_rng(12)
    params = ReferenceParams()
    stack = _scene(rng, 200, 40)
    fits = [StreamFit(40, params.margin, every, phase)
            for every, phase in ((0, 0), (1, 0), (8, 3), (7, 6))]
    for k, row in enumerate(stack):
        for f in fits:
            f.add(row, k)
        if k % 29 == 28:
            want = background_ranges(stack[:k + 1], params)
            for f in fits:
                np.testing.assert_array_equal(f.fit(params), want)
