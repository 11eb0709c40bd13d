"""The offline stage's cost against the causal pipeline's, on 1, 10 and 60 minutes of ``hall``.

For each duration: ``hall`` (seed 1, ≤ 56 people, 30 Hz) simulated in memory;
the legs pipeline (``Pipeline.step``, rbmcdaf, the background learnt from the
empty scene) run over every frame with a
:class:`~crowdscan.tracking.offline.TrackletCollector` fed each frame's
confirmed tracks and another its tentative ones (``[pipeline]
tentative_history``, as ``crowdscan track`` does); then
:func:`~crowdscan.tracking.offline.run_offline`.
CPU seconds (``time.process_time``: the machine is shared, wall time means
little) of the causal steps, of collecting and of the stage, its share of
the causal cost, the stage's peak of traced memory and the rows it holds,
and the counts (tracklets, cuts, links, rows filled, rows trimmed).

    python benchmarks/bench_offline.py                 # 1, 10 and 60 minutes
    python benchmarks/bench_offline.py --minutes 1 10  # shorter

``run()`` (``make bench``) does 1 and 10 minutes.  Simulating an hour takes
several minutes and about 1 GB of memory for the scans.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import tracemalloc
from typing import Any

from crowdscan.app.tracking import with_history
from crowdscan.background import ReferenceBackground
from crowdscan.config import Config
from crowdscan.pipeline import Pipeline, frames_of
from crowdscan.simulation import simulate
from crowdscan.simulation.writer import background_scans
from crowdscan.tracking.offline import TrackletCollector, run_offline


def measure(minutes: float, seed: int = 1) -> dict[str, Any]:
    """One duration: causal CPU, collecting CPU, the stage's CPU and memory, the counts."""
    sim = simulate("hall", duration=60.0 * minutes, seed=seed)
    cfg = Config().with_pipeline(mode="legs", seed=seed)
    pipe = Pipeline.from_config(cfg, sim.scanners)
    # the reference background from the empty hall, as ``--learn background.mcap`` does
    model = pipe.background
    assert isinstance(model, ReferenceBackground)
    model.learn(background_scans(sim))
    causal = collect = 0.0
    collector = TrackletCollector()
    tentative = TrackletCollector() if cfg.pipeline.tentative_history else None
    for frame in frames_of(sim.scans, sim.frames):
        t0 = time.process_time()
        res = pipe.step(frame)
        t1 = time.process_time()
        collector.add(res.frame.stamp_ns, res.tracks)
        if tentative is not None:
            tentative.add(res.frame.stamp_ns, pipe.tracker.estimates(tentative=True))
        causal += t1 - t0
        collect += time.process_time() - t1
    del sim
    t0 = time.process_time()
    rows = collector.rows()
    if tentative is not None:
        rows = with_history(rows, tentative.rows())
    rows_s = time.process_time() - t0
    held = sum(a.nbytes for a in (rows.frame, rows.track_id, rows.mean, rows.cov,
                                  rows.existence))
    motion = cfg.tracker.motion
    tracemalloc.start()
    t0 = time.process_time()
    result = run_offline(rows, cfg.offline, motion.q, motion.backward_tolerance)
    stage = time.process_time() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    s = result.stats
    offline = collect + rows_s + stage
    return {
        "minutes": minutes, "frames": int(rows.stamp_ns.size), "rows": len(rows),
        "causal_cpu_s": round(causal, 2), "collect_cpu_s": round(collect + rows_s, 2),
        "stage_cpu_s": round(stage, 2), "offline_share": round(offline / causal, 4),
        "rows_mb": round(held / 1e6, 1), "stage_peak_mb": round(peak / 1e6, 1),
        "tracklets": s.tracklets, "cuts": s.cuts, "pieces": s.pieces, "links": s.links,
        "relinked": s.crossed, "people": s.people, "interpolated": s.interpolated,
        "trimmed": s.trimmed,
    }


def run(minutes: tuple[float, ...] = (1.0, 10.0)) -> dict[str, Any]:
    """The benchmark's JSON (``make bench``: 1 and 10 minutes)."""
    return {"note": "CPU seconds on a shared machine; offline_share = (collecting + stage) / "
                    "causal pipeline",
            "hall": [measure(m) for m in minutes]}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, nargs="+", default=[1.0, 10.0, 60.0])
    args = parser.parse_args()
    out = {"hall": []}  # type: dict[str, list[dict[str, Any]]]
    for m in args.minutes:
        out["hall"].append(measure(m))
        print(json.dumps(out["hall"][-1]), file=sys.stderr, flush=True)
    print(json.dumps(out, indent=1))
