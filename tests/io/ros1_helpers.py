"""Small ROS1 bags for the moving-platform tests: scans, /tf, leg_tracker labels."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag1 import Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

PERSON_MSG = "geometry_msgs/Pose pose\nuint32 id\n"
PERSON = "leg_tracker/msg/Person"
SCAN = "sensor_msgs/msg/LaserScan"
TF = "tf2_msgs/msg/TFMessage"
GRID = "nav_msgs/msg/OccupancyGrid"


def store() -> Any:
    ts = get_typestore(Stores.ROS1_NOETIC)
    ts.register(get_types_from_msg(PERSON_MSG, PERSON))
    if TF not in ts.types:
        ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", TF))
    return ts


def _time(ts: Any, ns: int) -> Any:
    return ts.types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def scan_msg(ts: Any, stamp_ns: int, ranges: Sequence[float], frame_id: str = "laser",
             angle_min: float = -0.5, increment: float = 0.1) -> Any:
    T = ts.types
    r = np.asarray(ranges, np.float32)
    return T[SCAN](header=T["std_msgs/msg/Header"](seq=0, stamp=_time(ts, stamp_ns),
                                                   frame_id=frame_id),
                   angle_min=angle_min, angle_max=angle_min + increment * (len(r) - 1),
                   angle_increment=increment, time_increment=0.0, scan_time=0.1,
                   range_min=0.05, range_max=10.0, ranges=r, intensities=np.zeros(0, np.float32))


def tf_msg(ts: Any, stamp_ns: int, transforms: Sequence[tuple[str, str, float, float, float]]
           ) -> Any:
    """``transforms``: (parent, child, x, y, yaw)."""
    T = ts.types
    return T[TF](transforms=[
        T["geometry_msgs/msg/TransformStamped"](
            header=T["std_msgs/msg/Header"](seq=0, stamp=_time(ts, stamp_ns), frame_id=p),
            child_frame_id=c,
            transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.0),
                rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2),
                                                            w=math.cos(yaw / 2))))
        for p, c, x, y, yaw in transforms])


def person_msg(ts: Any, ident: int, x: float, y: float) -> Any:
    T = ts.types
    return T[PERSON](pose=T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
        orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)), id=ident)


def write_ros1(path: Path, messages: Sequence[tuple[str, int, Any]]) -> Path:
    """A ROS1 bag of ``(topic, receive time ns, message)`` (types: scan, tf, Person, map)."""
    ts = store()
    kinds = {SCAN: SCAN, TF: TF, PERSON: PERSON, GRID: GRID}
    with Writer(path) as writer:
        conns: dict[str, Any] = {}
        for topic, t, msg in sorted(messages, key=lambda m: m[1]):
            kind = kinds[msg.__msgtype__]
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, kind, typestore=ts)
            writer.write(conns[topic], t, ts.serialize_ros1(msg, kind))
    return path


def map_msg(ts: Any, frame_id: str, occupied: np.ndarray, resolution: float,
            origin: tuple[float, float]) -> Any:
    """A ``nav_msgs/OccupancyGrid``: ``occupied`` (H, W) bool → 100, else 0."""
    T = ts.types
    h, w = occupied.shape
    pose = T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=origin[0], y=origin[1], z=0.0),
        orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
    info = T["nav_msgs/msg/MapMetaData"](map_load_time=_time(ts, 0), resolution=resolution,
                                         width=w, height=h, origin=pose)
    return T[GRID](header=T["std_msgs/msg/Header"](seq=0, stamp=_time(ts, 0), frame_id=frame_id),
                   info=info, data=np.where(occupied, 100, 0).astype(np.int8).reshape(-1))
