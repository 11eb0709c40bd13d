"""``crowdscan live`` latency: a scan's arrival → its step published, 4 scanners × 30 Hz, 60 people.

The ``crowd`` preset with 60 people and 4 scanners (30 Hz), 20 s simulated
(seed 11), written as a recording and replayed at its own pace
(``Replay(speed=1)``: each scan *arrives* — is pushed — at its stamp's
time) through :func:`crowdscan.app.live.live` with every sink on: the files
(``--out``), a Foxglove server (no client) and the zenoh publishers
(``--publish``, connected to a second zenoh peer on localhost that
subscribes to everything).  Published = every sink has returned.

Reported: per scan (arrival → published; a frame waits for the last of its
scanners' scans, so this includes up to a period of waiting) and per frame
(its newest scan's arrival → published: the processing), median and 99th
percentile, ms, over the frames after the first 2 s (``LATENCY_SKIP_S``: the
period's warm-up burst, the 1 s background bootstrap); frames dropped behind;
the frame period; the process's CPU time per frame.
The machine is shared (2 cores, several helpers at once): the figures are
upper bounds of what it does alone.
"""

from __future__ import annotations

import json
import socket
import tempfile
import time
from pathlib import Path
from typing import Any

from crowdscan.app.live import LATENCY_SKIP_S, Replay, live
from crowdscan.app.live_foxglove import FoxgloveSink
from crowdscan.app.live_ros import ZenohNode, ZenohPublisher
from crowdscan.config import Config
from crowdscan.io.bagwrite import write_recording
from crowdscan.io.rosbag import open_recording
from crowdscan.simulation import simulate

PEOPLE, SCANNERS, DURATION, SEED = 60, 4, 20.0, 11


def _peer(port: int) -> Any:
    import zenoh

    c = zenoh.Config()
    c.insert_json5("mode", '"peer"')
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    return zenoh.open(c)


def run() -> dict[str, Any]:
    sim = simulate("crowd", duration=DURATION, seed=SEED, people=PEOPLE, scanners=SCANNERS)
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
        with open_recording(path) as rec, ZenohNode(f"tcp/127.0.0.1:{port}") as node:
            fox = FoxgloveSink(rec.scanners, 0)
            t0 = time.process_time()
            summary = live(Config(), Replay(rec, 1.0), out=Path(tmp) / "out",
                           sinks=[fox, ZenohPublisher(node, rec.fixed_frame)])
            cpu = time.process_time() - t0
        sub.undeclare()
        peer.close()
    period_ms = 1000.0 / 30.0
    return {
        "setup": f"crowd preset, {PEOPLE} people, {SCANNERS} scanners x 30 Hz, {DURATION} s, "
                 f"seed {SEED}; replay x1 with --out, --foxglove, --publish (zenoh peer on "
                 f"localhost); shared 2-core machine",
        "frame_period_ms": round(period_ms, 2),
        "latency_skips_first_s": LATENCY_SKIP_S,
        "frames": summary.frames, "dropped": summary.dropped,
        "scan_latency_ms": {"median": round(summary.scan_latency_ms[0], 2),
                            "p99": round(summary.scan_latency_ms[1], 2)},
        "frame_latency_ms": {"median": round(summary.frame_latency_ms[0], 2),
                             "p99": round(summary.frame_latency_ms[1], 2)},
        "step_cpu_ms": {"median": round(summary.step_cpu_ms[0], 2),
                        "p99": round(summary.step_cpu_ms[1], 2)},
        "process_cpu_ms_per_frame": round(1000.0 * cpu / max(summary.frames, 1), 2),
        "zenoh_samples_received": received[0],
        "within_one_period": {
            "scan_median": bool(summary.scan_latency_ms[0] <= period_ms),
            "scan_p99": bool(summary.scan_latency_ms[1] <= period_ms),
            "step_cpu_p99": bool(summary.step_cpu_ms[1] <= period_ms)},
    }


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
