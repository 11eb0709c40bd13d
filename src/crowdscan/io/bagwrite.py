"""Write recordings of 2-D laser scanners as ``.mcap`` (ROS2 messages, through :mod:`rosbags`).

:func:`write_recording` writes what :func:`crowdscan.io.rosbag.open_recording`
reads back: one ``sensor_msgs/LaserScan`` topic per scanner and the poses on
``/tf_static``, the file replaced atomically (complete or not at all).
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from crowdscan.errors import CrowdscanError, InputError, where
from crowdscan.io.atomic import atomic_folder, commit_file
from crowdscan.io.rosbag import LASERSCAN, MAX_STAMP_NS, TF_STATIC, TFMESSAGE
from crowdscan.types import NS_PER_S, Scan, Scanner


@contextlib.contextmanager
def mcap_writer(target: Path) -> Iterator[Any]:
    """A rosbags ROS2 writer (mcap storage) whose file replaces ``target`` atomically.

    rosbags writes a bag *folder*; this writes it in a temp folder beside
    ``target`` (:func:`crowdscan.io.atomic.atomic_folder`) and moves its single
    ``.mcap`` over ``target`` when the block ends without error — otherwise
    ``target`` is left untouched and the temp folder is removed.

    Raises
    ------
    InputError
        An unwritable destination (any ``OSError``, translated).
    """
    with atomic_folder(target) as tmpdir:
        try:
            bagdir = tmpdir / "bag"
            with Writer(bagdir, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
                yield writer
            mcaps = sorted(bagdir.glob("*.mcap"))
            if len(mcaps) != 1:
                raise InputError(f"{target}: rosbags wrote {len(mcaps)} .mcap files, "
                                 "expected 1")
            commit_file(mcaps[0], target)
        except CrowdscanError:
            raise
        except OSError as err:
            raise InputError(f"{target}: cannot write: {err.strerror or err}") from err


def write_recording(
    path: str | os.PathLike[str],
    scanners: Sequence[Scanner],
    scans: Iterable[Scan],
    *,
    fixed_frame: str = "world",
) -> None:
    """Write scans as a bare ROS2 ``.mcap`` file that :func:`open_recording` reads back exactly.

    One ``sensor_msgs/msg/LaserScan`` topic per scanner (topic = ``scanner.name``,
    ``header.frame_id = scanner.frame_id``) and ``/tf_static`` with one
    ``fixed_frame → frame_id`` transform per scanner (its pose as x, y and a
    yaw quaternion; skipped when ``frame_id == fixed_frame``).  Scans are
    written as they come (streaming); the message time is the scan's stamp.
    Ranges are stored as float32 (as LaserScan does); intensities empty.

    Parameters
    ----------
    path : path-like
        Destination ``.mcap`` file, replaced atomically (written in a temp
        folder beside it, then moved).
    scanners : sequence of Scanner
    scans : iterable of Scan
        Each scan's ``scanner.name`` must be one of ``scanners``.
    fixed_frame : str
        Parent frame of the ``/tf_static`` transforms.

    Raises
    ------
    InputError
        A scan of an unknown scanner, two scanners with one name, an unwritable destination.
    """
    target = Path(path)
    names = [s.name for s in scanners]
    if len(set(names)) != len(names):
        raise InputError(f"{target}: scanner names are not unique: {names}")
    store = get_typestore(Stores.ROS2_HUMBLE)
    by_name = {s.name: s for s in scanners}
    iterator = iter(scans)
    first = next(iterator, None)
    with mcap_writer(target) as writer:
        conns = {s.name: writer.add_connection(s.name, LASERSCAN, typestore=store)
                 for s in scanners}
        tf = [s for s in scanners if s.frame_id != fixed_frame]
        if tf:
            t0 = first.stamp_ns if first is not None else 0
            t0 = t0 if 0 <= t0 < MAX_STAMP_NS else 0  # the scan loop reports it
            tfconn = writer.add_connection(TF_STATIC, TFMESSAGE, typestore=store)
            writer.write(tfconn, t0, store.serialize_cdr(
                tf_static_message(store, tf, fixed_frame, t0), TFMESSAGE))
        if first is not None:
            for scan in _chain(first, iterator):
                s = by_name.get(scan.scanner.name)
                if s is None:
                    raise InputError(f"{where(target, scan.scanner.name, scan.index)}scan "
                                     f"of a scanner not in the list ({', '.join(names)})")
                if not 0 <= scan.stamp_ns < MAX_STAMP_NS:
                    raise InputError(f"{where(target, s.name, scan.index)}stamp "
                                     f"{scan.stamp_ns} ns does not fit a ROS2 time "
                                     f"(0 <= sec < 2**31)")
                writer.write(conns[s.name], scan.stamp_ns,
                             store.serialize_cdr(laserscan_message(store, s, scan), LASERSCAN))


def ros_time(store: Any, ns: int) -> Any:
    """``builtin_interfaces/msg/Time`` of a stamp in ns (``store``: a rosbags typestore)."""
    return store.types["builtin_interfaces/msg/Time"](sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)


def laserscan_message(store: Any, scanner: Scanner, scan: Scan) -> Any:
    """``sensor_msgs/msg/LaserScan`` of ``scan`` with ``scanner``'s geometry (float32 ranges)."""
    T = store.types
    s = scanner
    return T[LASERSCAN](
        header=T["std_msgs/msg/Header"](stamp=ros_time(store, scan.stamp_ns),
                                        frame_id=s.frame_id),
        angle_min=s.angle_min, angle_max=s.angle_max,
        angle_increment=s.angle_increment, time_increment=s.time_increment,
        scan_time=s.scan_time, range_min=s.range_min, range_max=s.range_max,
        ranges=np.asarray(scan.ranges, dtype=np.float32), intensities=np.zeros(0, np.float32))


def tf_static_message(store: Any, scanners: Sequence[Scanner], fixed_frame: str,
                      stamp_ns: int) -> Any:
    """``tf2_msgs/msg/TFMessage``: each scanner's 2-D pose under ``fixed_frame`` at ``stamp_ns``."""
    T = store.types
    header = T["std_msgs/msg/Header"]
    Vector3, Quaternion = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
    return T[TFMESSAGE](transforms=[
        T["geometry_msgs/msg/TransformStamped"](
            header=header(stamp=ros_time(store, stamp_ns), frame_id=fixed_frame),
            child_frame_id=s.frame_id,
            transform=T["geometry_msgs/msg/Transform"](
                translation=Vector3(x=s.pose.x, y=s.pose.y, z=0.0),
                rotation=Quaternion(x=0.0, y=0.0, z=math.sin(s.pose.yaw / 2),
                                    w=math.cos(s.pose.yaw / 2))))
        for s in scanners])


def _chain(first: Scan, rest: Iterator[Scan]) -> Iterator[Scan]:
    yield first
    yield from rest
