"""``crowdscan live`` latency: a scan's arrival → its step published, 4 scanners × 30 Hz, 60 people.

The ``crowd`` preset with 60 people and 4 scanners (30 Hz), 20 s simulated
(seed 11), written as a recording and replayed at its own pace
(``Replay(speed=1)``: each scan *arrives* — is pushed — at its stamp's
time) through :func:`crowdscan.app.live.live` with every sink on: the files
(``--out``), a Foxglove server (no client) and the zenoh publishers
(``--publish``, connected to a second zenoh peer on localhost that
subscribes to everything).  Published = every sink has returned.

Reported, over the frames after the first 2 s (``LATENCY_SKIP_S``: the
period's warm-up burst, the 1 s background bootstrap), median and 99th
percentile, ms:

- ``frame_latency_ms`` — the target's measure: from the arrival of a frame's
  *newest* scan (the one that completes it) to the frame published;
- ``scan_latency_ms`` — from each scan's arrival: the scanners are not
  synchronised, so a frame's older scans also wait, up to a period, for the
  others (frame assembly), before any processing;
- ``step_cpu_ms`` / ``pipeline_cpu_ms`` — CPU time of the stepping thread per
  frame: the pipeline and every sink / the pipeline alone (what an idle core
  would take);

and the frames dropped behind, the frame period, the process's CPU per frame,
the 1-minute load average before and after, and what the stream
background's last refit (300 scans) costs one scanner, part by part.  The
machine is shared (2 cores, several helpers at once): the wall-clock figures
are upper bounds of what it does alone.
"""

from __future__ import annotations

import json
import os
import socket
import tempfile
import time
from pathlib import Path
from typing import Any

from crowdscan.app.live import LATENCY_SKIP_S, Replay, live
from crowdscan.app.live_foxglove import FoxgloveSink
from crowdscan.app.live_ros import ZenohNode, ZenohPublisher
from crowdscan.background.ranges import background_ranges
from crowdscan.background.recede import replay_recede
from crowdscan.background.reference import MERGE_EVERY, ReferenceParams
from crowdscan.background.streamfit import StreamFit
from crowdscan.config import Config
from crowdscan.io.bagwrite import write_recording
from crowdscan.io.rosbag import open_recording
from crowdscan.simulation import simulate
from crowdscan.types import NS_PER_S

PEOPLE, SCANNERS, DURATION, SEED = 60, 4, 20.0, 11


def _peer(port: int) -> Any:
    import zenoh

    c = zenoh.Config()
    c.insert_json5("mode", '"peer"')
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    return zenoh.open(c)


def _refit(sim: Any) -> dict[str, float]:
    """CPU ms of the stream's last refit (at ``learn_time``) of one scanner, by part.

    The fit (with the merge of the scans since the last merge, fewer than
    ``MERGE_EVERY``), the receding replay over all the scans so far; beside them the same fit
    by ``background_ranges`` from scratch (what each refit would cost
    without :class:`StreamFit`).
    """
    params = ReferenceParams()
    scanner = sim.scanners[0]
    scans = [s for s in sim.scans if s.scanner.name == scanner.name]
    first = scans[0].stamp_ns
    window = [s for s in scans if (s.stamp_ns - first) / NS_PER_S <= params.learn_time]
    fit = StreamFit(scanner.n_beams, params.margin, MERGE_EVERY)
    for s in window:
        fit.add(s.ranges, s.stamp_ns)
    n = round(params.recede_time / scanner.scan_time)
    t1 = time.process_time()
    bg = fit.fit(params)
    t2 = time.process_time()
    replay_recede(fit.rows(), bg, params, scanner.range_max, n,
                  round(params.recede_inf_time / scanner.scan_time))
    t3 = time.process_time()
    background_ranges(fit.rows(), params)
    t4 = time.process_time()
    return {"scans": fit.n_scans, "beams": scanner.n_beams,
            "merge_and_fit": round(1000 * (t2 - t1), 2),
            "replay": round(1000 * (t3 - t2), 2),
            "fit_from_scratch": round(1000 * (t4 - t3), 2)}


def run() -> dict[str, Any]:
    sim = simulate("crowd", duration=DURATION, seed=SEED, people=PEOPLE, scanners=SCANNERS)
    refit = _refit(sim)
    with tempfile.TemporaryDirectory(prefix="bench-live-") as tmp:
        path = Path(tmp) / "recording.mcap"
        write_recording(path, sim.scanners, sim.scans)
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        peer = _peer(port)
        received = [0]
        sub = peer.declare_subscriber("0/crowdscan/**", lambda _: received.__setitem__(
            0, received[0] + 1))
        load_before = os.getloadavg()[0]
        with open_recording(path) as rec, ZenohNode(f"tcp/127.0.0.1:{port}") as node:
            fox = FoxgloveSink(rec.scanners, 0)
            t0 = time.process_time()
            summary = live(Config(), Replay(rec, 1.0), out=Path(tmp) / "out",
                           sinks=[fox, ZenohPublisher(node, rec.fixed_frame)])
            cpu = time.process_time() - t0
        sub.undeclare()
        peer.close()
    load_after = os.getloadavg()[0]
    period_ms = 1000.0 / 30.0

    def stats(pair: tuple[float, float]) -> dict[str, float]:
        return {"median": round(pair[0], 2), "p99": round(pair[1], 2)}

    frame, step = summary.frame_latency_ms, summary.step_cpu_ms
    return {
        "setup": f"crowd preset, {PEOPLE} people, {SCANNERS} scanners x 30 Hz, {DURATION} s, "
                 f"seed {SEED}; replay x1 with --out, --foxglove, --publish (zenoh peer on "
                 f"localhost); shared 2-core machine",
        "load_average_1min": [round(load_before, 2), round(load_after, 2)],
        "frame_period_ms": round(period_ms, 2),
        "latency_skips_first_s": LATENCY_SKIP_S,
        "frames": summary.frames, "dropped": summary.dropped,
        "frame_latency_ms": stats(frame),
        "scan_latency_ms": stats(summary.scan_latency_ms),
        "step_cpu_ms": stats(step),
        "pipeline_cpu_ms": stats(summary.pipeline_cpu_ms),
        "process_cpu_ms_per_frame": round(1000.0 * cpu / max(summary.frames, 1), 2),
        "zenoh_samples_received": received[0],
        "refit_cpu_ms_per_scanner": refit,
        # the target (issue 22): the newest scan's arrival → published, median and p99
        "within_one_period": {
            "frame_median": bool(frame[0] <= period_ms),
            "frame_p99": bool(frame[1] <= period_ms),
            "step_cpu_median": bool(step[0] <= period_ms),
            "step_cpu_p99": bool(step[1] <= period_ms)},
    }

if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
