"""Scans of a moving scanner placed in the fixed frame, by its pose at each scan's stamp.

A :class:`PoseTrack` is one scanner's pose in the fixed frame over time: the
chain of transforms from the fixed frame to its ``frame_id``, each edge
sampled at its own stamps (``/tf``) or constant (``/tf_static``, and ``/tf``
edges that never change).  Its pose at a stamp composes every edge
interpolated there (x, y linearly, yaw linearly on the unwrapped angle).

The rule for a scan whose pose is not known (documented in docs/cli.md,
``crowdscan track``): a moving edge must have transforms on both sides of
the stamp no more than :data:`MAX_GAP_S` apart, or the stamp within
:data:`MAX_EXTRAPOLATION_S` of its first or last transform (held there).
Otherwise the scan is **skipped** (counted per scanner in
:attr:`Placement.skipped`): odometry that starts late, stops mid-way or
drops out for a while costs those scans, not the run.  A relocalisation (a
jump between two transforms) is interpolated like any other step.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field

import numpy as np

from crowdscan.types import FloatArray, IntArray, Scan, ScannerPose

#: largest gap (seconds) between two transforms of a moving edge that is interpolated
MAX_GAP_S = 0.5
#: a stamp this close (seconds) before the first / after the last transform holds it
MAX_EXTRAPOLATION_S = 0.1


@dataclass(frozen=True, eq=False)
class Edge:
    """One transform of the chain: ``parent ← child`` over time (one row: constant).

    ``stamp_ns`` (K,), and ``x, y, yaw`` (K,) (yaw unwrapped) of the child in the parent.
    """

    stamp_ns: IntArray
    x: FloatArray
    y: FloatArray
    yaw: FloatArray

    @staticmethod
    def of(stamp_ns: IntArray, xyyaw: FloatArray) -> Edge:
        """From unsorted samples (duplicated stamps: the last)."""
        order = np.argsort(stamp_ns, kind="stable")
        t, v = np.asarray(stamp_ns, np.int64)[order], np.asarray(xyyaw, np.float64)[order]
        last = np.concatenate([t[1:] != t[:-1], [True]]) if t.size else np.zeros(0, bool)
        t, v = t[last], v[last]
        return Edge(t, v[:, 0], v[:, 1], np.unwrap(v[:, 2]))

    def at(self, t: IntArray) -> tuple[FloatArray, FloatArray, FloatArray, np.ndarray]:
        """x, y, yaw at the stamps ``t`` and whether each is known (the module's rule)."""
        if self.stamp_ns.size == 1:
            n = t.shape[0]
            return (np.full(n, self.x[0]), np.full(n, self.y[0]), np.full(n, self.yaw[0]),
                    np.ones(n, bool))
        s = self.stamp_ns
        hi = np.searchsorted(s, t, side="left").clip(1, s.size - 1)
        gap = (s[hi] - s[hi - 1]) / 1e9
        inside = (t >= s[0]) & (t <= s[-1]) & (gap <= MAX_GAP_S)
        tol = MAX_EXTRAPOLATION_S * 1e9
        near_end = ((t < s[0]) & (s[0] - t <= tol)) | ((t > s[-1]) & (t - s[-1] <= tol))
        tf = t.astype(np.float64)
        sf = s.astype(np.float64)
        return (np.interp(tf, sf, self.x), np.interp(tf, sf, self.y),
                np.interp(tf, sf, self.yaw), inside | near_end)


@dataclass(frozen=True, eq=False)
class PoseTrack:
    """A scanner frame's pose in the fixed frame over time: the chain of edges, root first."""

    frame: str
    edges: tuple[Edge, ...]

    def poses(self, t: IntArray) -> tuple[FloatArray, FloatArray, FloatArray, np.ndarray]:
        """x, y, yaw of the frame in the fixed frame at ``t`` (composed), and known."""
        n = t.shape[0]
        x, y, yaw, ok = np.zeros(n), np.zeros(n), np.zeros(n), np.ones(n, bool)
        for edge in self.edges:
            ex, ey, eyaw, eok = edge.at(t)
            c, s = np.cos(yaw), np.sin(yaw)
            x, y, yaw = x + c * ex - s * ey, y + s * ex + c * ey, yaw + eyaw
            ok &= eok
        return x, y, yaw, ok

    def at(self, stamp_ns: int) -> ScannerPose | None:
        """The pose at one stamp, ``None`` when not known (the module's rule)."""
        x, y, yaw, ok = self.poses(np.array([stamp_ns], np.int64))
        if not ok[0]:
            return None
        return ScannerPose(float(x[0]), float(y[0]), math.remainder(float(yaw[0]), math.tau))


@dataclass
class Placement:
    """Pose tracks by scanner topic, and the scans skipped for want of a pose."""

    tracks: Mapping[str, PoseTrack]
    skipped: dict[str, int] = field(default_factory=dict)

    def place(self, scans: Iterable[Scan]) -> Iterator[Scan]:
        """Each scan at its scanner's pose at its stamp; scans without one are skipped."""
        for scan in scans:
            track = self.tracks.get(scan.scanner.name)
            if track is None:
                yield scan
                continue
            pose = track.at(scan.stamp_ns)
            if pose is None:
                self.skipped[scan.scanner.name] = self.skipped.get(scan.scanner.name, 0) + 1
                continue
            yield Scan(scan.scanner.with_pose(pose, "tf"), scan.stamp_ns, scan.ranges,
                       scan.index)
