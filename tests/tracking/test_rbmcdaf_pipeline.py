"""RBMC-DAF in the whole pipeline: seeded simulate → track → evaluate on close pairs."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from crowdscan.config import Config
from crowdscan.evaluation.tracking import Hypotheses, TrackingMetrics, evaluate_tracking
from crowdscan.pipeline import Pipeline, frames_of
from crowdscan.simulation import simulate


def _run(sim: Any, association: str) -> tuple[TrackingMetrics, np.ndarray]:
    pipe = Pipeline(Config().with_pipeline(association=association, seed=5), sim.scanners)
    rows: list[tuple[float, int, float, float]] = []
    times = []
    for fr in frames_of(sim.scans, sim.frames):
        res = pipe.step(fr)
        times.append(fr.stamp_ns / 1e9)
        rows.extend((fr.stamp_ns / 1e9, e.id, float(e.state[0]), float(e.state[1]))
                    for e in res.tracks)
    out = np.array(rows).reshape(-1, 4)
    gt = sim.gt.select(np.flatnonzero(sim.gt.time >= sim.gt.time.min() + 11.0))
    metrics = evaluate_tracking(Hypotheses(out[:, 0], out[:, 1].astype(np.int64), out[:, 2],
                                           out[:, 3]), gt, frame_times=np.array(times))
    return metrics, out


@pytest.fixture(scope="module")
def corridor() -> Any:
    # two-way flow in a 3 m corridor, 30 % of the people walking in pairs
    return simulate("corridor", duration=20.0, seed=3)


def test_rbmcdaf_pipeline_reproducible_with_metric_floor(corridor: Any) -> None:
    rb, out1 = _run(corridor, "rbmcdaf")
    _, out2 = _run(corridor, "rbmcdaf")
    np.testing.assert_array_equal(out1, out2)          # same seed, same tracks
    assert out1.shape[0] > 1000
    ind, _ = _run(corridor, "independent")
    # measured 0.46 (rbmcdaf) and 0.51 (independent): joint association does
    # not beat the independent one on this corridor (docs/results.md)
    assert rb.mota > 0.35 and ind.mota > 0.35
    assert abs(rb.mota - ind.mota) < 0.15
