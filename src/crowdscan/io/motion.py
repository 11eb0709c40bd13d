"""Fixed or moving: what a recording's ``/tf`` and its scans say about the scanners.

Three cases (``crowdscan info`` prints which, ``track`` and ``detect`` pick
their default from it when ``[pipeline] platform = "auto"``):

``tf = "moving"``
    A transform of ``/tf`` on the chain from a scanner's frame to its root
    takes more than one value (odometry, localisation): the platform moves
    and the recording says how.
``tf = "static"``
    ``/tf_static`` (or ``/tf`` with constant transforms) places the scanners
    and nothing on their chains moves: fixed scanners.
``tf = "none"``
    No ``/tf`` and no ``/tf_static`` (the scanner's own frame is the fixed
    frame).  Such a recording may be a fixed scanner (leg_tracker's
    ``demo_stationary_simple_environment.bag``) or a robot without odometry
    (``person_following_outdoor_1.bag``); its scans decide: the
    *agreement* is the median, over pairs of a scanner's scans
    :data:`LAG_S` apart, of the fraction of beams with a return in either
    whose ranges agree within :data:`AGREE_M`.  A fixed scanner sees its
    walls again (0.65 on the demo bag, people walking); a moving one does not
    (0.02 on the person-following bag).  Below :data:`STILL_AGREEMENT` it is
    ``moving``.

The platform is ``moving`` for ``tf = "moving"`` and for ``tf = "none"``
with agreement below :data:`STILL_AGREEMENT`; otherwise ``fixed`` (also
``tf = "none"`` with poses from a scanners TOML file: an installation).  Names
with and without a leading ``/`` are one frame.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from crowdscan.errors import InputError, where
from crowdscan.io.placement import Edge, Placement, PoseTrack
from crowdscan.io.rosbag import TF, TF_STATIC, Recording
from crowdscan.types import FloatArray, IntArray

TfKind = Literal["moving", "static", "none"]
Platform = Literal["fixed", "moving"]

#: seconds between the two scans of a pair compared for the agreement
LAG_S = 1.0
#: ranges closer than this (metres) agree
AGREE_M = 0.05
#: below this agreement a recording without /tf is a moving platform
STILL_AGREEMENT = 0.2
#: /tf messages read to tell moving from constant transforms
TF_SCAN_MESSAGES = 5000
#: a transform moving less than this (metres, radians) between messages is constant
_CONSTANT = 1e-6


@dataclass(frozen=True)
class Motion:
    """What :func:`platform_of` found.

    Attributes
    ----------
    tf : {"moving", "static", "none"}
    moving_frames : tuple of str
        The scanner frames whose chain moves (``tf = "moving"``).
    agreement : float or None
        The scans' agreement (measured only for ``tf = "none"``).
    platform : {"fixed", "moving"}
    """

    tf: TfKind
    moving_frames: tuple[str, ...]
    agreement: float | None
    platform: Platform

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {"tf": self.tf, "moving_frames": list(self.moving_frames),
                "agreement": self.agreement, "platform": self.platform}


def _edges(rec: Recording, topic: str, limit: int | None
           ) -> dict[tuple[str, str], tuple[IntArray, FloatArray]]:
    """``(parent, child)`` → its stamps (K,) and x, y, yaw (K, 3) on ``topic``."""
    out: dict[tuple[str, str], tuple[list[int], list[tuple[float, float, float]]]] = {}
    for k, (_, msg) in enumerate(rec.messages(topic)):
        if limit is not None and k >= limit:
            break
        for t in msg.transforms:
            tr, q = t.transform.translation, t.transform.rotation
            yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
            key = (t.header.frame_id.lstrip("/"), t.child_frame_id.lstrip("/"))
            stamps, values = out.setdefault(key, ([], []))
            stamps.append(t.header.stamp.sec * 1_000_000_000 + t.header.stamp.nanosec)
            values.append((tr.x, tr.y, yaw))
    return {k: (np.array(t, np.int64), np.array(v, np.float64)) for k, (t, v) in out.items()}


def _moves(v: FloatArray) -> bool:
    return v.shape[0] > 1 and float(np.ptp(v, axis=0).max()) > _CONSTANT


def tf_motion(rec: Recording) -> tuple[TfKind, tuple[str, ...]]:
    """The ``tf`` case of the module docstring, and the scanner frames that move."""
    has_tf, has_static = TF in rec.topics, TF_STATIC in rec.topics
    if not has_tf and not has_static:
        return "none", ()
    dynamic = _edges(rec, TF, TF_SCAN_MESSAGES) if has_tf else {}
    static = _edges(rec, TF_STATIC, None) if has_static else {}
    parent = {child: par for par, child in (*static, *dynamic)}
    moves = {child for (_, child), (_, v) in dynamic.items() if _moves(v)}
    moving = []
    for s in rec.scanners:
        frame, seen = s.frame_id, set()
        while frame in parent and frame not in seen:
            seen.add(frame)
            if frame in moves:
                moving.append(s.frame_id)
                break
            frame = parent[frame]
    return ("moving" if moving else "static"), tuple(dict.fromkeys(moving))


def tf_root(rec: Recording) -> str:
    """The root of the tf tree above the first scanner's frame (``track``'s default fixed frame).

    From ``/tf_static`` and the first :data:`TF_SCAN_MESSAGES` of ``/tf``, the
    chain :func:`placement_by_tf` follows (there from all of ``/tf``).
    """
    dynamic = _edges(rec, TF, TF_SCAN_MESSAGES) if TF in rec.topics else {}
    static = _edges(rec, TF_STATIC, None) if TF_STATIC in rec.topics else {}
    parent = {child: par for par, child in {**dynamic, **static}}
    chain = [rec.scanners[0].frame_id] if rec.scanners else []
    while chain and chain[-1] in parent and parent[chain[-1]] not in chain:
        chain.append(parent[chain[-1]])
    return chain[-1] if chain else rec.fixed_frame


def scan_agreement(rec: Recording) -> float:
    """The median agreement of scan pairs :data:`LAG_S` apart (module docstring); 1 if none."""
    history: dict[str, deque[tuple[int, FloatArray]]] = {s.name: deque() for s in rec.scanners}
    values: list[float] = []
    lag = round(LAG_S * 1e9)
    for scan in rec.scans():
        h = history[scan.scanner.name]
        h.append((scan.stamp_ns, scan.ranges))
        old = None
        while h and h[0][0] <= scan.stamp_ns - lag:
            old = h.popleft()[1]
        if old is None:
            continue
        if old.shape != scan.ranges.shape:
            continue
        a, b = old, scan.ranges
        with np.errstate(invalid="ignore"):
            same = np.count_nonzero(np.abs(a - b) < AGREE_M)   # inf − inf is NaN: no
        either = np.count_nonzero(np.isfinite(a) | np.isfinite(b))
        if either:
            values.append(same / either)
    return float(np.median(values)) if values else 1.0


def platform_of(rec: Recording) -> Motion:
    """Fixed or moving, by the rule of the module docstring (``tf = "none"``: one pass)."""
    kind, frames = tf_motion(rec)
    if kind == "moving":
        return Motion(kind, frames, None, "moving")
    if kind == "static" or any(s.pose_source == "toml" for s in rec.scanners):
        return Motion(kind, (), None, "fixed")
    agreement = scan_agreement(rec)
    return Motion(kind, (), agreement, "moving" if agreement < STILL_AGREEMENT else "fixed")


def placement_by_tf(rec: Recording, fixed_frame: str | None = None) -> tuple[str, Placement]:
    """Every scanner's :class:`~crowdscan.io.placement.PoseTrack` from all of ``/tf``.

    Parameters
    ----------
    rec : Recording
    fixed_frame : str, optional
        The frame the scans are placed in: an ancestor of every scanner's
        frame in the tf tree (default: the root above the first scanner).

    Returns
    -------
    fixed_frame : str
    Placement
        Apply it with :meth:`crowdscan.io.rosbag.Recording.place`.

    Raises
    ------
    InputError
        A scanner frame without a chain to ``fixed_frame``.
    """
    dynamic = _edges(rec, TF, None) if TF in rec.topics else {}
    static = _edges(rec, TF_STATIC, None) if TF_STATIC in rec.topics else {}
    edges = {**dynamic, **static}     # a static transform of a pair wins
    parent = {child: par for par, child in edges}
    fixed = None if fixed_frame is None else fixed_frame.lstrip("/")
    tracks: dict[str, PoseTrack] = {}
    for s in rec.scanners:
        chain, frame = [s.frame_id], s.frame_id
        while frame in parent and parent[frame] not in chain and frame != fixed:
            frame = parent[frame]
            chain.append(frame)
        if fixed is None:
            fixed = chain[-1]
        if chain[-1] != fixed:
            raise InputError(f"{where(rec.path, s.name)}frame {s.frame_id!r} has no /tf chain "
                             f"to the fixed frame {fixed!r} (it ends at {chain[-1]!r})")
        path = [edges[(chain[k + 1], chain[k])] for k in range(len(chain) - 1)][::-1]
        tracks[s.name] = PoseTrack(s.frame_id, tuple(
            Edge.of(t[:1], v[:1]) if not _moves(v) else Edge.of(t, v) for t, v in path))
    assert fixed is not None
    return fixed, Placement(tracks)
