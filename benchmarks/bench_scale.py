"""Scale: 500 people, 4 scanners at 30 Hz — CPU milliseconds per frame against the 33 ms budget.

The ``crowd`` preset with 500 people (a square floor of ≈ 6 m² each, 4
scanners around it, 30 Hz), 8 s simulated in memory (seed 1); the legs
pipeline as ``crowdscan track`` runs it on a file (the background's first
pass over the whole recording, then ``Pipeline.step`` frame by frame), once
with RBMC-DAF (the default) and once with the independent association.
Per frame after the first second: CPU milliseconds of ``Pipeline.step``
(``time.process_time``, one process on one core; the machine is shared, wall
time means little — so are the stages' wall-clock timings, left out), the
confirmed tracks and the MOTA / IDF1 from the second second on.
``real_time`` says whether the mean is within 1000 / 30 ms.

    python benchmarks/bench_scale.py [--people 500] [--duration 8]
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from crowdscan.config import Config
from crowdscan.evaluation.tracking import Hypotheses, evaluate_tracking
from crowdscan.pipeline import Pipeline, frames_of
from crowdscan.simulation import Simulation, simulate

BUDGET_MS = 1000.0 / 30.0
WARM_S = 1.0


def measure(sim: Simulation, association: str) -> dict[str, Any]:
    """One association on ``sim``: CPU ms per frame, tracks, metrics."""
    pipe = Pipeline.from_config(Config().with_pipeline(mode="legs", association=association),
                                sim.scanners)
    pipe.prepare(sim.scans)
    t_first = sim.scans[0].stamp_ns / 1e9
    cpu: list[float] = []
    rows: list[tuple[float, int, float, float]] = []
    times: list[float] = []
    n_tracks: list[int] = []
    for frame in frames_of(sim.scans, sim.frames):
        t0 = time.process_time()
        res = pipe.step(frame)
        dt = time.process_time() - t0
        t = frame.stamp_ns / 1e9
        times.append(t)
        rows += [(t, e.id, float(e.state[0]), float(e.state[1])) for e in res.tracks]
        if t - t_first < WARM_S:
            continue
        cpu.append(dt)
        n_tracks.append(len(res.tracks))
    a = np.array(rows, dtype=float).reshape(-1, 4)
    hyp = Hypotheses(a[:, 0], a[:, 1].astype(np.int64), a[:, 2], a[:, 3])
    gt = sim.gt.select(np.flatnonzero(sim.gt.time >= sim.gt.time.min() + 2 * WARM_S))
    m = evaluate_tracking(hyp, gt, frame_times=np.array(times))
    ms = 1000.0 * np.array(cpu)
    return {"frames": len(cpu), "cpu_ms_per_frame": round(float(ms.mean()), 2),
            "cpu_ms_p95": round(float(np.percentile(ms, 95)), 2),
            "real_time": bool(ms.mean() <= BUDGET_MS),
            "mean_confirmed_tracks": round(float(np.mean(n_tracks)), 1),
            "mota": round(m.mota, 3), "idf1": round(m.idf1, 3)}


def scale(people: int = 500, duration: float = 8.0, seed: int = 1) -> dict[str, Any]:
    """Both associations on one ``crowd`` simulation of ``people``."""
    sim = simulate("crowd", duration=duration, seed=seed, people=people)
    present = np.unique(sim.gt.time, return_counts=True)[1]
    out: dict[str, Any] = {"people": people, "scanners": len(sim.scanners),
                           "beams": int(sim.scans[0].ranges.size), "duration_s": duration,
                           "seed": seed, "people_present_max": int(present.max()),
                           "budget_ms": round(BUDGET_MS, 2),
                           "timing": "CPU time (time.process_time); machine shared"}
    for association in ("rbmcdaf", "independent"):
        out[association] = measure(sim, association)
    return out


def run() -> dict[str, object]:
    """``make bench``: 500 people, 8 s."""
    return scale()


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--people", type=int, default=500)
    ap.add_argument("--duration", type=float, default=8.0)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    print(json.dumps(scale(args.people, args.duration, args.seed), indent=2))
