"""A recording's map: ``/map`` (``nav_msgs/OccupancyGrid``), the static world a robot localises in.

A ROS map is a grid of ``info.width × info.height`` cells of
``info.resolution`` metres, row-major from ``info.origin`` (the pose of cell
(0, 0)'s corner in ``header.frame_id``), each cell ``-1`` (unknown) or an
occupancy probability 0–100.  A cell at or above :data:`OCCUPIED` is occupied
(map_server's ``occupied_thresh`` 0.65).  The world grid of a moving platform
takes the map's occupied cells as static from the first scan
(:meth:`crowdscan.background.worldgrid.WorldGridBackground.use_map`) when the
map is in the fixed frame the scans are placed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from crowdscan.errors import InputError, where
from crowdscan.io.rosbag import Recording
from crowdscan.types import BoolArray, FloatArray

#: the map's topic
MAP_TOPIC = "/map"
#: an occupancy value (0–100) at or above this is an occupied cell
OCCUPIED = 65


@dataclass(frozen=True, eq=False)
class GridMap:
    """The occupied cells of a map.

    Attributes
    ----------
    frame_id : str
        Its frame (no leading ``/``).
    resolution : float
        Cell size, metres.
    origin : (3,) ndarray
        x, y, yaw of cell (0, 0)'s corner in ``frame_id``.
    occupied : (H, W) ndarray of bool
        Row = y index, column = x index.
    """

    frame_id: str
    resolution: float
    origin: FloatArray
    occupied: BoolArray

    def at(self, xy: FloatArray, margin: int = 0) -> BoolArray:
        """(N,) whether each point (``frame_id``) is within ``margin`` cells of an occupied one."""
        x0, y0, yaw = (float(v) for v in self.origin)
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = xy[:, 0] - x0, xy[:, 1] - y0
        col = np.floor((c * dx + s * dy) / self.resolution).astype(np.int64)
        row = np.floor((-s * dx + c * dy) / self.resolution).astype(np.int64)
        h, w = self.occupied.shape
        out = np.zeros(xy.shape[0], bool)
        for dr in range(-margin, margin + 1):
            for dc in range(-margin, margin + 1):
                r, q = row + dr, col + dc
                inside = (r >= 0) & (r < h) & (q >= 0) & (q < w)
                out[inside] |= self.occupied[r[inside], q[inside]]
        return out


def read_map(rec: Recording, topic: str = MAP_TOPIC) -> GridMap | None:
    """The last map on ``topic`` of ``rec`` (None without the topic).

    Raises
    ------
    InputError
        A message that is not an ``OccupancyGrid`` (its ``info`` and ``data``),
        or whose data does not fill ``width × height``.
    """
    if topic not in rec.topics:
        return None
    last = None
    for k, (_, msg) in enumerate(rec.messages(topic)):
        try:
            info, data = msg.info, np.asarray(msg.data, np.int16)
            w, h, res = int(info.width), int(info.height), float(info.resolution)
            o, q = info.origin.position, info.origin.orientation
        except AttributeError as err:
            raise InputError(f"{where(rec.path, topic, k)}not a nav_msgs/OccupancyGrid: "
                             f"{err}") from err
        if data.size != w * h or not (res > 0 and math.isfinite(res)):
            raise InputError(f"{where(rec.path, topic, k)}{data.size} cells for {w} × {h}, "
                             f"resolution {res}")
        yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
        last = GridMap(msg.header.frame_id.lstrip("/"), res,
                       np.array([o.x, o.y, yaw]), (data >= OCCUPIED).reshape(h, w))
    return last
