"""Throughput of ``crowdscan batch``: 8 simulated 60 s recordings on 1 and on 2 Dask workers.

Prints JSON (``make bench`` collects it).  The recordings (``hall``, seeds
0–7, 60 s each) are simulated once; then each round runs the batch into a
fresh folder on a LocalCluster of 1 and of 2 single-threaded worker processes
(started, and their imports warmed, before the clock starts: the cluster's
start-up is reported apart), interleaved, best of :data:`ROUNDS`.  The
throughput is recordings per second of wall time; the target is a ratio
≥ 1.8 for 2 workers on a 2-core machine — measure it on a quiet one: other
load shares the cores (the load average before and after is reported).
``concurrency`` is the tasks' summed wall time over the batch's: how many
ran side by side, whatever the machine's speed.
"""

from __future__ import annotations

import json
import logging
import os
import tempfile
import time
from pathlib import Path
from typing import Any

RECORDINGS = 8
DURATION = 60.0
ROUNDS = 2


def _warm() -> None:
    import crowdscan.app.batch_jobs  # noqa: F401  (the task's imports, once per worker)


def run() -> dict[str, object]:
    from distributed import Client, LocalCluster

    from crowdscan import app
    from crowdscan.app.batch import batch
    from crowdscan.config import Config

    out: dict[str, Any] = {"recordings": RECORDINGS, "duration_s": DURATION, "preset": "hall",
                           "load_average_before": [round(v, 2) for v in os.getloadavg()]}
    with tempfile.TemporaryDirectory(prefix="bench-batch-") as tmp:
        d = Path(tmp)
        recs = []
        t = time.perf_counter()
        for seed in range(RECORDINGS):
            app.simulate("hall", d / f"rec{seed}", duration=DURATION, seed=seed)
            recs.append(d / f"rec{seed}" / "recording.mcap")
        out["simulate_s"] = round(time.perf_counter() - t, 1)
        best: dict[int, float] = {}
        startup: dict[int, float] = {}
        concurrency: dict[int, float] = {}
        for r in range(ROUNDS):
            for n in (1, 2):
                t = time.perf_counter()
                with LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                  dashboard_address=":0", silence_logs=logging.ERROR) as cluster, \
                        Client(cluster, set_as_default=False) as client:
                    client.run(_warm)
                    startup[n] = round(time.perf_counter() - t, 2)
                    t = time.perf_counter()
                    s = batch(Config(), recs, d / f"out{r}-{n}",
                              scheduler=cluster.scheduler_address)
                    wall = time.perf_counter() - t
                assert s.count("ok") == RECORDINGS, [row["error"] for row in s.rows]
                if wall < best.get(n, float("inf")):
                    best[n] = wall
                    concurrency[n] = round(sum(row["wall_s"] for row in s.rows) / wall, 2)
        for n in (1, 2):
            out[f"workers_{n}"] = {"wall_s": round(best[n], 2),
                                   "recordings_per_s": round(RECORDINGS / best[n], 4),
                                   "cluster_start_s": startup[n],
                                   "concurrency": concurrency[n]}
        out["speedup_2_vs_1"] = round(best[1] / best[2], 3)
        out["target_speedup"] = 1.8
    out["load_average_after"] = [round(v, 2) for v in os.getloadavg()]
    return out


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
