"""``crowdscan live --zenoh … --publish``: rmw_zenoh's wire format, two peer sessions on localhost.

The test's own session plays the ROS 2 side: it listens on
``tcp/127.0.0.1:<free port>`` (scouting off), announces a talker as
rmw_zenoh does and publishes the simulated LaserScans exactly as rmw_zenoh
would — key, CDR, 33-byte attachment — with the keys and the attachment
written out here by hand from rmw_zenoh's docs/design.md, not by
:mod:`crowdscan.io.ros2wire`.
"""

from __future__ import annotations

import json
import os
import socket
import struct
import subprocess
import sys
import threading
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from crowdscan.config import Config
from crowdscan.io import ros2wire as wire
from crowdscan.io.bagwrite import laserscan_message
from crowdscan.io.results import read_tracks_csv
from crowdscan.io.scanners import write_scanners_toml
from crowdscan.types import NS_PER_S

zenoh = pytest.importorskip("zenoh")

from crowdscan.app.live import live  # noqa: E402
from crowdscan.app.live_ros import ZenohNode, ZenohPublisher, ZenohSource  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _session(listen: str) -> object:
    c = zenoh.Config()
    c.insert_json5("mode", '"peer"')
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/gossip/enabled", "false")
    c.insert_json5("listen/endpoints", json.dumps([listen]))
    return zenoh.open(c)


def _ros_key(topic: str, ros_type: str) -> str:
    """rmw_zenoh's data key, written out from its design.md."""
    pkg, kind, name = ros_type.split("/")
    return (f"0/{topic.strip('/')}/{pkg}::{kind}::dds_::{name}_/"
            f"{wire.typestore().hash_rihs01(ros_type)}")


class _Talker:
    """The ROS 2 side: the sim's scans as rmw_zenoh publishes them, plus two bad samples."""

    def __init__(self, session, sim, speed: float) -> None:
        self.session, self.sim, self.speed = session, sim, speed
        self.tokens = [session.liveliness().declare_token(
            "@ros2_lv/0/0123456789abcdef0123456789abcdef/0/0/NN/%/%/talker")]
        self.pubs = {s.name: session.declare_publisher(_ros_key(s.name, wire.LASERSCAN))
                     for s in sim.scanners}
        self.thread = threading.Thread(target=self.run, daemon=True)

    def run(self) -> None:
        store = wire.typestore()
        t0 = time.monotonic()
        first = self.sim.scans[0].stamp_ns
        for k, scan in enumerate(self.sim.scans):
            due = t0 + (scan.stamp_ns - first) / NS_PER_S / self.speed
            time.sleep(max(0.0, due - time.monotonic()))
            raw = bytes(store.serialize_cdr(laserscan_message(store, scan.scanner, scan),
                                            wire.LASERSCAN))
            att = struct.pack("<qqB16s", k + 1, time.time_ns(), 16, b"\x01" * 16)
            self.pubs[scan.scanner.name].put(raw, attachment=att)
            if k == 240:   # mid-stream: a truncated sample, a sample of another definition
                self.pubs[scan.scanner.name].put(raw[:40], attachment=att)
                wrong = _ros_key("/scan_1", wire.LASERSCAN).rsplit("/", 1)[0] + "/RIHS01_" + \
                    "0" * 64
                self.session.put(wrong, raw, attachment=att)


def test_scans_in_tracks_out_over_rmw_zenohs_wire_format(sim, tmp_path) -> None:
    port = _free_port()
    ros = _session(f"tcp/127.0.0.1:{port}")
    got: dict[str, list[tuple[bytes, bytes]]] = defaultdict(list)
    tokens: list[tuple[str, bool]] = []
    subs = [ros.declare_subscriber("0/crowdscan/**", lambda s: got[str(s.key_expr)].append(
                (s.payload.to_bytes(), s.attachment.to_bytes()))),
            ros.liveliness().declare_subscriber("@ros2_lv/0/**", lambda s: tokens.append(
                (str(s.key_expr), s.kind == zenoh.SampleKind.PUT)), history=True)]
    toml = tmp_path / "scanners.toml"
    write_scanners_toml(toml, sim.scanners)
    talker = _Talker(ros, sim, speed=1.0)
    talker.thread.start()
    events: list[str] = []
    try:
        with ZenohNode(f"tcp/127.0.0.1:{port}", 0, timeout_s=5) as node:
            source = ZenohSource(node, [s.name for s in sim.scanners], scanners_toml=toml,
                                 wait_s=10)
            pub = ZenohPublisher(node, source.fixed_frame)
            # a long queue: a loaded machine falls behind, and this test is not about drops
            summary = live(Config(), source, out=tmp_path / "live", sinks=[pub],
                           duration=6.0, queue_frames=1000, event=events.append)
            zid = node.zid
        talker.thread.join(10)
        time.sleep(0.2)
    finally:
        for s in subs:
            s.undeclare()
        ros.close()

    # every output on its documented key, with rmw_zenoh's attachment, counting up
    topics = {"/crowdscan/tracks": wire.MARKER_ARRAY, "/crowdscan/people": wire.POSE_ARRAY,
              "/crowdscan/counts": wire.STRING, "/crowdscan/count": wire.INT32}
    assert set(got) == {_ros_key(t, ty) for t, ty in topics.items()}
    for samples in got.values():
        assert summary.frames - 2 <= len(samples) <= summary.frames   # the last may be in flight
        assert len(samples) > 30, (summary, events)
        atts = [struct.unpack("<qqB16s", a) for _, a in samples if len(a) == 33]
        assert len(atts) == len(samples)
        assert [a[0] for a in atts] == list(range(1, len(samples) + 1))
        assert all(a[2] == 16 for a in atts)
    # the people poses are the tracks.csv rows of the frame; the counts agree
    tracks = read_tracks_csv(tmp_path / "live" / "tracks.csv")
    people = [wire.deserialize(p, wire.POSE_ARRAY) for p, _ in got[_ros_key(
        "/crowdscan/people", wire.POSE_ARRAY)]]
    counts = [json.loads(wire.deserialize(p, wire.STRING).data)
              for p, _ in got[_ros_key("/crowdscan/counts", wire.STRING)]]
    markers = [wire.deserialize(p, wire.MARKER_ARRAY) for p, _ in got[_ros_key(
        "/crowdscan/tracks", wire.MARKER_ARRAY)]]
    with_people = 0
    n = min(len(people), len(counts), len(markers))
    for msg, count, arr in zip(people[:n], counts[:n], markers[:n], strict=True):
        stamp = msg.header.stamp.sec * NS_PER_S + msg.header.stamp.nanosec
        rows = tracks.stamp_ns == stamp
        xy = np.array([[p.position.x, p.position.y] for p in msg.poses]).reshape(-1, 2)
        np.testing.assert_array_equal(xy, np.c_[tracks.x[rows], tracks.y[rows]])
        assert count["people"] == len(msg.poses) == count["counts"]["fused"]
        assert arr.markers[0].action == 3    # DELETEALL, then body/velocity/label per track
        assert sorted({m.id for m in arr.markers[1:]}) == sorted(tracks.track_id[rows])
        with_people += bool(msg.poses)
    assert with_people > 5   # tracks confirmed after the 1 s bootstrap
    # crowdscan on the graph: its node, a subscription per scan topic, a publisher per output
    mine = [k.split("/") for k, put in tokens if put and k.split("/")[2] == zid]
    # withdrawn when the session closed
    assert sorted(k for k, put in tokens if not put and k.split("/")[2] == zid) == \
        sorted("/".join(p) for p in mine)
    assert [p[8] for p in mine if p[5] == "NN" and len(p) == 9] == ["crowdscan"]
    subs_ = {p[9].replace("%", "/"): p for p in mine if p[5] == "MS"}
    pubs_ = {p[9].replace("%", "/"): p for p in mine if p[5] == "MP"}
    assert set(subs_) == {s.name for s in sim.scanners} and set(pubs_) == set(topics)
    for p in [*subs_.values(), *pubs_.values()]:
        assert len(p) == 13 and p[11].startswith("RIHS01_")
    assert subs_["/scan_0"][10] == "sensor_msgs::msg::dds_::LaserScan_"
    # the two bad samples: reported, counted, skipped; the run went on
    assert source.rejected["/scan_1"] == 1
    assert any("RIHS01_" + "0" * 64 in e and "LaserScan" in e for e in events)
    assert sum(source.rejected.values()) == 2
    assert any("malformed LaserScan" in e for e in events)


def test_an_unreachable_endpoint_is_one_line_and_exit_2(tmp_path) -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    t0 = time.monotonic()
    done = subprocess.run([sys.executable, "-c", "from crowdscan.cli import main; main()",
                           "live", "--zenoh", f"tcp/127.0.0.1:{_free_port()}",
                           "--zenoh-timeout", "1"],
                          capture_output=True, text=True, env=env, timeout=60, check=False)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("crowdscan: error: --zenoh tcp/127.0.0.1:")
    assert "cannot connect" in lines[0]
    assert time.monotonic() - t0 < 30


def test_no_laserscan_within_the_wait_is_an_error() -> None:
    port = _free_port()
    ros = _session(f"tcp/127.0.0.1:{port}")
    try:
        with ZenohNode(f"tcp/127.0.0.1:{port}") as node, \
                pytest.raises(Exception, match=r"no LaserScan on /scan within 0.5 s"):
            ZenohSource(node, ["/scan"], wait_s=0.5)
    finally:
        ros.close()
