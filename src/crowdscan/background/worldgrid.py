"""[R]'s occupancy idea on a world grid: the static background of a moving platform.

A moving scanner's beams sweep over the world, so a per-beam background
(:mod:`~crowdscan.background.reference`, :mod:`~crowdscan.background.occupancy`)
learns nothing that holds.  Placed by its pose in the fixed frame
(``/tf``, :mod:`crowdscan.io.placement`), every return falls in a cell of one
square grid of ``cell`` metres in that frame, and [R] §3's binary filter runs
per cell: a return raises its cell's evidence, a beam passing through a cell
lowers it, and a return is *static* when a cell within ``tolerance`` cells
of it holds ``time_to_static`` seconds of evidence.  Evidence is counted in
seconds (each scan adds the time since that scanner's previous one), so one
configuration serves any rate:

- a hit adds ``dt``, a free pass subtracts ``dt · cap / time_to_release``,
  clamped to ``[0, cap]`` with ``cap = 2 · time_to_static``.  A cell is
  10 cm and a chair leg 3 cm, so beams beside a thin post pass through its
  cell: with the default (a pass removes what a hit adds) a post seen from a
  driving robot still becomes static, whereas [R]'s fast release (1 s)
  cleared it for ever;
- a cell not observed before (never hit, never passed) may start its first
  hit at ``time_to_static − time_to_static_unseen`` (the shortcut of
  :mod:`~crowdscan.background.occupancy` for walls hidden since the start).
  Off by default: a driving robot sees new ground all the time, and people
  standing on it were absorbed (simulated robot, tuning seed 1, while building
  it: misses 123 → 352 at 1 s, 178 at 3 s).  Walls need no background here: the segments
  detector drops them by shape; the grid is for what has a leg's shape and
  does not walk (chair and table legs, poles).

**Drift.**  Odometry drifts (the simulated robot: ≈ 1 cm/s), so an old map
would put walls where they are no more.  The grid is *local* — ``radius``
metres around the latest scan's scanner, moved along with it (cells that
leave it are forgotten) — and *rolling*: a cell not observed for
``forget_time`` seconds reverts to never observed.  What remains is recent
evidence, against which the drift is below the ``tolerance`` while it
accumulates; and a cell hit within ``tolerance`` of a static cell turns
static after ``time_to_follow`` (1 s) of hits, so a wall or a chair leg that
the drift moves into the next cell stays static (seen half the time, it
would otherwise take 20 s there and be a person meanwhile: a robot circling a
room with 0.004 rad/s of heading drift, the tests).  A person brushing
past a post within a cell of it is the price.

A **relocalisation** (``/tf`` jumps: the scanner moves more than
:data:`JUMP_M` between two of its scans) makes the grid's cells wrong all at
once: it starts afresh.  (Not on a turn alone: a platform may turn fast in
place, and the simulated robot's heading swings where its person stops.)

Nothing is learnt ahead (no first pass over the recording: that would
smear the minutes of drift into one map), so the first ``time_to_static``
seconds have no background — except **the recording's map**: given its
``/map`` (:mod:`crowdscan.io.gridmap`) in the fixed frame (a robot that
localises in it), a return within ``tolerance`` cells of an occupied map cell
is static from the first scan (:meth:`WorldGridBackground.use_map`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from crowdscan.errors import InputError, where
from crowdscan.io.gridmap import GridMap
from crowdscan.params import check, positive
from crowdscan.types import NS_PER_S, BoolArray, FloatArray, IntArray, Scan, Scanner


@dataclass(frozen=True)
class WorldGridParams:
    """Parameters of the world grid (module docstring).

    Parameters
    ----------
    cell : float
        Cell size, metres (default 0.1).
    time_to_static : float
        Seconds of hits that turn a cell seen free before static (default 10).
    time_to_static_unseen : float
        The same for a cell not observed before (default 10: the same; the
        polar grid's 1 s absorbed people standing where the robot had not
        looked yet — module docstring).
    time_to_release : float
        Seconds of free passes from the upper clamp to empty (default 20: a
        pass removes what a hit adds; faster release cleared thin posts,
        whose cells beams beside them pass through).
    time_to_follow : float
        Seconds of hits that turn static a cell within ``tolerance`` of a
        static one (default 1: a surface that the drift moves into the next
        cell stays static — module docstring).
    tolerance : int
        Cells either side consulted when judging a return (default 1).
    radius : float
        Half the side of the local grid, metres; 0 (default) = the largest
        ``range_max`` of the scanners + 1 m, at most 40 m.
    forget_time : float
        A cell not observed for this long reverts to never observed, seconds
        (default 30).
    inf_free_fraction : float
        A beam without a return frees its cells up to this fraction of its
        ``range_max`` (default 0.9; as the polar grid's).
    """

    cell: float = 0.1
    time_to_static: float = 10.0
    time_to_static_unseen: float = 10.0
    time_to_release: float = 20.0
    time_to_follow: float = 1.0
    tolerance: int = 1
    radius: float = 0.0
    forget_time: float = 30.0
    inf_free_fraction: float = 0.9

    def __post_init__(self) -> None:
        positive(self, "cell", "time_to_static", "time_to_release", "forget_time")
        check(0.0 < self.time_to_static_unseen <= self.time_to_static,
              f"time_to_static_unseen = {self.time_to_static_unseen} must be in "
              f"(0, time_to_static = {self.time_to_static}]")
        check(0.0 < self.time_to_follow <= self.time_to_static,
              f"time_to_follow = {self.time_to_follow} must be in "
              f"(0, time_to_static = {self.time_to_static}]")
        check(0 <= self.tolerance <= 5, f"tolerance = {self.tolerance} must be in [0, 5]")
        check(math.isfinite(self.radius) and self.radius >= 0,
              f"radius = {self.radius} must be >= 0")
        check(0.0 <= self.inf_free_fraction <= 1.0,
              f"inf_free_fraction = {self.inf_free_fraction} must be in [0, 1]")


#: the longest step (seconds) between two scans of a scanner that counts as evidence
_MAX_DT = 0.5
#: the auto radius's upper limit, metres
_MAX_RADIUS = 40.0
#: scans between two sweeps for cells not observed for ``forget_time``
_FORGET_EVERY = 10
#: a step of a scanner between two of its scans beyond this is a jump (metres)
JUMP_M = 1.0


class WorldGridBackground:
    """The :class:`~crowdscan.background.BackgroundModel` of ``background = "world"``.

    One grid for all scanners (they share the fixed frame).  ``foreground``
    updates the grid with the scan, then judges it.
    """

    def __init__(self, scanners: Sequence[Scanner], params: WorldGridParams | None = None):
        self.params = p = params if params is not None else WorldGridParams()
        self.scanners = tuple(scanners)
        names = [s.name for s in self.scanners]
        for name in names:
            if names.count(name) > 1:
                raise InputError(f"{where(topic=name)}duplicate scanner name")
        reach = max((s.range_max for s in self.scanners), default=10.0)
        radius = p.radius or min(reach + 1.0, _MAX_RADIUS)
        self.n = 2 * math.ceil(radius / p.cell) + 1
        self.cap = np.float32(2 * p.time_to_static)
        self.evidence = np.zeros((self.n, self.n), np.float32)
        self.seen = np.zeros((self.n, self.n), bool)
        self.last = np.zeros((self.n, self.n), np.float64)   # seconds, last observed
        self.corner: tuple[int, int] | None = None           # cell index of [0, 0]
        self._prev_ns: dict[str, int] = {}
        self._prev_xy: dict[str, tuple[float, float]] = {}
        self._scans = 0
        self.map: GridMap | None = None
        self._map_margin = 0

    def use_map(self, gridmap: GridMap) -> None:
        """Hold static every return on an occupied cell of ``gridmap`` (in the fixed frame)."""
        self.map = gridmap
        self._map_margin = math.ceil(self.params.tolerance * self.params.cell
                                     / gridmap.resolution - 1e-9)

    # ------------------------------------------------------------------ geometry
    def _recentre(self, x: float, y: float) -> None:
        """Keep the scanner near the grid's middle: shift it by whole cells, forget the rest."""
        c = self.params.cell
        want = (math.floor(x / c) - self.n // 2, math.floor(y / c) - self.n // 2)
        if self.corner is None:
            self.corner = want
            return
        dx, dy = want[0] - self.corner[0], want[1] - self.corner[1]
        if max(abs(dx), abs(dy)) <= self.n // 8:
            return
        self.corner = want
        for name in ("evidence", "seen", "last"):
            old = getattr(self, name)
            new = np.zeros_like(old)
            if abs(dx) < self.n and abs(dy) < self.n:
                src = old[max(dx, 0):self.n + min(dx, 0), max(dy, 0):self.n + min(dy, 0)]
                new[max(-dx, 0):max(-dx, 0) + src.shape[0],
                    max(-dy, 0):max(-dy, 0) + src.shape[1]] = src
            setattr(self, name, new)

    def _cells(self, xy: FloatArray) -> tuple[IntArray, BoolArray]:
        """Flat cell index of each point, and whether it lies on the grid."""
        assert self.corner is not None
        c = self.params.cell
        i = np.floor(xy[:, 0] / c).astype(np.int64) - self.corner[0]
        j = np.floor(xy[:, 1] / c).astype(np.int64) - self.corner[1]
        on = (i >= 0) & (i < self.n) & (j >= 0) & (j < self.n)
        return np.where(on, i * self.n + j, 0), on

    def _returns(self, scan: Scan) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The scanner's position, each beam's direction (n, 2) and its range."""
        pose = scan.scanner.pose
        ang = scan.scanner.angles + pose.yaw
        return (np.array([pose.x, pose.y]), np.column_stack([np.cos(ang), np.sin(ang)]),
                scan.ranges)

    # ------------------------------------------------------------------ the model
    def _dt(self, scan: Scan) -> float:
        """Seconds of evidence the scan adds: since that scanner's previous one."""
        prev = self._prev_ns.get(scan.scanner.name)
        self._prev_ns[scan.scanner.name] = scan.stamp_ns
        if prev is None:
            return min(scan.scanner.scan_time or 0.1, _MAX_DT)
        return min(max((scan.stamp_ns - prev) / NS_PER_S, 0.0), _MAX_DT)

    def _free_cells(self, scan: Scan, origin: FloatArray, dirs: FloatArray) -> IntArray:
        """The cells the scan's beams pass through (flat indices, duplicates kept).

        Samples one cell apart up to each return (less the tolerance's cells, so
        range noise does not clear the surface) or, without one, a fraction of
        the range limit; on every k-th beam only, k such that neighbouring
        sampled beams stay less than two cells apart at the range limit (a
        cell between them is passed in the next scans, the platform moving;
        this is most of the grid's cost).
        """
        p, r = self.params, scan.ranges
        stop = np.where(np.isfinite(r), r - (p.tolerance + 1) * p.cell,
                        np.where(np.isnan(r), 0.0, p.inf_free_fraction * scan.scanner.range_max))
        spread = abs(scan.scanner.angle_increment) * scan.scanner.range_max
        every = max(1, int(2 * p.cell / spread)) if spread > 0 else 1
        sub = stop[::every]
        steps = np.arange(0.0, max(float(sub.max(initial=0.0)), 0.0), p.cell)
        beam, k = np.nonzero(steps[None, :] < sub[:, None])
        idx, on = self._cells(origin + dirs[::every][beam] * steps[k, None])
        return idx[on]

    def _update(self, scan: Scan, hit_idx: IntArray, origin: FloatArray,
                dirs: FloatArray) -> None:
        """[R]'s filter on the cells of the scan's returns ``hit_idx`` and its free passes."""
        p = self.params
        dt = self._dt(scan)
        now = scan.stamp_ns / NS_PER_S
        hits = np.unique(hit_idx)
        free = np.zeros(self.n * self.n, bool)
        free[self._free_cells(scan, origin, dirs)] = True
        free[hits] = False
        passed = np.flatnonzero(free)
        e, seen, last = self.evidence.reshape(-1), self.seen.reshape(-1), self.last.reshape(-1)
        new = hits[~seen[hits]]
        e[new] = p.time_to_static - p.time_to_static_unseen
        follow = hits[self._near_static(hits)]
        e[follow] = np.maximum(e[follow], p.time_to_static - p.time_to_follow)
        e[hits] = np.minimum(e[hits] + dt, self.cap)
        e[passed] = np.maximum(e[passed] - dt * self.cap / p.time_to_release, 0.0)
        for cells in (hits, passed):
            seen[cells] = True
            last[cells] = now
        self._scans += 1
        if self._scans % _FORGET_EVERY == 0:
            stale = seen & (now - last > p.forget_time)
            e[stale], seen[stale] = 0.0, False

    def _jumped(self, scan: Scan) -> None:
        """Start afresh when the scanner jumped since its previous scan (module docstring)."""
        pose = scan.scanner.pose
        prev = self._prev_xy.get(scan.scanner.name)
        self._prev_xy[scan.scanner.name] = (pose.x, pose.y)
        if prev is not None and math.hypot(pose.x - prev[0], pose.y - prev[1]) > JUMP_M:
            self.evidence[:] = 0.0
            self.seen[:] = False

    def _near_static(self, flat: IntArray) -> BoolArray:
        """Whether a static cell lies within ``tolerance`` cells of each cell ``flat``."""
        static = self.evidence >= self.params.time_to_static
        t = self.params.tolerance
        i, j = np.divmod(flat, self.n)
        out = np.zeros(flat.shape[0], bool)
        for di in range(-t, t + 1):
            ii = np.clip(i + di, 0, self.n - 1)
            for dj in range(-t, t + 1):
                out |= static[ii, np.clip(j + dj, 0, self.n - 1)]
        return out

    def _judge(self, scan: Scan, update: bool) -> BoolArray:
        """(n_beams,) the returns within ``tolerance`` cells of a static cell."""
        origin, dirs, r = self._returns(scan)
        if update:
            self._jumped(scan)
            self._recentre(float(origin[0]), float(origin[1]))
        out = np.zeros(r.shape[0], bool)
        if self.corner is None:
            return out
        hit = np.flatnonzero(np.isfinite(r))
        xy = origin + dirs[hit] * r[hit, None]
        idx, on = self._cells(xy)
        if update:
            self._update(scan, idx[on], origin, dirs)
        out[hit[on]] = self._near_static(idx[on])
        if self.map is not None:
            out[hit] |= self.map.at(xy, self._map_margin)
        return out

    def foreground(self, scan: Scan) -> BoolArray:
        """(n_beams,) True for a return that is not static (after learning the scan)."""
        return np.isfinite(scan.ranges) & ~self._judge(scan, update=True)

    def static(self, scan: Scan) -> BoolArray:
        """(n_beams,) True for a return on a static cell (the grid is not updated)."""
        return self._judge(scan, update=False)

    def ready(self, scanner: str) -> bool:
        """Always True: the grid learns as it goes (module docstring)."""
        return True
