"""Scanners of different rates: a slower scanner's returns count as often as it is slower."""

from __future__ import annotations

import numpy as np

from crowdscan.config import Config
from crowdscan.pipeline import LegsDetector, rate_weights
from crowdscan.types import NS_PER_S, Points, Scanner


def _scanner(k: int, scan_time: float) -> Scanner:
    return Scanner(f"/scan_{k}", f"scan_{k}", -1.5, 0.01, 301, 0.05, 20.0,
                   scan_time=scan_time)


def test_rate_weights_round_the_period_ratio() -> None:
    w = rate_weights([_scanner(0, 0.02), _scanner(1, 0.08), _scanner(2, 0.035)])
    assert w is not None and w.tolist() == [1, 4, 2]
    # one rate, one scanner, or an unknown scan_time: no weights
    assert rate_weights([_scanner(0, 0.025), _scanner(1, 0.025)]) is None
    assert rate_weights([_scanner(0, 0.1)]) is None
    assert rate_weights([_scanner(0, 0.02), _scanner(1, 0.0)]) is None


def test_a_slow_scanners_foot_has_the_density_of_a_fast_ones() -> None:
    # a 50 Hz and a 12.5 Hz scanner (weight 4); one foot seen once per scan by each
    scanners = [_scanner(0, 0.02), _scanner(1, 0.08)]
    period = NS_PER_S // 50
    feet = np.array([[0.01, 0.01], [2.01, 0.01]])      # cell centres
    weighted = LegsDetector(Config(), scanners)
    plain = LegsDetector(Config().with_section("accumulation", rate_weighted=False), scanners)
    for k in range(40):
        # the fast scanner sees foot 0 every frame, the slow one foot 1 every 4th
        xy, who = [feet[0]], [0]
        if k % 4 == 0:
            xy.append(feet[1])
            who.append(1)
        pts = Points(np.array(xy), np.array(who), np.zeros(len(who), np.int64))
        for det in (weighted, plain):
            det.step(pts, (k + 1) * period)
    d_w = weighted.accumulator.density_at(feet)
    d_p = plain.accumulator.density_at(feet)
    # window 0.2 s = 10 frames: foot 0 has 1 point per frame; foot 1 2–3 scans of 10
    np.testing.assert_allclose([d_w[0], d_p[0]], 1.0)
    assert 0.2 <= d_p[1] <= 0.3
    np.testing.assert_allclose(d_w[1], 4 * d_p[1])
    assert d_w[1] >= Config().accumulation.min_density > d_p[1]
