"""The density map: person-seconds per square metre on a grid of ``[analysis] cell`` metres.

Every row adds the time its frame stands for (:class:`Timeline.dt`) to the
cell it lies in; divided by the cell's area that is person-seconds per m²
(over the whole analysed span: the mean density in people per m² is the map
divided by the span's seconds).  The grid covers the ``[floor]`` of the
zones file, or else the rows, zones and lines, grown to whole cells from
multiples of ``cell``; rows outside it are counted in ``outside``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from crowdscan.analytics.samples import Samples, Timeline
from crowdscan.analytics.zones import ZoneSet
from crowdscan.types import FloatArray


@dataclass(frozen=True, eq=False)
class DensityMap:
    """Person-seconds per m² on a grid.

    Parameters
    ----------
    x_edges : (X+1,) float64
    y_edges : (Y+1,) float64
    value : (Y, X) float64
        Row ``j``, column ``i`` is the cell ``[x_i, x_{i+1}) × [y_j, y_{j+1})``.
    outside : float
        Person-seconds of rows outside the grid.
    """

    x_edges: FloatArray
    y_edges: FloatArray
    value: FloatArray
    outside: float

    @property
    def cell_area(self) -> float:
        """m² of one cell."""
        return float((self.x_edges[1] - self.x_edges[0]) * (self.y_edges[1] - self.y_edges[0]))

    @property
    def person_seconds(self) -> float:
        """Σ over the grid (without ``outside``)."""
        return float(self.value.sum() * self.cell_area)


def grid_extent(zoneset: ZoneSet, *samples: Samples) -> tuple[float, float, float, float]:
    """``(xmin, xmax, ymin, ymax)`` of the map: the floor, else the rows, zones and lines."""
    if zoneset.floor is not None:
        pts = zoneset.floor
    else:
        parts = [np.column_stack((s.x, s.y)) for s in samples if len(s)]
        parts += [z.points for z in zoneset.zones]
        parts += [np.vstack((ln.a, ln.b)) for ln in zoneset.lines]
        pts = np.vstack(parts)
    cell = zoneset.params.cell
    xmin = math.floor(float(pts[:, 0].min()) / cell) * cell
    ymin = math.floor(float(pts[:, 1].min()) / cell) * cell
    xmax = max(math.ceil(float(pts[:, 0].max()) / cell) * cell, xmin + cell)
    ymax = max(math.ceil(float(pts[:, 1].max()) / cell) * cell, ymin + cell)
    return xmin, xmax, ymin, ymax


def density_map(samples: Samples, timeline: Timeline, extent: tuple[float, float, float, float],
                cell: float) -> DensityMap:
    """The map of ``samples`` on the grid of ``extent`` (see :func:`grid_extent`)."""
    xmin, xmax, ymin, ymax = extent
    nx = max(1, round((xmax - xmin) / cell))
    ny = max(1, round((ymax - ymin) / cell))
    x_edges = xmin + cell * np.arange(nx + 1)
    y_edges = ymin + cell * np.arange(ny + 1)
    w = timeline.dt[timeline.frame_of(samples.time)]
    i = np.floor((samples.x - xmin) / cell).astype(np.int64)
    j = np.floor((samples.y - ymin) / cell).astype(np.int64)
    ok = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
    value = np.bincount(j[ok] * nx + i[ok], weights=w[ok], minlength=nx * ny).reshape(ny, nx)
    return DensityMap(x_edges, y_edges, value / (cell * cell), float(w[~ok].sum()))
