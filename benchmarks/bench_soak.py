"""Soak: an hour of ``hall`` streamed through ``Pipeline.step`` in flat memory and flat cost.

The recording is generated on the fly, never written to disk and never held
whole: ``hall`` (4 scanners × 361 beams, 30 Hz, ≈ 50 people) is simulated
one minute at a time (seed ``seed + k`` for minute ``k``, stamps shifted to
follow on), each minute's frames are stepped and the minute is dropped.  At
a minute's boundary the people of the next minute appear where its seed puts
them (the tracker sees ≈ 50 people leave and ≈ 50 arrive); the background
and the tracker's state run on.  The pipeline is the default legs pipeline
(RBMC-DAF) as a live stream: no first pass, the reference background learns
its first second.

Every 5 minutes of stream: the resident memory (``/proc/self/statm``, after
``gc.collect`` and ``malloc_trim``; the peak beside it) and
the CPU milliseconds per frame of ``Pipeline.step`` over those 5 minutes
(``time.process_time``: the machine is shared, wall time means little).
Reported: ``rss_growth`` = last mark / first mark − 1 (flat: within 10 %),
``cost_ratio`` = the last 5 minutes' cost per frame over the first's.

    python benchmarks/bench_soak.py               # 60 minutes
    python benchmarks/bench_soak.py --minutes 20

``run()`` (``make bench``) streams 10 minutes.
"""

from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import gc
import json
import os
import resource
import sys
import time
from collections.abc import Iterator
from typing import Any

from crowdscan.config import Config
from crowdscan.pipeline import Pipeline, frames_of
from crowdscan.simulation import make_scene, run_scene
from crowdscan.types import Frame, Scan, Scanner

NS_PER_MINUTE = 60 * 10**9
MARK_MINUTES = int(os.environ.get("SOAK_MARK", "5"))


def rss_mb() -> float:
    """This process's resident memory now, MB (Linux ``/proc/self/statm``).

    After a garbage collection and glibc's ``malloc_trim``: without them the
    figure also holds freed memory the allocator kept (the first hour's
    marks went 224–305 MB and back with no trend).
    """
    gc.collect()
    libc = ctypes.util.find_library("c")
    if libc is not None and hasattr(ctypes.CDLL(libc), "malloc_trim"):
        ctypes.CDLL(libc).malloc_trim(0)
    with open("/proc/self/statm", encoding="ascii") as f:
        pages = int(f.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 1e6


def stream(minutes: int, seed: int) -> tuple[tuple[Scanner, ...], Iterator[list[Frame]]]:
    """The scanners, and ``minutes`` one-minute lists of frames of ``hall``, made one at a time."""
    scene = make_scene("hall")
    scanners = scene.scanner_list()

    def minutes_of() -> Iterator[list[Frame]]:
        for k in range(minutes):
            sim = run_scene(scene, 60.0, seed + k)
            shift = k * NS_PER_MINUTE
            scans = [Scan(scanners[int(s)], scan.stamp_ns + shift, scan.ranges, scan.index)
                     for scan, s in zip(sim.scans, sim.scanner_index, strict=True)]
            frames = [Frame(f.stamp_ns, f.scans, f.index + k * len(sim.frames))
                      for f in frames_of(scans, sim.frames)]
            del sim, scans   # only the frames live on, and only until they are stepped
            yield frames
            del frames

    return scanners, minutes_of()


def soak(minutes: int, seed: int = 1) -> dict[str, Any]:
    """Stream ``minutes`` minutes of ``hall``; the marks every 5 minutes and the summary."""
    scanners, chunks = stream(minutes, seed)
    pipe = Pipeline.from_config(Config().with_pipeline(mode="legs", seed=seed), scanners)
    marks: list[dict[str, Any]] = []
    cpu = 0.0
    frames = tracks = 0
    sim_cpu = 0.0
    t_sim = time.process_time()
    for k, chunk in enumerate(chunks, start=1):
        sim_cpu += time.process_time() - t_sim
        for frame in chunk:
            t0 = time.process_time()
            res = pipe.step(frame)
            cpu += time.process_time() - t0
            frames += 1
            tracks += len(res.tracks)
        del chunk
        if k % MARK_MINUTES == 0 or k == minutes:
            marks.append({"minute": k, "rss_mb": round(rss_mb(), 1),
                          "ms_per_frame": round(1000.0 * cpu / max(frames, 1), 3),
                          "mean_tracks": round(tracks / max(frames, 1), 1)})
            print(f"  soak: minute {k}: {marks[-1]}", file=sys.stderr, flush=True)
            cpu, frames, tracks = 0.0, 0, 0
        t_sim = time.process_time()
    rss = [m["rss_mb"] for m in marks]
    cost = [m["ms_per_frame"] for m in marks]
    return {"minutes": minutes, "seed": seed, "marks": marks,
            "rss_growth": round(rss[-1] / rss[0] - 1.0, 4),
            "rss_spread": round(max(rss) / min(rss) - 1.0, 4),
            "cost_ratio": round(cost[-1] / cost[0], 3),
            "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3, 1),
            "restarts": pipe.restarts, "simulation_cpu_s": round(sim_cpu, 1),
            "timing": "CPU time (time.process_time); machine shared"}


def run() -> dict[str, object]:
    """``make bench``: 10 minutes."""
    return soak(10)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=int, default=60)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    print(json.dumps(soak(args.minutes, args.seed), indent=2))
