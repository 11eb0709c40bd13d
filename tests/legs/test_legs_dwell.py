"""The stance-foot test means the same at 10, 30 and 40 Hz (issue 6, [C] §4.2)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from crowdscan.legs.accumulation import AccumulationParams, Accumulator
from crowdscan.types import NS_PER_S, Points

SPEED = 1.3  # m/s, the walker's body
STEP = 0.54  # s, one step: a foot stands for STEP, then swings for STEP
LATERAL = 0.09  # m, each foot beside the line of progress
DURATION = 5.0  # s


def plants(foot: int) -> list[tuple[float, float, np.ndarray]]:
    """(stance start, stance end, position) of every plant of ``foot`` (0 or 1)."""
    out = []
    for k in range(-1, int(DURATION / (2 * STEP)) + 2):
        t0 = (2 * k + foot) * STEP
        x = SPEED * (t0 + 0.5 * STEP)
        out.append((t0, t0 + STEP, np.array([x, LATERAL if foot == 0 else -LATERAL])))
    return out


def foot_at(foot: int, t: float) -> np.ndarray:
    """Stance: the plant; swing (2.6 m/s): linear from one plant to the next."""
    ps = plants(foot)
    for (t0, t1, p), (_, _, q) in itertools.pairwise(ps):
        if t0 <= t < t1:
            return p
        if t1 <= t < t1 + STEP:
            out: np.ndarray = p + (q - p) * (t - t1) / STEP
            return out
    raise AssertionError(t)


def frame(rng: np.random.Generator, t: float, n: int) -> np.ndarray:
    """``n`` returns on the near side of each 10 cm foot (dense: a close scanner)."""
    lateral = np.linspace(-0.04, 0.04, n)
    feet = [foot_at(j, t) + np.stack((np.zeros(n), lateral), axis=1) for j in (0, 1)]
    xy = np.vstack(feet)
    return xy + rng.normal(0.0, 0.005, xy.shape)


def walk(rate: float, params: AccumulationParams) -> tuple[list[tuple[float, np.ndarray]],
                                                             int]:
    """Run the walker at ``rate``: the new measurements (time, xy) and the steps due."""
    rng = np.random.default_rng(int(rate))
    acc = Accumulator(params)
    period = 1.0 / rate
    news = []
    for k in range(int(DURATION * rate)):
        t = k * period
        xy = frame(rng, t, 8)
        d = acc.step(Points(xy, np.zeros(len(xy), np.int64), np.arange(len(xy))),
                     round(t * NS_PER_S) + 1)
        news += [(t, p) for p in d.xy[d.new]]
    # the steps that stand while the detector runs (the period is known from the 5th frame)
    ready = 5 * period
    steps = [p for j in (0, 1) for t0, t1, p in plants(j)
             if t1 > ready + 0.1 and t0 < DURATION - 0.1]
    return news, len(steps)


def stance_only(news: list[tuple[float, np.ndarray]]) -> None:
    """Every new measurement is a stance foot (none from the swing), during its stance."""
    for t, p in news:
        near = [(t0, t1) for j in (0, 1) for t0, t1, q in plants(j)
                if np.hypot(*(p - q)) < 0.04]
        assert near, (t, p)
        assert any(t0 <= t < t1 for t0, t1 in near), (t, p)


@pytest.mark.parametrize("rate", [10.0, 30.0, 40.0])
def test_one_new_measurement_per_step_at_every_rate(rate: float) -> None:
    """With a dwell of 0.15 s (2 frames at 10 Hz, 5–6 at 30–40 Hz): same result."""
    news, steps = walk(rate, AccumulationParams(dwell=0.15))
    assert 0.8 * steps <= len(news) <= 1.2 * steps, (len(news), steps)
    stance_only(news)


def test_default_dwell_at_30_and_40_hz_and_what_it_gives_at_10() -> None:
    for rate in (30.0, 40.0):
        news, steps = walk(rate, AccumulationParams())
        assert 0.8 * steps <= len(news) <= 1.2 * steps, (rate, len(news), steps)
        stance_only(news)
    # the default dwell (0.05 s) is one 10 Hz frame: a dense swing foot is new
    # there too (one frame cannot tell it from a landing) — a known trade-off
    news, steps = walk(10.0, AccumulationParams())
    assert len(news) > 3 * steps
