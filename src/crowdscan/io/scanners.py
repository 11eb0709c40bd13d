"""Scanner poses: the scanners TOML file, ``/tf_static`` chains, and the precedence rule.

The TOML format (other tools write it too, so it is fixed)::

    fixed_frame = "world"      # optional
    [[scanner]]
    topic = "/scan_0"          # LaserScan topic in the recording
    x = 1.5                    # metres, in the fixed frame
    y = -0.25
    yaw = 0.7854               # radians, counter-clockwise

Every ``[[scanner]]`` needs all four keys; no other key is accepted.

Precedence when a recording is opened (:func:`resolve_poses`): the TOML file
when given (it must then name every scanner of the recording and nothing
else) > the recording's ``/tf_static`` (chains from the fixed frame to each
scan's ``frame_id``, 3-D transforms projected onto the plane; a scanner whose z
axis points down — mounted upside down — gets mirrored beam angles, ``angle_min``
and ``angle_increment`` negated) > the identity when the recording has exactly
one scanner.  Several scanners and no poses is
an :class:`~crowdscan.errors.InputError`.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from os import PathLike
from typing import Any

import numpy as np

from crowdscan.errors import ConfigError, InputError
from crowdscan.io.atomic import atomic_write
from crowdscan.tomlio import dumps_toml, load_toml
from crowdscan.types import FloatArray, Scanner, ScannerPose

_TOP_KEYS = ("fixed_frame", "scanner")
_SCANNER_KEYS = ("topic", "x", "y", "yaw")


def load_scanners_toml(
    path: str | PathLike[str],
) -> tuple[str | None, dict[str, ScannerPose]]:
    """Read a scanners TOML file.

    Parameters
    ----------
    path : path-like
        The TOML file (format in the module docstring).

    Returns
    -------
    fixed_frame : str or None
        The ``fixed_frame`` key, ``None`` when absent.
    poses : dict of str to ScannerPose
        Topic → pose, in file order.

    Raises
    ------
    InputError
        Missing or unreadable file.
    ConfigError
        Bad TOML, an unknown key, a missing key, a value of the wrong type,
        a non-finite value, a duplicated topic, or no ``[[scanner]]`` at all.
    """
    data = load_toml(path)
    for key in data:
        if key not in _TOP_KEYS:
            raise ConfigError(f"{path}: unknown key {key!r} (known: {', '.join(_TOP_KEYS)})")
    fixed = data.get("fixed_frame")
    if fixed is not None and (not isinstance(fixed, str) or not fixed):
        raise ConfigError(f"{path}: fixed_frame = {fixed!r}: expected a non-empty string")
    entries = data.get("scanner")
    if not isinstance(entries, list) or not entries or not all(isinstance(e, dict)
                                                              for e in entries):
        raise ConfigError(f"{path}: expected one or more [[scanner]] tables, got "
                          f"{'nothing' if entries is None else repr(entries)}")
    poses: dict[str, ScannerPose] = {}
    for i, entry in enumerate(entries):
        ctx = f"{path}: [[scanner]] {i}"
        for key in entry:
            if key not in _SCANNER_KEYS:
                raise ConfigError(f"{ctx}: unknown key {key!r} (known: {', '.join(_SCANNER_KEYS)})")
        for key in _SCANNER_KEYS:
            if key not in entry:
                raise ConfigError(f"{ctx}: missing key {key!r}")
        topic = entry["topic"]
        if not isinstance(topic, str) or not topic:
            raise ConfigError(f"{ctx}: topic = {topic!r}: expected a non-empty string")
        values: list[float] = []
        for key in ("x", "y", "yaw"):
            value = entry[key]
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"{ctx} ({topic}): {key} = {value!r}: expected a number")
            if not math.isfinite(value):
                raise ConfigError(f"{ctx} ({topic}): {key} = {value!r}: must be finite")
            values.append(float(value))
        if topic in poses:
            raise ConfigError(f"{ctx}: topic {topic!r} appears twice")
        poses[topic] = ScannerPose(*values)
    return fixed, poses


def write_scanners_toml(
    path: str | PathLike[str], scanners: Sequence[Scanner], fixed_frame: str = "world"
) -> None:
    """Write the scanners' poses in the scanners TOML format, atomically.

    Parameters
    ----------
    path : path-like
        Destination file.
    scanners : sequence of Scanner
        One ``[[scanner]]`` per scanner: ``topic = scanner.name`` and its pose.
    fixed_frame : str
        Written as the ``fixed_frame`` key.
    """
    table: dict[str, Any] = {
        "fixed_frame": fixed_frame,
        "scanner": [
            {"topic": s.name, "x": s.pose.x, "y": s.pose.y, "yaw": s.pose.yaw} for s in scanners
        ],
    }
    atomic_write(path, dumps_toml(table))


@dataclass(frozen=True)
class StaticTransform:
    """One ``geometry_msgs/TransformStamped`` of ``/tf_static``: ``parent ← child``.

    ``translation`` is (3,), ``rotation`` the (4,) quaternion ``x, y, z, w``.
    """

    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]

    def matrix(self) -> FloatArray:
        """The 4 × 4 homogeneous transform child → parent."""
        x, y, z, w = self.rotation
        n = math.sqrt(x * x + y * y + z * z + w * w)
        if not math.isfinite(n) or n == 0.0:
            raise InputError(f"/tf_static: {self.parent} -> {self.child}: "
                             f"quaternion {self.rotation} is not a rotation")
        x, y, z, w = x / n, y / n, z / n, w / n
        m = np.eye(4)
        m[:3, :3] = [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
        m[:3, 3] = self.translation
        return m


def _tf_graph(transforms: Sequence[StaticTransform]) -> dict[str, list[tuple[str, FloatArray]]]:
    # undirected graph: an edge parent→child carries child→parent, the reverse its inverse,
    # so a chain may be walked in either direction
    graph: dict[str, list[tuple[str, FloatArray]]] = {}
    latest = {(t.parent, t.child): t for t in transforms}  # a later message overrides
    for t in latest.values():
        m = t.matrix()
        graph.setdefault(t.parent, []).append((t.child, m))
        inv = np.asarray(np.linalg.inv(m), dtype=np.float64)
        graph.setdefault(t.child, []).append((t.parent, inv))
    return graph


def tf_root(transforms: Sequence[StaticTransform], frame: str) -> str | None:
    """The topmost ancestor of ``frame`` in the ``/tf_static`` tree (``None`` if absent)."""
    parent = {t.child: t.parent for t in transforms}
    if frame not in parent and frame not in parent.values():
        return None
    seen = {frame}
    while frame in parent and parent[frame] not in seen:
        frame = parent[frame]
        seen.add(frame)
    return frame


def poses_from_tf(
    transforms: Sequence[StaticTransform], fixed_frame: str, frame_ids: Sequence[str]
) -> dict[str, ScannerPose]:
    """Resolve each frame's pose in ``fixed_frame`` through chains of static transforms.

    Parameters
    ----------
    transforms : sequence of StaticTransform
        All transforms of ``/tf_static`` (a later one for the same pair wins).
    fixed_frame : str
        The world frame.
    frame_ids : sequence of str
        The scanners' ``frame_id``.

    Returns
    -------
    dict of str to ScannerPose
        ``frame_id`` → pose for every frame connected to ``fixed_frame``; the
        3-D transform is projected onto the plane: ``(x, y)`` of its
        translation and the yaw of its rotation's x axis, ``atan2(R10, R00)``.
    """
    found = _tf_matrices(transforms, fixed_frame)
    out: dict[str, ScannerPose] = {}
    for fid in frame_ids:
        if fid in found:
            t = found[fid]
            out[fid] = ScannerPose(float(t[0, 3]), float(t[1, 3]),
                                   math.atan2(float(t[1, 0]), float(t[0, 0])))
    return out


def _tf_matrices(transforms: Sequence[StaticTransform], fixed_frame: str
                 ) -> dict[str, FloatArray]:
    """Frame → 4×4 transform into ``fixed_frame``, for every frame connected to it."""
    graph = _tf_graph(transforms)
    if fixed_frame not in graph:
        return {}
    # breadth-first from the fixed frame: T[f] maps f → fixed
    found: dict[str, FloatArray] = {fixed_frame: np.eye(4)}
    queue = deque([fixed_frame])
    while queue:
        frame = queue.popleft()
        for other, m in graph[frame]:
            if other not in found:
                found[other] = found[frame] @ m
                queue.append(other)
    return found


def upside_down_frames(transforms: Sequence[StaticTransform], fixed_frame: str,
                       frame_ids: Sequence[str]) -> set[str]:
    """The frames whose z axis points down in ``fixed_frame`` (scanners mounted upside down).

    Such a scanner sweeps clockwise as seen from above: in the plane its rotation is
    ``Rz(yaw)·diag(1, −1)``, so its beam ``θ`` points at world angle ``yaw − θ``.
    """
    found = _tf_matrices(transforms, fixed_frame)
    return {f for f in frame_ids if f in found and float(found[f][2, 2]) < 0.0}


def resolve_poses(
    scanners: Sequence[Scanner],
    *,
    file: str | PathLike[str],
    toml: tuple[str | PathLike[str], str | None, Mapping[str, ScannerPose]] | None,
    transforms: Sequence[StaticTransform],
) -> tuple[tuple[Scanner, ...], str]:
    """Give every scanner its pose by the precedence rule of this module.

    Parameters
    ----------
    scanners : sequence of Scanner
        The recording's scanners (identity poses).
    file : path-like
        The recording, for messages.
    toml : (path, fixed_frame, poses) or None
        What :func:`load_scanners_toml` read, with its path.
    transforms : sequence of StaticTransform
        The recording's ``/tf_static`` content.

    Returns
    -------
    scanners : tuple of Scanner
        With ``pose`` and ``pose_source`` set.
    fixed_frame : str
        The world frame's name.

    Raises
    ------
    ConfigError
        The TOML names a topic not in the recording, or misses one that is.
    InputError
        Several scanners and no poses for some of them.
    """
    names = [s.name for s in scanners]
    if toml is not None:
        tpath, tfixed, poses = toml
        for topic in poses:
            if topic not in names:
                raise ConfigError(f"{tpath}: topic {topic!r} is not a LaserScan topic of "
                                  f"{file} (topics: {', '.join(names)})")
        for name in names:
            if name not in poses:
                raise ConfigError(f"{tpath}: no [[scanner]] with topic {name!r}, a scanner of "
                                  f"{file}: its pose is missing")
        return tuple(s.with_pose(poses[s.name], "toml") for s in scanners), tfixed or "world"

    fixed = "world"
    if transforms:
        frames = {t.parent for t in transforms} | {t.child for t in transforms}
        if "world" not in frames:
            root = tf_root(transforms, scanners[0].frame_id)
            if root is not None:
                fixed = root
    tf_poses = poses_from_tf(transforms, fixed, [s.frame_id for s in scanners])
    flipped = upside_down_frames(transforms, fixed, [s.frame_id for s in scanners])
    out: list[Scanner] = []
    for s in scanners:
        if s.frame_id in tf_poses:
            if s.frame_id in flipped:
                # mounted upside down: mirror the beam angles (θ → −θ), then the pose's
                # yaw places them (see upside_down_frames)
                s = Scanner(s.name, s.frame_id, -s.angle_min, -s.angle_increment,
                            s.n_beams, s.range_min, s.range_max, s.pose, s.scan_time,
                            s.time_increment, s.pose_source)
            out.append(s.with_pose(tf_poses[s.frame_id], "tf_static"))
        elif len(scanners) == 1:
            out.append(s.with_pose(ScannerPose(), "identity"))
        else:
            raise InputError(
                f"{file}: topic {s.name}: no pose for frame {s.frame_id!r}: {len(scanners)} "
                f"scanners and no /tf_static chain from {fixed!r}; give poses with a scanners "
                f"TOML file (--scanners)")
    return tuple(out), fixed
