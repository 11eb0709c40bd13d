"""Recording I/O speed: the demo bag into Scans (target >= 20,000 scans/s), vs rosbags alone.

Numbers (best of ``REPEATS`` passes, after one warm-up pass):

* ``read_scans_per_s`` — :func:`crowdscan.io.rosbag.open_recording` → ``scans()``:
  raw LaserScan decoding, REP 117 normalisation, validation, Scan objects;
* ``rosbags_raw_per_s`` — rosbags' AnyReader iterating the raw messages only;
* ``rosbags_deserialize_per_s`` — AnyReader + ``deserialize`` of every message;
* ``frames_per_s`` — ``Recording.frames()`` (reading included);
* ``write_scans_per_s`` — :func:`write_recording` of the demo bag's scans to .mcap;
* ``read_mcap_scans_per_s`` — reading that .mcap back;
* ``ratio_to_rosbags_deserialize`` — ours / rosbags-deserialise: comparable across
  machine loads (the 2-core machine is shared; ``load_average_1min`` says how busy).
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

DEMO = Path(__file__).resolve().parents[1].parent / "shared/data/real/" \
    "demo_stationary_simple_environment.bag"
REPEATS = 5


def _best_rate(fn: Callable[[], int]) -> tuple[float, int]:
    n = fn()  # warm-up: imports, page cache
    best = float("inf")
    for _ in range(REPEATS):
        t = time.perf_counter()
        n = fn()
        best = min(best, time.perf_counter() - t)
    return n / best, n


def run() -> dict[str, object]:
    from rosbags.highlevel import AnyReader

    from crowdscan.io.bagwrite import write_recording
    from crowdscan.io.rosbag import LASERSCAN, open_recording

    def ours() -> int:
        with open_recording(DEMO) as rec:
            return sum(1 for _ in rec.scans())

    def raw() -> int:
        with AnyReader([DEMO]) as r:
            conns = [c for c in r.connections if c.msgtype == LASERSCAN]
            return sum(1 for _ in r.messages(connections=conns))

    def deser() -> int:
        with AnyReader([DEMO]) as r:
            conns = [c for c in r.connections if c.msgtype == LASERSCAN]
            n = 0
            for c, _, data in r.messages(connections=conns):
                r.deserialize(data, c.msgtype)
                n += 1
            return n

    def frames() -> int:
        with open_recording(DEMO) as rec:
            return sum(1 for _ in rec.frames())

    read_rate, n = _best_rate(ours)
    raw_rate, _ = _best_rate(raw)
    deser_rate, _ = _best_rate(deser)
    frame_rate, n_frames = _best_rate(frames)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "demo.mcap"
        with open_recording(DEMO) as rec:
            scanners, scans = rec.scanners, list(rec.scans())

        def write() -> int:
            out.unlink(missing_ok=True)
            write_recording(out, scanners, scans)
            return len(scans)

        def read_back() -> int:
            with open_recording(out) as rec:
                return sum(1 for _ in rec.scans())

        write_rate, _ = _best_rate(write)
        mcap_rate, _ = _best_rate(read_back)
    return {
        "recording": DEMO.name,
        "scans": n,
        "frames": n_frames,
        "read_scans_per_s": round(read_rate),
        "rosbags_raw_per_s": round(raw_rate),
        "rosbags_deserialize_per_s": round(deser_rate),
        "frames_per_s": round(frame_rate),
        "write_scans_per_s": round(write_rate),
        "read_mcap_scans_per_s": round(mcap_rate),
        "ratio_to_rosbags_deserialize": round(read_rate / deser_rate, 3),
        "load_average_1min": os.getloadavg()[0],
        "target_scans_per_s": 20000,
        "meets_target": read_rate >= 20000,
    }


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
