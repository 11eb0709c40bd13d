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


def test_rbmcdaf_changes_the_tracks_where_people_are_close() -> None:
    """On a crowd (60 people, seed 3) RBMC-DAF's tracks differ from the independent
    association's — first in frame 35 (measured), on a track 0.64 m from another: a
    close group, the only place the joint association acts ([C] §6.3).  (On a short
    ``hall`` run no group is ambiguous enough and the two are byte-identical.)"""
    sim = simulate("crowd", duration=6.0, seed=3, people=60)
    runs = {}
    for association in ("rbmcdaf", "independent"):
        pipe = Pipeline.from_config(Config().with_pipeline(mode="legs",
                                                           association=association),
                                    sim.scanners)
        pipe.prepare(sim.scans)
        runs[association] = [{e.id: e.state[:2].tolist() for e in r.tracks}
                             for r in pipe.run(frames_of(sim.scans, sim.frames))]
    rb, ind = runs["rbmcdaf"], runs["independent"]
    differ = [k for k, (a, b) in enumerate(zip(rb, ind, strict=True)) if a != b]
    assert differ and 10 <= differ[0] <= 60, differ[:3]
    a, b = rb[differ[0]], ind[differ[0]]
    changed = [i for i in a.keys() | b.keys() if a.get(i) != b.get(i)]
    xy = np.array(list(b.values()))
    for i in changed:
        p = np.array(a.get(i) or b[i])
        others = np.sort(np.hypot(*(xy - p).T))
        assert others[1 if i in b else 0] < 1.0, (i, others[:3])
