"""Helpers for the I/O tests (a uniquely named module; tests/ has no packages)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from crowdscan.types import Scan, Scanner, ScannerPose


def f32(x: float) -> float:
    """The nearest float32 value, as a float (LaserScan stores float32)."""
    return float(np.float32(x))


def make_scanner(name: str = "/scan_0", frame_id: str = "laser_0", n: int = 181,
                 pose: ScannerPose | None = None, increment: float = np.pi / 180,
                 angle_min: float = -np.pi / 2, scan_time: float = 0.05) -> Scanner:
    return Scanner(name, frame_id, f32(angle_min), f32(increment), n, f32(0.05), f32(20.0),
                   pose or ScannerPose(), scan_time=f32(scan_time), time_increment=f32(1e-4))


def make_scans(scanner: Scanner, count: int, *, start_ns: int = 1_700_000_000_000_000_000,
               period_ns: int = 50_000_000, offset_ns: int = 0, seed: int = 0) -> list[Scan]:
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        r = rng.uniform(0.1, 19.0, scanner.n_beams).astype(np.float32).astype(np.float64)
        r[rng.random(scanner.n_beams) < 0.1] = np.inf
        r[rng.random(scanner.n_beams) < 0.05] = np.nan
        out.append(Scan(scanner, start_ns + offset_ns + i * period_ns, r, i))
    return out


def write_raw_ros2(path: Path, messages: list[tuple[str, int, dict[str, Any]]], *,
                   storage: str = "mcap", other_topics: bool = False,
                   tf: Sequence[tuple[str, str, Sequence[float], Sequence[float]]] = ()) -> Path:
    """A ROS2 bag folder of LaserScan messages with any field values (even invalid ones).

    ``messages`` are ``(topic, stamp_ns, overrides)``; defaults are a 10-beam scan; an
    override ``raw`` (bytes) is written instead of the serialised message.
    ``tf`` entries ``(parent, child, (x, y, z), (qx, qy, qz, qw))`` go to ``/tf_static``.  The
    bag's receive time is the list position (in ms), so the bag keeps the list's order
    whatever the header stamps are.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    T = store.types
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        conns: dict[str, Any] = {}
        if other_topics:
            c = writer.add_connection("/chatter", "std_msgs/msg/String", typestore=store)
            writer.write(c, 1, store.serialize_cdr(T["std_msgs/msg/String"](data="hi"),
                                                   "std_msgs/msg/String"))
        if tf:
            c = writer.add_connection("/tf_static", "tf2_msgs/msg/TFMessage", typestore=store)
            msg = T["tf2_msgs/msg/TFMessage"](transforms=[
                T["geometry_msgs/msg/TransformStamped"](
                    header=T["std_msgs/msg/Header"](
                        stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0),
                        frame_id=parent),
                    child_frame_id=child,
                    transform=T["geometry_msgs/msg/Transform"](
                        translation=T["geometry_msgs/msg/Vector3"](x=t[0], y=t[1], z=t[2]),
                        rotation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2],
                                                                    w=q[3])))
                for parent, child, t, q in tf])
            writer.write(c, 1, store.serialize_cdr(msg, "tf2_msgs/msg/TFMessage"))
        for position, (topic, stamp, over) in enumerate(messages):
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, "sensor_msgs/msg/LaserScan",
                                                     typestore=store)
            fields: dict[str, Any] = {
                "angle_min": -0.5, "angle_max": 0.4, "angle_increment": 0.1,
                "time_increment": 0.0, "scan_time": 0.1, "range_min": 0.1, "range_max": 10.0,
                "ranges": np.full(10, 2.0, np.float32), "intensities": np.zeros(0, np.float32),
            }
            fields.update(over)
            fields["ranges"] = np.asarray(fields["ranges"], np.float32)
            header = T["std_msgs/msg/Header"](
                stamp=T["builtin_interfaces/msg/Time"](sec=stamp // 10**9,
                                                       nanosec=stamp % 10**9),
                frame_id=over.get("frame_id", topic.strip("/") + "_link"))
            fields.pop("frame_id", None)
            raw = fields.pop("raw", None)   # bytes as they are: a malformed message
            msg = T["sensor_msgs/msg/LaserScan"](header=header, **fields)
            writer.write(conns[topic], (position + 2) * 10**6,
                         raw if raw is not None
                         else store.serialize_cdr(msg, "sensor_msgs/msg/LaserScan"))
    return path
