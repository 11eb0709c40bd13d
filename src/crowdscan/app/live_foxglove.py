"""``crowdscan live --foxglove PORT``: a Foxglove WebSocket server streaming the live run.

Built on ``foxglove-sdk`` (0.30; WebSocket subprotocol ``foxglove.sdk.v1``):
open Foxglove, *Open connection* → ``ws://HOST:PORT``, and add a 3D panel.
The channels (docs/formats.md, "Live: Foxglove channels"):

``<scanner topic>`` — ``foxglove.LaserScan`` (protobuf)
    Every scan of the frame, in the fixed frame ``world`` with the scanner's
    pose, ranges as the pipeline has them (REP 117: ``inf`` = no return).
``/crowdscan/tracks`` — ``foxglove.SceneUpdate`` (protobuf)
    One update per frame: delete all, then per confirmed track an entity
    ``id`` = the track id with a cylinder (0.5 m wide, 1.7 m tall, coloured
    by id as in the figures), its id as a text above it and its trail (the
    last ``trail_s`` seconds, at most :data:`TRAIL_POINTS` points) as a line
    strip.
``/crowdscan/counts`` — JSON ``{"stamp", "people", "counts"}`` (schema ``crowdscan.Counts``)
    Per frame: the confirmed tracks and the ``counts.csv`` rows of that frame
    (``fused`` and, bodies mode, each scanner's [R] count).

Messages are logged with the frame's stamp as log time.  A client that
cannot keep up loses the oldest messages (the SDK's per-client backlog),
never the pipeline's time.
"""

from __future__ import annotations

import json
import math
from collections import deque
from typing import Any

from crowdscan.app.live import LiveStep, Trails
from crowdscan.colors import id_colors
from crowdscan.errors import InputError
from crowdscan.types import NS_PER_S, Scan, Scanner

TRACKS = "/crowdscan/tracks"
COUNTS = "/crowdscan/counts"
WORLD = "world"
#: points of a drawn trail at most (every k-th position)
TRAIL_POINTS = 24
COUNTS_SCHEMA = {
    "type": "object",
    "properties": {
        "stamp": {"type": "number", "description": "frame time, s"},
        "people": {"type": "integer", "description": "confirmed tracks"},
        "counts": {"type": "object", "additionalProperties": {"type": "number"},
                   "description": "counts.csv rows of the frame: fused, and per scanner"},
    },
}


def _thin(trail: deque[tuple[int, Any]]) -> list[Any]:
    """At most :data:`TRAIL_POINTS` points of a trail, evenly spaced, its newest point kept."""
    step = -(-len(trail) // TRAIL_POINTS)
    kept = list(trail)[::-1][::step][::-1] if step > 1 else trail
    return [point for _, point in kept]


class FoxgloveSink:
    """A Foxglove WebSocket server on ``host:port`` (0: any free port, see :attr:`port`).

    Parameters
    ----------
    scanners : sequence of Scanner
        One LaserScan channel each, advertised at once.
    port : int
    host : str
    trail_s : float
        Seconds of trail drawn behind each track.

    Raises
    ------
    InputError
        The server cannot listen there (port in use, bad host).
    """

    def __init__(self, scanners: tuple[Scanner, ...], port: int, host: str = "127.0.0.1",
                 trail_s: float = 5.0) -> None:
        import foxglove
        from foxglove.channels import LaserScanChannel, SceneUpdateChannel

        self._fg = foxglove
        self.context = foxglove.Context()
        try:
            self.server = foxglove.start_server(name="crowdscan", host=host, port=port,
                                                context=self.context)
        except Exception as err:  # the SDK raises RuntimeError with the OS's reason
            raise InputError(f"--foxglove {host}:{port}: cannot listen: {err}") from err
        self.port = int(self.server.port)
        self.url = f"ws://{host}:{self.port}"
        ctx = self.context
        self.scans = {s.name: LaserScanChannel(s.name, context=ctx) for s in scanners}
        self.tracks = SceneUpdateChannel(TRACKS, context=ctx)
        schema = foxglove.Schema(name="crowdscan.Counts", encoding="jsonschema",
                                 data=json.dumps(COUNTS_SCHEMA).encode())
        self.counts = foxglove.Channel(COUNTS, schema=schema, message_encoding="json",
                                       context=ctx)
        m = foxglove.messages
        self.trails = Trails(lambda x, y: m.Point3(x=x, y=y, z=0.05), trail_s)
        # the parts every entity has alike, made once
        self._ident = m.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
        self._size = m.Vector3(x=0.5, y=0.5, z=1.7)
        self._white = m.Color(r=1.0, g=1.0, b=1.0, a=1.0)
        self._closed = False

    def _time(self, ns: int) -> Any:
        return self._fg.messages.Timestamp(ns // NS_PER_S, ns % NS_PER_S)

    def _scan(self, scan: Scan) -> Any:
        m = self._fg.messages
        s = scan.scanner
        half = s.pose.yaw / 2.0
        pose = m.Pose(position=m.Vector3(x=s.pose.x, y=s.pose.y, z=0.0),
                      orientation=m.Quaternion(x=0.0, y=0.0, z=math.sin(half), w=math.cos(half)))
        return m.LaserScan(timestamp=self._time(scan.stamp_ns), frame_id=WORLD, pose=pose,
                           start_angle=s.angle_min,
                           end_angle=s.angle_min + s.angle_increment * (s.n_beams - 1),
                           ranges=scan.ranges.tolist())

    def _scene(self, step: LiveStep) -> Any:
        m = self._fg.messages
        stamp = step.result.frame.stamp_ns
        t = self._time(stamp)
        trails = self.trails.update(step.tracks)
        ids = step.tracks.track_id
        rgba = id_colors(ids)
        ident, size, white = self._ident, self._size, self._white
        entities = []
        for tid, x, y, (r, g, b) in zip(ids.tolist(), step.tracks.x.tolist(),
                                        step.tracks.y.tolist(), rgba[:, :3].tolist(),
                                        strict=True):
            color = m.Color(r=r, g=g, b=b, a=0.8)
            entities.append(m.SceneEntity(
                timestamp=t, frame_id=WORLD, id=str(tid),
                cylinders=[m.CylinderPrimitive(
                    pose=m.Pose(position=m.Vector3(x=x, y=y, z=0.85), orientation=ident),
                    size=size, bottom_scale=1.0, top_scale=1.0, color=color)],
                texts=[m.TextPrimitive(
                    pose=m.Pose(position=m.Vector3(x=x, y=y, z=2.0), orientation=ident),
                    billboard=True, font_size=14.0, scale_invariant=True, color=white,
                    text=str(tid))],
                lines=[m.LinePrimitive(
                    type=m.LinePrimitiveLineType.LineStrip, thickness=0.05, color=color,
                    points=_thin(trails[tid]))]))
        return m.SceneUpdate(
            deletions=[m.SceneEntityDeletion(timestamp=t, type=m.SceneEntityDeletionType.All)],
            entities=entities)

    def publish(self, step: LiveStep) -> None:
        stamp = step.result.frame.stamp_ns
        for scan in step.result.frame.scans:
            self.scans[scan.scanner.name].log(self._scan(scan), log_time=scan.stamp_ns)
        self.tracks.log(self._scene(step), log_time=stamp)
        c = step.counts
        self.counts.log({"stamp": stamp / NS_PER_S, "people": len(step.result.tracks),
                         "counts": dict(zip(c.scanner, c.count.tolist(), strict=True))},
                        log_time=stamp)

    def tick(self) -> None:
        pass

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.server.stop()
