"""Simulator speed: the hall preset for 60 s, and cost versus crowd size.

Prints JSON: wall seconds, scans per second, real-time factor (simulated
seconds per wall second), peak people at once; for the ``crowd`` preset with
10, 50, 200 and 500 people, the same numbers for a short run.
"""

from __future__ import annotations

import json
import tempfile
import time

import numpy as np


def _peak(sim: object) -> int:
    gt = sim.gt  # type: ignore[attr-defined]
    return max((s.stop - s.start for _, s in gt.frames()), default=0)


def run() -> dict[str, object]:
    from crowdscan.simulation import simulate, write_simulation
    from crowdscan.simulation.presets import preset
    from crowdscan.simulation.walkers import crowd_motion

    out: dict[str, object] = {}
    t0 = time.perf_counter()
    sim = simulate("hall", duration=60.0, seed=1)
    wall = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        t1 = time.perf_counter()
        write_simulation(sim, tmp)
        write = time.perf_counter() - t1
    hits = np.concatenate(sim.hit_id)
    out["hall_60s"] = {
        "wall_s": round(wall, 3), "write_s": round(write, 3), "scans": len(sim.scans),
        "frames": len(sim.frames), "scans_per_s": round(len(sim.scans) / wall, 1),
        "realtime_factor": round(60.0 / wall, 2), "peak_people": _peak(sim),
        "mean_people": round(len(sim.gt) / max(len(sim.frames), 1), 1),
        "distinct_people": int(np.unique(sim.gt.person_id).size),
        "returns_on_people": round(float(np.mean(hits >= 0)), 4),
        "meets_30s_target": wall <= 30.0,
    }
    scaling = {}
    duration = 5.0
    for n in (10, 50, 200, 500):
        scene = preset("crowd", n, 4)
        t0 = time.perf_counter()
        crowd_motion(scene, np.arange(0.0, duration, 1 / 120), np.random.default_rng(2))
        motion = time.perf_counter() - t0
        t0 = time.perf_counter()
        s = simulate("crowd", duration=duration, seed=2, people=n, scanners=4)
        wall = time.perf_counter() - t0
        scaling[str(n)] = {"wall_s": round(wall, 3), "crowd_model_s": round(motion, 3),
                           "scans": len(s.scans),
                           "scans_per_s": round(len(s.scans) / wall, 1),
                           "ms_per_scan": round(1000 * wall / len(s.scans), 3),
                           "realtime_factor": round(duration / wall, 2)}
    out["crowd_scaling_5s_4_scanners"] = scaling
    return out


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
