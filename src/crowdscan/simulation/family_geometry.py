"""Geometry of the randomised family (:mod:`.family`): walls, scanners, clutter, coverage.

Every function draws from the generator it is given, in a fixed order, so
that a scene is a function of its seed.  Positions are rounded (mm, 0.1°) so
that ``scene.toml`` reads well and reloads to the same scene.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from crowdscan.simulation.raycast import beam_directions, cast_circles, cast_segments
from crowdscan.simulation.scene import (
    FloorParams,
    FurnitureParams,
    PillarParams,
    Scene,
    SensorParams,
    WallParams,
)
from crowdscan.types import FloatArray

Clear = Callable[[FloatArray, float], bool]
"""``clear(xy, radius)``: True when nobody ever walks within ``radius`` of ``xy``."""

KINDS = ("corner", "edge", "inside")
SCANNER_CLEARANCE = 1.0
"""Pillars and furniture keep this distance (m) from every scanner: a pillar
right in front of a scanner would blind it rather than clutter its view."""
STATIC_GAP = 0.6
"""Clear passage (m) between two pieces of clutter."""


def _r(value: float, digits: int = 3) -> float:
    return round(float(value), digits)


@dataclass(frozen=True)
class SensorModel:
    """One drawn scanner model: rate, beams, field of view, range limit and noise."""

    rate: float
    n_beams: int
    fov_deg: float
    range_max: float
    noise_sigma: float
    dropout: float
    mixed_pixel: float


def draw_model(rng: np.random.Generator) -> SensorModel:
    """A scanner model: 10–50 Hz, 180–1081 beams over 180–270°, 8–30 m, σ 0.5–3 cm,
    0–2 % dropouts, mixed pixels at 0–10 % of depth edges."""
    return SensorModel(rate=_r(rng.uniform(10.0, 50.0), 1), n_beams=int(rng.integers(180, 1082)),
                       fov_deg=_r(rng.uniform(180.0, 270.0), 1),
                       range_max=_r(rng.uniform(8.0, 30.0), 1),
                       noise_sigma=_r(rng.uniform(0.005, 0.03), 4),
                       dropout=_r(rng.uniform(0.0, 0.02), 4),
                       mixed_pixel=_r(rng.uniform(0.0, 0.1), 3))


def walls(floor: FloorParams, margin: float, sides: tuple[bool, ...],
          doors: tuple[tuple[float, float], ...] = (), door_width: float = 1.2
          ) -> tuple[WallParams, ...]:
    """The walls of the sides present (bottom, right, top, left), ``margin`` beyond the
    floor's edge, with a ``door_width`` gap at each door (doors need ``margin = 0``)."""
    x0, x1 = floor.xmin - margin, floor.xmax + margin
    y0, y1 = floor.ymin - margin, floor.ymax + margin
    corners = ((x0, y0), (x1, y0), (x1, y1), (x0, y1))
    out: list[WallParams] = []
    for k, present in enumerate(sides):
        if not present:
            continue
        a, b = np.array(corners[k]), np.array(corners[(k + 1) % 4])
        length = float(np.hypot(*(b - a)))
        cuts = sorted(float(np.dot(np.array(d) - a, b - a) / length) for d in doors
                      if _on_segment(np.array(d), a, b))
        lo = 0.0
        for c in cuts:
            if c - door_width / 2 > lo:
                out.append(_wall(a, b, lo / length, (c - door_width / 2) / length))
            lo = c + door_width / 2
        if lo < length:
            out.append(_wall(a, b, lo / length, 1.0))
    return tuple(out)


def _on_segment(p: FloatArray, a: FloatArray, b: FloatArray) -> bool:
    ab = b - a
    u = float(np.dot(p - a, ab) / np.dot(ab, ab))
    return 0.0 <= u <= 1.0 and float(np.hypot(*(a + u * ab - p))) < 1e-6


def _wall(a: FloatArray, b: FloatArray, u0: float, u1: float) -> WallParams:
    p, q = a + u0 * (b - a), a + u1 * (b - a)
    return WallParams(((_r(p[0]), _r(p[1])), (_r(q[0]), _r(q[1]))))


def doors_on_edges(rng: np.random.Generator, floor: FloorParams, n: int
                   ) -> tuple[tuple[float, float], ...]:
    """``n`` door points on the floor's edge, each on its own side, away from the corners."""
    sides = rng.permutation(4)[:n]
    out = []
    for k in sides.tolist():
        u = rng.uniform(0.25, 0.75)
        x = floor.xmin + u * (floor.xmax - floor.xmin)
        y = floor.ymin + u * (floor.ymax - floor.ymin)
        out.append([(x, floor.ymin), (floor.xmax, y), (x, floor.ymax), (floor.xmin, y)][k])
    return tuple((_r(x), _r(y)) for x, y in out)


def _pose(rng: np.random.Generator, floor: FloorParams, kind: str, corner: int, inset: float
          ) -> tuple[float, float, float]:
    """Position and yaw (degrees) of one scanner of ``kind``; ``inset`` > 0 is outside
    the floor's edge, < 0 inside it."""
    cx, cy = (floor.xmin + floor.xmax) / 2, (floor.ymin + floor.ymax) / 2
    if kind == "corner":
        sx = (floor.xmin - inset) if corner in (0, 3) else (floor.xmax + inset)
        sy = (floor.ymin - inset) if corner in (0, 1) else (floor.ymax + inset)
        yaw = math.degrees(math.atan2(cy - sy, cx - sx)) + rng.uniform(-5.0, 5.0)
    elif kind == "edge":
        side, u = int(rng.integers(0, 4)), rng.uniform(0.15, 0.85)
        x = floor.xmin + u * (floor.xmax - floor.xmin)
        y = floor.ymin + u * (floor.ymax - floor.ymin)
        sx, sy, yaw = [(x, floor.ymin - inset, 90.0), (floor.xmax + inset, y, 180.0),
                       (x, floor.ymax + inset, -90.0), (floor.xmin - inset, y, 0.0)][side]
        yaw += rng.uniform(-15.0, 15.0)
    else:
        # at least 1.5 m from the edges (a quarter of the width on a narrow floor)
        mx = min(1.5, (floor.xmax - floor.xmin) / 4)
        my = min(1.5, (floor.ymax - floor.ymin) / 4)
        sx = rng.uniform(floor.xmin + mx, floor.xmax - mx)
        sy = rng.uniform(floor.ymin + my, floor.ymax - my)
        yaw = rng.uniform(-180.0, 180.0)
    return _r(sx), _r(sy), _r((yaw + 180.0) % 360.0 - 180.0, 1)


@dataclass(frozen=True)
class Placed:
    """The scanners of one scene, what kind of place each has, and the posts that carry
    the ones inside the floor."""

    sensors: tuple[SensorParams, ...]
    kinds: tuple[str, ...]
    posts: tuple[PillarParams, ...]


def place_scanners(rng: np.random.Generator, floor: FloorParams, models: list[SensorModel],
                   kinds: list[str], inset: tuple[float, float], clear: Clear | None
                   ) -> Placed:
    """Scanners of the drawn ``kinds`` (corners distinct), facing into the floor.

    ``inset`` is the range of distances outside the floor's edge (negative: inside).
    Inside the floor a scanner stands on a post (a pillar behind it) when people
    avoid obstacles (``clear is None``), else only where nobody walks; where no such
    place is found it goes to an edge instead.
    """
    corners = list(rng.permutation(4))
    sensors, out_kinds, posts = [], [], []
    for k, (model, kind) in enumerate(zip(models, kinds, strict=True)):
        if kind == "corner" and not corners:
            kind = "edge"
        x, y, yaw = _pose(rng, floor, kind, int(corners.pop()) if kind == "corner" else 0,
                          rng.uniform(*inset))
        if kind == "inside" and clear is not None and not clear(np.array([x, y]), 0.8):
            kind = "edge"
            x, y, yaw = _pose(rng, floor, kind, 0, rng.uniform(*inset))
        if kind == "inside" and clear is None:
            radius = rng.uniform(0.1, 0.25)
            back = radius + 0.1
            th = math.radians(yaw)
            posts.append(PillarParams(_r(x - back * math.cos(th)), _r(y - back * math.sin(th)),
                                      _r(radius)))
        sensors.append(SensorParams(
            name=f"/scan_{k}", x=x, y=y, yaw_deg=yaw, fov_deg=model.fov_deg,
            n_beams=model.n_beams, rate=model.rate,
            phase=_r(rng.uniform(0.0, 1.0) / model.rate * 0.999, 6),
            range_max=model.range_max, noise_sigma=model.noise_sigma, dropout=model.dropout,
            mixed_pixel=model.mixed_pixel))
        out_kinds.append(kind)
    return Placed(tuple(sensors), tuple(out_kinds), tuple(posts))


def _rect_distance(f: FurnitureParams, xy: FloatArray) -> float:
    """Distance from ``xy`` to the rectangle ``f`` (0 inside)."""
    c, s = math.cos(math.radians(f.yaw_deg)), math.sin(math.radians(f.yaw_deg))
    dx, dy = xy[0] - f.x, xy[1] - f.y
    u, v = abs(c * dx + s * dy) - f.width / 2, abs(-s * dx + c * dy) - f.depth / 2
    return float(math.hypot(max(u, 0.0), max(v, 0.0)))


def clutter(rng: np.random.Generator, floor: FloorParams, margin: float,
            sensors: tuple[SensorParams, ...], taken: tuple[PillarParams, ...],
            clear: Clear | None) -> tuple[tuple[PillarParams, ...], tuple[FurnitureParams, ...]]:
    """0–6 pillars and 0–5 pieces of furniture, on the floor or between it and the walls.

    Each keeps :data:`SCANNER_CLEARANCE` from the scanners and :data:`STATIC_GAP`
    from the other clutter; on the floor of a replay only where nobody walks.
    """
    n_pillars, n_furniture = int(rng.integers(0, 7)), int(rng.integers(0, 6))
    pillars: list[PillarParams] = list(taken)
    furniture: list[FurnitureParams] = []
    for item in range(n_pillars + n_furniture):
        is_pillar = item < n_pillars
        for _ in range(30):
            strip = margin >= 0.8 and rng.random() < 0.4
            cand = _candidate(rng, floor, margin, is_pillar, strip)
            if _fits(cand, sensors, pillars, furniture, floor, clear):
                if isinstance(cand, PillarParams):
                    pillars.append(cand)
                else:
                    furniture.append(cand)
                break
    return tuple(pillars), tuple(furniture)


def _candidate(rng: np.random.Generator, floor: FloorParams, margin: float, is_pillar: bool,
               strip: bool) -> PillarParams | FurnitureParams:
    """One pillar or piece of furniture, on the floor or in the strip along a wall."""
    if strip:
        side, u = int(rng.integers(0, 4)), rng.uniform(0.05, 0.95)
        x = floor.xmin + u * (floor.xmax - floor.xmin)
        y = floor.ymin + u * (floor.ymax - floor.ymin)
        d = margin / 2
        cx, cy = [(x, floor.ymin - d), (floor.xmax + d, y), (x, floor.ymax + d),
                  (floor.xmin - d, y)][side]
        if is_pillar:
            return PillarParams(_r(cx), _r(cy), _r(rng.uniform(0.15, min(0.5, d - 0.1))))
        return FurnitureParams(_r(cx), _r(cy), _r(rng.uniform(0.5, 3.0)),
                               _r(rng.uniform(0.3, margin - 0.2)), 0.0 if side % 2 == 0 else 90.0)
    cx = rng.uniform(floor.xmin + 0.5, floor.xmax - 0.5)
    cy = rng.uniform(floor.ymin + 0.5, floor.ymax - 0.5)
    if is_pillar:
        return PillarParams(_r(cx), _r(cy), _r(rng.uniform(0.15, 0.5)))
    return FurnitureParams(_r(cx), _r(cy), _r(rng.uniform(0.4, 3.0)), _r(rng.uniform(0.3, 1.2)),
                           _r(rng.uniform(-90.0, 90.0), 1))


def _extent(item: PillarParams | FurnitureParams) -> float:
    if isinstance(item, PillarParams):
        return item.radius
    return 0.5 * math.hypot(item.width, item.depth)


def _fits(cand: PillarParams | FurnitureParams, sensors: tuple[SensorParams, ...],
          pillars: list[PillarParams], furniture: list[FurnitureParams], floor: FloorParams,
          clear: Clear | None) -> bool:
    """Clear of the scanners, of the other clutter and (replays) of everybody's path."""
    for s in sensors:
        xy = np.array([s.x, s.y])
        gap = (math.hypot(s.x - cand.x, s.y - cand.y) - cand.radius
               if isinstance(cand, PillarParams) else _rect_distance(cand, xy))
        if gap < SCANNER_CLEARANCE:
            return False
    others: list[PillarParams | FurnitureParams] = [*pillars, *furniture]
    for other in others:
        if math.hypot(other.x - cand.x, other.y - cand.y) < (
                _extent(other) + _extent(cand) + STATIC_GAP):
            return False
    centre = np.array([cand.x, cand.y])
    on_floor = bool(floor.contains(centre)) or _touches_floor(cand, floor)
    return not (on_floor and clear is not None and not clear(centre, _extent(cand) + 0.5))


def _touches_floor(item: PillarParams | FurnitureParams, floor: FloorParams) -> bool:
    nearest = np.clip([item.x, item.y], [floor.xmin, floor.ymin], [floor.xmax, floor.ymax])
    return math.hypot(nearest[0] - item.x, nearest[1] - item.y) < _extent(item)


def coverage(scene: Scene, spacing: float = 0.5) -> float:
    """Share of the free floor (a grid of ``spacing``) that some scanner sees: within its
    field of view and range limit, not behind a wall, pillar or piece of furniture."""
    f = scene.floor
    gx = np.arange(f.xmin + spacing / 2, f.xmax, spacing)
    gy = np.arange(f.ymin + spacing / 2, f.ymax, spacing)
    pts = np.stack(np.meshgrid(gx, gy), -1).reshape(-1, 2)
    pts = pts[scene.obstacle_free(pts, 0.0)]
    if pts.shape[0] == 0:
        return 0.0
    seen = np.zeros(pts.shape[0], bool)
    seg, circ = scene.segments(), scene.visible_circles()
    for sensor, sc in zip(scene.scanners, scene.scanner_list(), strict=True):
        origin = np.array([sc.pose.x, sc.pose.y])
        dirs = beam_directions(sc.pose.yaw, sc.angles)
        ts, _ = cast_segments(origin, dirs, seg)
        tc, _ = cast_circles(origin, dirs, circ[:, :2], circ[:, 2])   # own housing: t < 0
        static = np.minimum(ts, tc)
        rel = pts - origin
        dist = np.hypot(rel[:, 0], rel[:, 1])
        bearing = (np.arctan2(rel[:, 1], rel[:, 0]) - sc.pose.yaw + np.pi) % (2 * np.pi) - np.pi
        beam = np.round((bearing - sc.angle_min) / sc.angle_increment).astype(np.int64)
        inside = (beam >= 0) & (beam < sc.n_beams)
        reach = np.where(inside, static[np.clip(beam, 0, sc.n_beams - 1)], 0.0)
        seen |= inside & (dist < np.minimum(reach, sensor.range_max) - 0.05)
    return float(seen.mean())
