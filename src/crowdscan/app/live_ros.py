"""``crowdscan live --zenoh``: ROS 2 LaserScans in, tracks out, over rmw_zenoh's wire format.

One zenoh session (:class:`ZenohNode`, peer mode, connecting to the given
endpoint — usually the ``rmw_zenohd`` router at ``tcp/localhost:7447``)
appears on the ROS 2 graph as the node ``crowdscan``: a liveliness token for
the node, one per subscription and one per publisher
(:mod:`crowdscan.io.ros2wire` has the formats and the rmw_zenoh version).

:class:`ZenohSource` subscribes to each ``--topic`` (``sensor_msgs/msg/LaserScan``)
under any type name and hash, so that a publisher of another type or another
definition (a wrong RIHS01 hash) is *reported* instead of silently never
matching; such samples, and malformed ones, are counted and skipped — the
run goes on.  Each topic's first message gives its scanner (as a
recording's first message does: :func:`~crowdscan.io.rosbag.scanner_from_first`),
the poses come from ``--scanners`` (identity for a single scanner).

:class:`ZenohPublisher` (``--publish``) puts every step on (docs/formats.md):

``/crowdscan/tracks`` — ``visualization_msgs/msg/MarkerArray``
    As ``crowdscan export`` draws them (:class:`~crowdscan.export.TrackMarkers`).
``/crowdscan/people`` — ``geometry_msgs/msg/PoseArray``
    One pose per confirmed track (z = 0, yaw along its velocity), ids in the
    MarkerArray's order.
``/crowdscan/counts`` — ``std_msgs/msg/String``
    JSON ``{"stamp", "people", "counts"}``, as the Foxglove counts channel.
``/crowdscan/count`` — ``std_msgs/msg/Int32``
    The number of confirmed tracks.

Every sample carries rmw_zenoh's 33-byte attachment with a sequence number
counting up from 1 per publisher.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Sequence
from os import PathLike
from types import TracebackType
from typing import Any, Self

import numpy as np

from crowdscan.app.live import LiveInput, LiveStep
from crowdscan.errors import InputError, where
from crowdscan.export import TrackMarkers, marker_array_cdr, track_colors
from crowdscan.io import ros2wire as wire
from crowdscan.io.rosbag import decode_scan, scanner_from_first
from crowdscan.io.scanners import load_scanners_toml, resolve_poses
from crowdscan.types import NS_PER_S, Scanner

TRACKS = "/crowdscan/tracks"
PEOPLE = "/crowdscan/people"
COUNTS = "/crowdscan/counts"
COUNT = "/crowdscan/count"
#: rejected samples of one topic reported one by one; after that every 100th
REPORTED = 3


class ZenohNode:
    """A zenoh session as the ROS 2 node ``name``: its liveliness tokens, its entities.

    Parameters
    ----------
    endpoint : str
        A zenoh locator to connect to (``tcp/host:port``).
    domain : int
        ``ROS_DOMAIN_ID``.
    timeout_s : float
        Give up connecting after this long.
    name : str

    Raises
    ------
    InputError
        Nothing answers at ``endpoint`` within ``timeout_s``, or it is no locator.
    """

    def __init__(self, endpoint: str, domain: int = 0, timeout_s: float = 5.0,
                 name: str = "crowdscan") -> None:
        import zenoh

        self.endpoint = endpoint
        self.domain = domain
        self.name = name
        config = zenoh.Config()
        try:
            config.insert_json5("mode", '"peer"')
            config.insert_json5("scouting/multicast/enabled", "false")
            config.insert_json5("connect/endpoints", json.dumps([endpoint]))
            config.insert_json5("connect/timeout_ms", str(max(1, round(timeout_s * 1000))))
            config.insert_json5("connect/exit_on_failure", "true")
            self.session: Any = zenoh.open(config)
        except Exception as err:  # zenoh.ZError, with the Rust source location appended
            reason = str(err).split(" at /")[0].strip() or type(err).__name__
            raise InputError(f"--zenoh {endpoint}: cannot connect: {reason}") from err
        self.zid = str(self.session.zid())
        self._next = 1
        self._tokens: list[Any] = []
        self._declare(wire.Entity(domain, self.zid, 0, 0, "NN", name))

    def _declare(self, entity: wire.Entity) -> wire.Entity:
        self._tokens.append(self.session.liveliness().declare_token(wire.liveliness_key(entity)))
        return entity

    def entity(self, kind: str, topic: str, ros_type: str) -> wire.Entity:
        """A new publisher (``MP``) or subscription (``MS``) of the node, announced."""
        e = wire.Entity(self.domain, self.zid, 0, self._next, kind, self.name, topic=topic,
                        ros_type=ros_type)
        self._next += 1
        return self._declare(e)

    def close(self) -> None:
        """Withdraw the tokens and close the session (idempotent)."""
        tokens, self._tokens = self._tokens, []
        for token in tokens:
            token.undeclare()
        if tokens:
            self.session.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


class ZenohSource:
    """LaserScan topics over zenoh (module docstring); ``scanners`` known once constructed.

    Parameters
    ----------
    node : ZenohNode
    topics : sequence of str
        ROS 2 topic names (``/scan``).
    scanners_toml : path-like, optional
        Scanner poses (needed for more than one scanner).
    wait_s : float
        How long to wait for every topic's first message.

    Raises
    ------
    InputError
        No topic sent a LaserScan within ``wait_s``; a bad first message.
    """

    def __init__(self, node: ZenohNode, topics: Sequence[str], *,
                 scanners_toml: str | PathLike[str] | None = None, wait_s: float = 10.0) -> None:
        self.node = node
        self.topics = tuple(topics)
        self.name = f"zenoh {node.endpoint} ({', '.join(self.topics)})"
        self.rejected = dict.fromkeys(self.topics, 0)
        self._want = (wire.dds_type(wire.LASERSCAN), wire.type_hash(wire.LASERSCAN))
        self._lock = threading.Condition()
        self._first: dict[str, bytes] = {}
        self._index = dict.fromkeys(self.topics, 0)
        self._into: LiveInput | None = None
        self._events: list[str] = []
        self._subs: list[Any] = []
        for topic in self.topics:
            node.entity("MS", topic, wire.LASERSCAN)
            self._subs.append(node.session.declare_subscriber(
                wire.topic_pattern(node.domain, topic), self._callback(topic)))
        self.scanners, self.fixed_frame = self._discover(wait_s, scanners_toml)
        self._by_topic = {s.name: s for s in self.scanners}

    def _callback(self, topic: str) -> Any:
        return lambda sample: self._on_sample(topic, sample)

    def _discover(self, wait_s: float, scanners_toml: str | PathLike[str] | None
                  ) -> tuple[tuple[Scanner, ...], str]:
        deadline = time.monotonic() + wait_s
        with self._lock:
            while len(self._first) < len(self.topics) and time.monotonic() < deadline:
                self._lock.wait(max(0.0, deadline - time.monotonic()))
            firsts = dict(self._first)
        where_ = f"--zenoh {self.node.endpoint}: "
        if not firsts:
            raise InputError(f"{where_}no LaserScan on {', '.join(self.topics)} within "
                             f"{wait_s:g} s (domain {self.node.domain})")
        for topic in self.topics:
            if topic not in firsts:
                self._events.append(f"topic {topic}: no LaserScan within {wait_s:g} s; "
                                    f"going on without it")
        found = [scanner_from_first(t, firsts[t], True, f"{where_}{where(None, t, 0)}")[0]
                 for t in self.topics if t in firsts]
        self._geometry = {s.name: (s.angle_min, s.angle_increment) for s in found}
        self._frames = {s.name: (s.frame_id.encode(), b"/" + s.frame_id.encode())
                        for s in found}
        toml = None
        if scanners_toml is not None:
            fixed, poses = load_scanners_toml(scanners_toml)
            toml = (scanners_toml, fixed, poses)
        return resolve_poses(found, file=f"zenoh {self.node.endpoint}", toml=toml,
                             transforms=())

    def _on_sample(self, topic: str, sample: Any) -> None:
        """A zenoh sample of ``topic`` (a zenoh thread): a scan, or a rejection reported."""
        key = str(sample.key_expr)
        try:
            got = tuple(key.rsplit("/", 2)[1:])
            if got != self._want:
                raise InputError(f"type {got[0]} {got[1]} is not {wire.LASERSCAN} "
                                 f"{self._want[1]} (another type, or another ROS "
                                 f"distribution's definition)")
            raw = sample.payload.to_bytes()
            att = sample.attachment
            seq = wire.parse_attachment(att.to_bytes())[0] if att is not None else None
            with self._lock:
                if self._into is None:
                    if topic not in self._first:
                        self._first[topic] = raw
                        self._lock.notify_all()
                    return
                scanner = self._by_topic.get(topic)
                if scanner is None:
                    return
                index = self._index[topic]
                self._index[topic] = index + 1
                into = self._into
            ctx = where(None, topic, index, seq=seq)
            # a header stamp of 0: the arrival time instead (as a bag's receive time)
            into.push(decode_scan(scanner, self._geometry[topic], self._frames[topic], raw,
                                  True, index, time.time_ns(), ctx))
        except Exception as err:  # a bad sample never stops the others
            self._reject(topic, key, err)

    def _reject(self, topic: str, key: str, err: Exception) -> None:
        with self._lock:
            self.rejected[topic] += 1
            n = self.rejected[topic]
            if n <= REPORTED or n % 100 == 0:
                text = str(err) if isinstance(err, InputError) else f"{type(err).__name__}: {err}"
                line = f"zenoh {key}: sample skipped ({n} on this topic so far): {text}"
                if self._into is not None:
                    self._into.events.append(line)
                else:
                    self._events.append(line)

    def start(self, into: LiveInput) -> None:
        with self._lock:
            self._into = into
            into.events.extend(self._events)
            self._events = []

    def stop(self) -> None:
        subs, self._subs = self._subs, []
        for sub in subs:
            sub.undeclare()


class ZenohPublisher:
    """``--publish``: the steps as ROS 2 messages on the node's session (module docstring)."""

    def __init__(self, node: ZenohNode, fixed_frame: str) -> None:
        self.node = node
        self.fixed = fixed_frame
        self.store = wire.typestore()
        self.seq: dict[str, int] = {}
        self._pubs: dict[str, tuple[Any, bytes, str]] = {}
        for topic, ros_type in ((TRACKS, wire.MARKER_ARRAY), (PEOPLE, wire.POSE_ARRAY),
                                (COUNTS, wire.STRING), (COUNT, wire.INT32)):
            e = node.entity("MP", topic, ros_type)
            pub = node.session.declare_publisher(wire.topic_key(node.domain, topic, ros_type))
            self._pubs[topic] = (pub, e.gid(), ros_type)
            self.seq[topic] = 0

    def _put(self, topic: str, msg: Any) -> None:
        pub, gid, ros_type = self._pubs[topic]
        self.seq[topic] += 1
        payload = msg if isinstance(msg, bytes) else wire.serialize(msg, ros_type)
        pub.put(payload, attachment=wire.attachment(self.seq[topic], time.time_ns(), gid))

    def publish(self, step: LiveStep) -> None:
        T = self.store.types
        tracks, stamp = step.tracks, step.result.frame.stamp_ns
        markers = TrackMarkers(self.store, tracks, track_colors(tracks.track_id))
        # the bytes of markers.frame(…), written directly (rosbags' objects cost ~10×)
        self._put(TRACKS, marker_array_cdr(markers.specs(slice(0, len(tracks))), stamp,
                                           self.fixed))
        # yaw along the velocity (z = sin(yaw / 2), w = cos(yaw / 2)); libm's, as before
        halves = [math.atan2(vy, vx) / 2.0 for vx, vy in zip(tracks.vx.tolist(),
                                                              tracks.vy.tolist(), strict=True)]
        poses = np.zeros((len(tracks), 7))
        poses[:, 0], poses[:, 1] = tracks.x, tracks.y
        poses[:, 5] = [math.sin(h) for h in halves]
        poses[:, 6] = [math.cos(h) for h in halves]
        self._put(PEOPLE, wire.pose_array_cdr(stamp, self.fixed, poses))
        c = step.counts
        body = {"stamp": stamp / NS_PER_S, "people": len(tracks),
                "counts": dict(zip(c.scanner, c.count.tolist(), strict=True))}
        self._put(COUNTS, T[wire.STRING](data=json.dumps(body)))
        self._put(COUNT, T[wire.INT32](data=len(tracks)))

    def tick(self) -> None:
        pass

    def close(self) -> None:
        pubs, self._pubs = self._pubs, {}
        for pub, _, _ in pubs.values():
            pub.undeclare()
