"""``crowdscan live --foxglove``: a WebSocket client sees, subscribes to and decodes the stream."""

from __future__ import annotations

import asyncio
import json
import struct
import threading
from collections import defaultdict

import numpy as np
import pytest

from crowdscan.app.live import Replay, live
from crowdscan.config import Config
from crowdscan.io.results import read_counts_csv, read_tracks_csv
from crowdscan.io.rosbag import open_recording

websockets = pytest.importorskip("websockets")
pytest.importorskip("foxglove")

from crowdscan.app.live_foxglove import COUNTS, TRACKS, FoxgloveSink  # noqa: E402

SUBPROTOCOL = "foxglove.sdk.v1"


def _varint(buf: bytes, pos: int) -> tuple[int, int]:
    out = shift = 0
    while True:
        b = buf[pos]
        pos += 1
        out |= (b & 0x7F) << shift
        shift += 7
        if b < 0x80:
            return out, pos


def _fields(buf: bytes) -> dict[int, list]:
    """Protobuf wire format → field number → values (bytes for length-delimited)."""
    out: dict[int, list] = defaultdict(list)
    pos = 0
    while pos < len(buf):
        key, pos = _varint(buf, pos)
        field, wire = key >> 3, key & 7
        if wire == 0:
            value, pos = _varint(buf, pos)
        elif wire == 1:
            value, pos = struct.unpack_from("<d", buf, pos)[0], pos + 8
        elif wire == 2:
            n, pos = _varint(buf, pos)
            value, pos = buf[pos:pos + n], pos + n
        elif wire == 5:
            value, pos = struct.unpack_from("<f", buf, pos)[0], pos + 4
        else:
            raise AssertionError(f"wire type {wire}")
        out[field].append(value)
    return out


async def _client(url: str, run: threading.Thread) -> tuple[dict, list[dict], list[bytes]]:
    async with websockets.connect(url, subprotocols=[SUBPROTOCOL], open_timeout=10) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        info = json.loads(await asyncio.wait_for(ws.recv(), 10))
        adverts = [json.loads(await asyncio.wait_for(ws.recv(), 10))]
        channels = [c for a in adverts for c in a["channels"]]
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": 100 + c["id"], "channelId": c["id"]} for c in channels]}))
        await asyncio.sleep(0.5)  # the server takes the subscription before data flows
        run.start()
        frames: list[bytes] = []
        while True:
            try:
                msg = await asyncio.wait_for(ws.recv(), 0.5)
            except TimeoutError:
                if not run.is_alive():
                    break
                continue
            except websockets.ConnectionClosed:
                break
            assert isinstance(msg, bytes)
            frames.append(msg)
    return info, channels, frames


def test_a_websocket_client_subscribes_and_decodes(recording, tmp_path) -> None:
    out = tmp_path / "live"
    with open_recording(recording) as rec:
        scans = {(s.scanner.name, s.stamp_ns): s.ranges for s in rec.scans()}
        names = [s.name for s in rec.scanners]
        fox = FoxgloveSink(rec.scanners, 0)
        done = []
        run = threading.Thread(target=lambda: done.append(
            live(Config(), Replay(rec, speed=2.0), out=out, sinks=[fox])))
        info, channels, frames = asyncio.run(asyncio.wait_for(_client(fox.url, run), 120))
        run.join(60)
    assert info["op"] == "serverInfo" and info["name"] == "crowdscan"
    by_topic = {c["topic"]: c for c in channels}
    assert set(by_topic) == {*names, TRACKS, COUNTS}
    assert by_topic[TRACKS]["schemaName"] == "foxglove.SceneUpdate"
    assert (by_topic[COUNTS]["schemaName"], by_topic[COUNTS]["encoding"]) == \
        ("crowdscan.Counts", "json")
    assert all(by_topic[n]["schemaName"] == "foxglove.LaserScan" for n in names)
    topic_of = {100 + c["id"]: c["topic"] for c in channels}

    tracks, counts = read_tracks_csv(out / "tracks.csv"), read_counts_csv(out / "counts.csv")
    fused = {int(s): c for s, n, c in zip(counts.stamp_ns, counts.scanner, counts.count,
                                          strict=True) if n == "fused"}
    seen: dict[str, int] = defaultdict(int)
    for msg in frames:
        op, sub, log_time = struct.unpack_from("<BIQ", msg)
        payload = msg[13:]
        assert op == 1
        topic = topic_of[sub]
        seen[topic] += 1
        if topic == COUNTS:
            body = json.loads(payload)
            assert round(body["stamp"] * 1e9) == pytest.approx(log_time, abs=1000)
            assert body["people"] == fused[log_time] == body["counts"]["fused"]
        elif topic == TRACKS:
            update = _fields(payload)
            ids = {_fields(e)[3][0].decode() for e in update[2]}
            want = {str(i) for i in tracks.track_id[tracks.stamp_ns == log_time]}
            assert ids == want
            seen["with tracks"] += bool(ids)
        else:
            scan = _fields(payload)
            stamp = _fields(scan[1][0])
            assert stamp.get(1, [0])[0] * 10**9 + stamp.get(2, [0])[0] == log_time
            assert scan[2] == [b"world"]
            ranges = np.frombuffer(scan[6][0], "<f8")
            np.testing.assert_array_equal(ranges, scans[(topic, log_time)])
    frames = done[0].frames
    # every published frame came through (the last ones may be in flight at the stop)
    assert frames - 2 <= seen[COUNTS] <= frames and frames > 30
    assert seen[TRACKS] == seen[COUNTS]
    assert all(seen[n] >= seen[COUNTS] - 2 for n in names)
    assert seen["with tracks"] > 30
