"""Full legs pipeline, stage by stage (ms per frame), on ``hall`` and against crowd size.

- ``hall``: the [C] set-up (4 scanners × 361 beams, 30 Hz, ≈ 50 people), 20 s
  simulated, the reference background learning the first 2 s; per-stage
  milliseconds per frame over the frames after learning, the real-time
  factor at 30 Hz, and the tracking metrics of that run.
- ``crowd``: the ``crowd`` preset with 10, 50, 200, 500 people (floor grows
  with the crowd), 6 s each, same stages.

Independent association; simulation time is not counted.
"""

from __future__ import annotations

import dataclasses
import json
import time
from typing import Any

import numpy as np

from crowdscan.config import Config
from crowdscan.evaluation.tracking import Hypotheses, evaluate_tracking
from crowdscan.pipeline import Pipeline, frames_of
from crowdscan.simulation import simulate

LEARN = 2.0
STAGES = ("background", "points", "detect", "track")


def _run(sim: Any, learn: float) -> dict[str, Any]:
    cfg = Config().with_pipeline(mode="legs")
    cfg = cfg.replace(reference=dataclasses.replace(cfg.reference, learn_time=learn))
    pipe = Pipeline.from_config(cfg, sim.scanners)
    t_first = None
    sums = dict.fromkeys(STAGES, 0.0)
    n = 0
    wall = 0.0
    rows: list[tuple[float, int, float, float]] = []
    times: list[float] = []
    max_tracks = 0
    for frame in frames_of(sim.scans, sim.frames):
        t0 = time.perf_counter()
        res = pipe.step(frame)
        dt = time.perf_counter() - t0
        t = frame.stamp_ns / 1e9
        t_first = t if t_first is None else t_first
        times.append(t)
        rows += [(t, e.id, float(e.state[0]), float(e.state[1])) for e in res.tracks]
        if t - t_first < learn + 0.5:
            continue  # the background is still learning: nothing to detect yet
        n += 1
        wall += dt
        max_tracks = max(max_tracks, len(res.tracks))
        for k in STAGES:
            sums[k] += res.timings.get(k, 0.0)
    ms = {k: round(1000.0 * v / max(n, 1), 3) for k, v in sums.items()}
    total = 1000.0 * wall / max(n, 1)
    out: dict[str, Any] = {"frames": n, "ms_per_frame": round(total, 3), "stages_ms": ms,
                           "real_time_factor_30hz": round((1000.0 / 30.0) / total, 1),
                           "max_confirmed_tracks": max_tracks}
    a = np.array(rows, dtype=float).reshape(-1, 4)
    hyp = Hypotheses(a[:, 0], a[:, 1].astype(np.int64), a[:, 2], a[:, 3])
    gt = sim.gt.select(np.flatnonzero(sim.gt.time >= sim.gt.time.min() + learn + 2.0))
    out["_metrics"] = evaluate_tracking(hyp, gt, frame_times=np.array(times))
    return out


def run() -> dict[str, object]:
    """Measure; returns a JSON-ready dict."""
    hall = simulate("hall", duration=20.0, seed=1)
    h = _run(hall, LEARN)
    m = h.pop("_metrics")
    h["people_at_once_max"] = int(np.unique(hall.gt.time, return_counts=True)[1].max())
    h["mota"] = round(m.mota, 3)
    h["idf1"] = round(m.idf1, 3)
    result: dict[str, object] = {"hall": h}
    growth: dict[str, object] = {}
    for people in (10, 50, 200, 500):
        sim = simulate("crowd", duration=6.0, seed=1, people=people)
        r = _run(sim, 1.0)
        r.pop("_metrics")
        growth[str(people)] = r
    result["crowd_growth"] = growth
    return result


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
