"""The simulated world: a floor, static geometry, laser scanners and who walks there.

A scene is described by a TOML file (see ``docs/formats.md``, "Scene TOML") or
built by a preset.  Every table maps onto a frozen ``…Params`` dataclass, so
unknown keys and impossible values are :class:`~crowdscan.errors.ConfigError`
naming the key and value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any, Literal

import numpy as np

from crowdscan.errors import ConfigError
from crowdscan.params import check, params_from_dict, params_to_dict
from crowdscan.simulation.gait import GaitParams
from crowdscan.tomlio import load_toml
from crowdscan.types import FloatArray, Scanner, ScannerPose

Mode = Literal["legs", "bodies"]


@dataclass(frozen=True)
class FloorParams:
    """The walkable floor, an axis-aligned rectangle (metres).

    A person is *present* while their centre is inside it.
    """

    xmin: float = -15.0
    xmax: float = 15.0
    ymin: float = -15.0
    ymax: float = 15.0

    def __post_init__(self) -> None:
        check(self.xmin < self.xmax, f"floor: xmin = {self.xmin} must be < xmax = {self.xmax}")
        check(self.ymin < self.ymax, f"floor: ymin = {self.ymin} must be < ymax = {self.ymax}")

    @property
    def area(self) -> float:
        """Floor area, m²."""
        return (self.xmax - self.xmin) * (self.ymax - self.ymin)

    def contains(self, xy: FloatArray) -> np.ndarray:
        """(…,) True where the points ``xy`` (…, 2) are on the floor."""
        p = np.asarray(xy)
        return ((p[..., 0] >= self.xmin) & (p[..., 0] <= self.xmax)
                & (p[..., 1] >= self.ymin) & (p[..., 1] <= self.ymax))


@dataclass(frozen=True)
class WallParams:
    """A polyline wall: ``points`` are its vertices; ``closed`` joins the last to the first."""

    points: tuple[tuple[float, float], ...] = ()
    closed: bool = False

    def __post_init__(self) -> None:
        check(len(self.points) >= 2, f"wall: needs >= 2 points, got {len(self.points)}")
        for p in self.points:
            check(len(p) == 2 and all(math.isfinite(v) for v in p),
                  f"wall: point {list(p)} must be two finite numbers")
        object.__setattr__(self, "points", tuple(tuple(float(v) for v in p) for p in self.points))

    def segments(self) -> FloatArray:
        """(K, 4) the wall's segments ``x0, y0, x1, y1``."""
        p = np.array(self.points, dtype=np.float64)
        if self.closed:
            p = np.vstack((p, p[:1]))
        return np.hstack((p[:-1], p[1:]))


@dataclass(frozen=True)
class PillarParams:
    """A round pillar at ``(x, y)`` of ``radius`` metres."""

    x: float = 0.0
    y: float = 0.0
    radius: float = 0.3

    def __post_init__(self) -> None:
        check(self.radius > 0.0, f"pillar: radius = {self.radius} must be > 0")


@dataclass(frozen=True)
class FurnitureParams:
    """A rectangle of furniture centred at ``(x, y)``, ``width × depth``, rotated by ``yaw_deg``."""

    x: float = 0.0
    y: float = 0.0
    width: float = 1.0
    depth: float = 0.6
    yaw_deg: float = 0.0

    def __post_init__(self) -> None:
        check(self.width > 0.0, f"furniture: width = {self.width} must be > 0")
        check(self.depth > 0.0, f"furniture: depth = {self.depth} must be > 0")

    def corners(self) -> FloatArray:
        """(4, 2) corners, counter-clockwise."""
        c, s = math.cos(math.radians(self.yaw_deg)), math.sin(math.radians(self.yaw_deg))
        hw, hd = self.width / 2, self.depth / 2
        local = np.array([[-hw, -hd], [hw, -hd], [hw, hd], [-hw, hd]])
        out: FloatArray = local @ np.array([[c, s], [-s, c]]) + np.array([self.x, self.y])
        return out

    def segments(self) -> FloatArray:
        """(4, 4) the rectangle's edges."""
        p = self.corners()
        return np.hstack((p, np.roll(p, -1, axis=0)))

    def contains(self, x: float, y: float) -> bool:
        """True when ``(x, y)`` is inside the rectangle."""
        c, s = math.cos(math.radians(self.yaw_deg)), math.sin(math.radians(self.yaw_deg))
        dx, dy = x - self.x, y - self.y
        u, v = c * dx + s * dy, -s * dx + c * dy
        return abs(u) <= self.width / 2 and abs(v) <= self.depth / 2


@dataclass(frozen=True)
class SensorParams:
    """One simulated 2-D laser scanner.

    Parameters
    ----------
    name : str
        Topic of its LaserScan messages (``/scan_0`` …); the frame id is the
        name without the leading slash.
    x, y, yaw_deg : float
        Pose in the world (yaw in degrees, CCW from +x).
    fov_deg : float
        Field of view, centred on the scanner's +x; beams span ``±fov/2``.
    n_beams : int
        Beams per sweep (first at ``-fov/2``, last at ``+fov/2``).
    rate : float
        Sweeps per second.
    phase : float
        Stamp of the first sweep in seconds (scanners are not synchronised).
    range_min, range_max : float
        Valid range interval; returns beyond ``range_max`` are +Inf.
    noise_sigma : float
        Gaussian range noise σ, metres (SICK LMS200 ≈ 1 cm).
    quantum : float
        Range resolution; ranges are rounded to it (1 mm) then stored as float32.
    dropout : float
        Probability that a beam returns nothing valid (NaN).
    mixed_pixel : float
        Probability of a mixed pixel at each depth edge (0 = none).
    mixed_jump : float
        Range difference between neighbouring beams that makes a depth edge, m.
    housing_radius : float
        Radius of the scanner's body, which the other scanners see (0 = invisible).
    """

    name: str = "/scan_0"
    x: float = 0.0
    y: float = 0.0
    yaw_deg: float = 0.0
    fov_deg: float = 180.0
    n_beams: int = 361
    rate: float = 30.0
    phase: float = 0.0
    range_min: float = 0.05
    range_max: float = 30.0
    noise_sigma: float = 0.01
    quantum: float = 0.001
    dropout: float = 0.001
    mixed_pixel: float = 0.0
    mixed_jump: float = 0.3
    housing_radius: float = 0.08

    def __post_init__(self) -> None:
        check(self.name.startswith("/") and len(self.name) > 1,
              f"scanner: name = {self.name!r} must be a topic like '/scan_0'")
        check(0.0 < self.fov_deg <= 360.0, f"scanner {self.name}: fov_deg = {self.fov_deg} "
              "must be in (0, 360]")
        check(self.n_beams >= 2, f"scanner {self.name}: n_beams = {self.n_beams} must be >= 2")
        check(self.rate > 0.0, f"scanner {self.name}: rate = {self.rate} must be > 0")
        check(0.0 <= self.phase < 1.0 / self.rate,
              f"scanner {self.name}: phase = {self.phase} must be in [0, 1/rate)")
        check(0.0 <= self.range_min < self.range_max,
              f"scanner {self.name}: range_min = {self.range_min}, range_max = {self.range_max} "
              "must satisfy 0 <= min < max")
        check(self.noise_sigma >= 0.0,
              f"scanner {self.name}: noise_sigma = {self.noise_sigma} must be >= 0")
        check(self.quantum >= 0.0, f"scanner {self.name}: quantum = {self.quantum} must be >= 0")
        check(0.0 <= self.dropout < 1.0,
              f"scanner {self.name}: dropout = {self.dropout} must be in [0, 1)")
        check(0.0 <= self.mixed_pixel <= 1.0,
              f"scanner {self.name}: mixed_pixel = {self.mixed_pixel} must be in [0, 1]")
        check(self.mixed_jump > 0.0,
              f"scanner {self.name}: mixed_jump = {self.mixed_jump} must be > 0")
        check(0.0 <= self.housing_radius <= 0.5,
              f"scanner {self.name}: housing_radius = {self.housing_radius} must be in [0, 0.5]")

    @property
    def period(self) -> float:
        """Seconds between sweeps."""
        return 1.0 / self.rate

    def scanner(self) -> Scanner:
        """The :class:`crowdscan.types.Scanner` at its true pose."""
        fov = math.radians(self.fov_deg)
        inc = fov / (self.n_beams - 1)
        # time between beams as a rotating-mirror scanner reports it: the
        # sweep covers 360° per period, the beams only ``fov`` of it
        time_inc = self.period * (fov / (2 * math.pi)) / (self.n_beams - 1)
        return Scanner(self.name, self.name.lstrip("/"), -fov / 2, inc, self.n_beams,
                       self.range_min, self.range_max,
                       ScannerPose(self.x, self.y, math.radians(self.yaw_deg)),
                       self.period, time_inc, "simulation")


@dataclass(frozen=True)
class PeopleParams:
    """Who walks on the floor and how they look to the scanners.

    Parameters
    ----------
    source : {"crowd", "replay"}
        ``crowd``: the social-force model (:mod:`.walkers`); ``replay``: real
        ETH/UCY trajectories (:mod:`.replay`).
    count : int
        Crowd size (crowd source).
    goals : {"random", "ends"}
        Crowd goals: random points on the floor, or alternately the two ends
        of the floor along x (corridor flow in both directions).
    group_fraction : float
        Share of the crowd walking in groups of 2–3, side by side.
    stand_probability : float
        Probability that a person (or group) stands still on reaching a goal.
    stand_min, stand_max : float
        Range of standing durations, seconds.
    speed_mean, speed_sd : float
        Desired walking speed (Weidmann 1993: 1.34 ± 0.26 m/s).
    file : str
        Trajectory file (replay source); relative paths are looked up from the
        working directory and from the project's ``../shared/data``.
    scale : float
        Replay: scale of positions into the scene.
    time_scale : float
        Replay: stretch of time (0 → same as ``scale``, so walking speeds stay real).
    rotation_deg : float
        Replay: rotation about the data's centre before scaling.
    offset : tuple of float
        Replay: where the data's centre lands on the floor (after rotation, scale).
    start : float
        Replay: seconds into the data where the simulation starts.
    leg_radius_min, leg_radius_max : float
        Legs mode: per-person leg cross-section radius range, metres.
    torso_a, torso_b, torso_sd : float
        Bodies mode: mean shoulder (across) and chest (front-back) semi-axes and
        their per-person standard deviation, metres.
    arms : bool
        Bodies mode: also cast the two forearms/hands beside the torso.
    arm_radius, arm_swing : float
        Their cross-section radius (m) and fore-aft swing per unit speed (s).
    doors : tuple of (x, y)
        Crowd: points on the floor's edge (gaps in the walls) where people
        leave and come back.
    leave_probability : float
        Crowd: probability that a person (group) leaves through a door on
        reaching a goal; they stay away ``away_min``–``away_max`` seconds.
    min_present : int
        Crowd with doors: nobody leaves if fewer would stay in the room.
    loop : bool
        Replay: repeat the data (new ids) when the simulation outlasts it.
    stand_at_start : float
        Crowd: probability that a group is standing when the simulation
        starts, for ``stand_min``–``stand_max`` seconds (default 0: everybody
        walks off at t = 0).
    """

    source: Literal["crowd", "replay"] = "crowd"
    count: int = 10
    goals: Literal["random", "ends"] = "random"
    group_fraction: float = 0.3
    stand_probability: float = 0.3
    stand_min: float = 2.0
    stand_max: float = 12.0
    speed_mean: float = 1.34
    speed_sd: float = 0.26
    file: str = ""
    scale: float = 1.0
    time_scale: float = 0.0
    rotation_deg: float = 0.0
    offset: tuple[float, float] = (0.0, 0.0)
    start: float = 0.0
    leg_radius_min: float = 0.04
    leg_radius_max: float = 0.07
    torso_a: float = 0.22
    torso_b: float = 0.13
    torso_sd: float = 0.015
    arms: bool = True
    arm_radius: float = 0.045
    arm_swing: float = 0.17
    doors: tuple[tuple[float, float], ...] = ()
    leave_probability: float = 0.0
    away_min: float = 5.0
    away_max: float = 30.0
    min_present: int = 0
    loop: bool = False
    stand_at_start: float = 0.0

    def __post_init__(self) -> None:
        check(self.count >= 0, f"people: count = {self.count} must be >= 0")
        check(0.0 <= self.group_fraction <= 1.0,
              f"people: group_fraction = {self.group_fraction} must be in [0, 1]")
        check(0.0 <= self.stand_probability <= 1.0,
              f"people: stand_probability = {self.stand_probability} must be in [0, 1]")
        check(0.0 <= self.stand_min <= self.stand_max,
              f"people: stand_min = {self.stand_min}, stand_max = {self.stand_max} "
              "must satisfy 0 <= min <= max")
        check(0.1 <= self.speed_mean <= 3.0,
              f"people: speed_mean = {self.speed_mean} must be in [0.1, 3]")
        check(self.speed_sd >= 0.0, f"people: speed_sd = {self.speed_sd} must be >= 0")
        check(self.scale > 0.0, f"people: scale = {self.scale} must be > 0")
        check(self.time_scale >= 0.0, f"people: time_scale = {self.time_scale} must be >= 0")
        check(self.start >= 0.0, f"people: start = {self.start} must be >= 0")
        check(0.0 < self.leg_radius_min <= self.leg_radius_max <= 0.2,
              f"people: leg radius range [{self.leg_radius_min}, {self.leg_radius_max}] "
              "must satisfy 0 < min <= max <= 0.2")
        check(0.0 < self.torso_b <= self.torso_a <= 0.5,
              f"people: torso_a = {self.torso_a}, torso_b = {self.torso_b} "
              "must satisfy 0 < b <= a <= 0.5")
        check(0.0 <= self.torso_sd < self.torso_b / 2,
              f"people: torso_sd = {self.torso_sd} must be in [0, torso_b/2)")
        check(0.0 < self.arm_radius <= 0.1,
              f"people: arm_radius = {self.arm_radius} must be in (0, 0.1]")
        check(0.0 <= self.arm_swing <= 0.5,
              f"people: arm_swing = {self.arm_swing} must be in [0, 0.5]")
        check(0.0 <= self.leave_probability <= 1.0,
              f"people: leave_probability = {self.leave_probability} must be in [0, 1]")
        check(self.leave_probability == 0.0 or bool(self.doors),
              f"people: leave_probability = {self.leave_probability} needs doors = [[x, y], …]")
        check(self.min_present >= 0, f"people: min_present = {self.min_present} must be >= 0")
        check(0.0 <= self.away_min <= self.away_max,
              f"people: away_min = {self.away_min}, away_max = {self.away_max} "
              "must satisfy 0 <= min <= max")
        for d in self.doors:
            check(len(d) == 2 and all(math.isfinite(v) for v in d),
                  f"people: door {list(d)} must be two finite numbers")
        object.__setattr__(self, "doors", tuple(tuple(float(v) for v in d) for d in self.doors))
        check(0.0 <= self.stand_at_start <= 1.0,
              f"people: stand_at_start = {self.stand_at_start} must be in [0, 1]")
        check(self.source != "replay" or bool(self.file),
              "people: source = 'replay' needs file = '<trajectory file>'")

    @property
    def effective_time_scale(self) -> float:
        """The replay's time stretch (``scale`` unless set)."""
        return self.time_scale if self.time_scale > 0 else self.scale


MAX_DENSITY = 2.0
"""People per m² of free floor beyond which a crowd 'does not fit' (Weidmann's
jam density is ≈ 5.4 /m²; above ≈ 2 /m² free walking stops)."""


ADDED_KEYS: dict[str, tuple[str, ...]] = {"people": ("stand_at_start",)}
"""Keys added after the presets' scene files were fixed: written only when not
at their default, so that every preset's ``scene.toml`` stays as it was."""


@dataclass(frozen=True, eq=False)
class Scene:
    """Everything static about a simulation, plus who walks in it.

    ``gait`` is the walking model of legs (and arm swing); ``description`` is
    free text (the randomised family writes what it drew), not used.
    """

    name: str
    mode: Mode
    floor: FloorParams
    scanners: tuple[SensorParams, ...]
    walls: tuple[WallParams, ...] = ()
    pillars: tuple[PillarParams, ...] = ()
    furniture: tuple[FurnitureParams, ...] = ()
    people: PeopleParams = field(default_factory=PeopleParams)
    gait: GaitParams = field(default_factory=GaitParams)
    description: str = ""

    def __post_init__(self) -> None:
        check(self.mode in ("legs", "bodies"), f"mode = {self.mode!r} must be 'legs' or 'bodies'")
        check(len(self.scanners) >= 1, "scene: needs at least one [[scanners]]")
        names = [s.name for s in self.scanners]
        check(len(set(names)) == len(names), f"scene: duplicate scanner names {names}")
        seg = self.segments()
        for s in self.scanners:
            if seg.shape[0]:
                d = _point_segment_distance(np.array([s.x, s.y]), seg)
                k = int(np.argmin(d))
                check(d[k] > 0.02, f"scanner {s.name} at ({s.x}, {s.y}) is inside a wall "
                      f"(segment {seg[k].round(3).tolist()}, {d[k]:.3f} m away)")
            for p in self.pillars:
                check(math.hypot(s.x - p.x, s.y - p.y) > p.radius,
                      f"scanner {s.name} at ({s.x}, {s.y}) is inside the pillar at "
                      f"({p.x}, {p.y}) of radius {p.radius}")
            for f in self.furniture:
                check(not f.contains(s.x, s.y),
                      f"scanner {s.name} at ({s.x}, {s.y}) is inside furniture at ({f.x}, {f.y})")
        if self.people.source == "crowd":
            capacity = int(self.free_area() * MAX_DENSITY)
            check(self.people.count <= capacity,
                  f"people: count = {self.people.count} does not fit on the floor "
                  f"({self.free_area():.1f} m² free, at most {capacity} at "
                  f"{MAX_DENSITY:g} /m²)")

    def segments(self) -> FloatArray:
        """(K, 4) all static segments: walls, then furniture edges."""
        parts = [w.segments() for w in self.walls] + [f.segments() for f in self.furniture]
        return np.vstack(parts) if parts else np.zeros((0, 4))

    def circles(self) -> FloatArray:
        """(P, 3) pillars ``x, y, radius``."""
        if not self.pillars:
            return np.zeros((0, 3))
        return np.array([[p.x, p.y, p.radius] for p in self.pillars])

    def visible_circles(self) -> FloatArray:
        """(P + S, 3) what beams hit besides segments: pillars, then the scanners' housings.

        A scanner never sees its own housing: its beams start inside it.
        """
        housings = [[s.x, s.y, s.housing_radius] for s in self.scanners if s.housing_radius > 0]
        return np.vstack((self.circles(), np.array(housings).reshape(-1, 3)))

    def free_area(self) -> float:
        """Floor area not covered by pillars or furniture (overlaps ignored), m²."""
        taken = sum(math.pi * p.radius**2 for p in self.pillars if self.floor.contains(
            np.array([p.x, p.y])))
        taken += sum(f.width * f.depth for f in self.furniture
                     if self.floor.contains(np.array([f.x, f.y])))
        return max(self.floor.area - taken, 0.0)

    def obstacle_free(self, xy: FloatArray, margin: float) -> np.ndarray:
        """(N,) True where points (N, 2) are at least ``margin`` from every static shape."""
        p = np.asarray(xy, np.float64).reshape(-1, 2)
        ok = np.ones(p.shape[0], bool)
        seg = self.segments()
        if seg.shape[0]:
            d = _point_segment_distance_many(p, seg)
            ok &= d.min(axis=1) > margin
        for pil in self.pillars:
            ok &= np.hypot(p[:, 0] - pil.x, p[:, 1] - pil.y) > pil.radius + margin
        for f in self.furniture:
            ok &= ~np.array([f.contains(float(a), float(b)) for a, b in p], bool)
        return ok

    def scanner_list(self) -> tuple[Scanner, ...]:
        """The :class:`crowdscan.types.Scanner` of every sensor, in order."""
        return tuple(s.scanner() for s in self.scanners)

    def to_dict(self) -> dict[str, Any]:
        """The scene as a TOML-writable dict (what :func:`load_scene` reads)."""
        out: dict[str, Any] = {"name": self.name, "mode": self.mode}
        if self.description:
            out["description"] = self.description
        out["floor"] = params_to_dict(self.floor)
        out["scanners"] = [params_to_dict(s) for s in self.scanners]
        if self.walls:
            out["walls"] = [{"points": [list(p) for p in w.points], "closed": w.closed}
                            for w in self.walls]
        if self.pillars:
            out["pillars"] = [params_to_dict(p) for p in self.pillars]
        if self.furniture:
            out["furniture"] = [params_to_dict(f) for f in self.furniture]
        people = params_to_dict(self.people)
        for key in ADDED_KEYS["people"]:
            if getattr(self.people, key) == getattr(PeopleParams, key):
                del people[key]
        out["people"] = people
        if self.gait != GaitParams():
            out["gait"] = params_to_dict(self.gait)
        return out


def _point_segment_distance(p: FloatArray, seg: FloatArray) -> FloatArray:
    out: FloatArray = _point_segment_distance_many(p.reshape(1, 2), seg)[0]
    return out


def _point_segment_distance_many(p: FloatArray, seg: FloatArray) -> FloatArray:
    """(N, K) distance from each point (N, 2) to each segment (K, 4)."""
    a, b = seg[:, :2], seg[:, 2:]
    ab = b - a
    L2 = np.maximum((ab * ab).sum(axis=1), 1e-18)
    ap = p[:, None, :] - a[None, :, :]
    u = np.clip((ap * ab).sum(axis=2) / L2, 0.0, 1.0)
    closest = a[None] + u[..., None] * ab[None]
    out: FloatArray = np.hypot(p[:, None, 0] - closest[..., 0], p[:, None, 1] - closest[..., 1])
    return out


_TOP_KEYS = ("name", "description", "mode", "floor", "scanners", "walls", "pillars",
             "furniture", "people", "gait")


def scene_from_dict(data: dict[str, Any], source: str = "scene") -> Scene:
    """Build a :class:`Scene` from a parsed scene TOML.

    Raises
    ------
    ConfigError
        Unknown key (at any level), wrong type, impossible geometry, or more
        people than fit — prefixed with ``source``.
    """
    try:
        for key in data:
            if key not in _TOP_KEYS:
                raise ConfigError(f"unknown key {key!r} (known: {', '.join(_TOP_KEYS)})")
        def tables(key: str) -> list[dict[str, Any]]:
            value = data.get(key, [])
            if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
                raise ConfigError(f"{key} must be an array of tables [[{key}]]")
            return value
        description = data.get("description", "")
        if not isinstance(description, str):
            raise ConfigError(f"description = {description!r} must be a string")
        mode = data.get("mode", "legs")
        if mode not in ("legs", "bodies"):
            raise ConfigError(f"mode = {mode!r} must be 'legs' or 'bodies'")
        return Scene(
            name=str(data.get("name", "custom")),
            mode=mode,
            floor=params_from_dict(FloorParams, data.get("floor", {}), "floor"),
            scanners=tuple(params_from_dict(SensorParams, t, "scanners")
                           for t in tables("scanners")),
            walls=tuple(params_from_dict(WallParams, t, "walls") for t in tables("walls")),
            pillars=tuple(params_from_dict(PillarParams, t, "pillars")
                          for t in tables("pillars")),
            furniture=tuple(params_from_dict(FurnitureParams, t, "furniture")
                            for t in tables("furniture")),
            people=params_from_dict(PeopleParams, data.get("people", {}), "people"),
            gait=params_from_dict(GaitParams, data.get("gait", {}), "gait"),
            description=description,
        )
    except ConfigError as err:
        raise ConfigError(f"{source}: {err}") from err


def load_scene(path: str | PathLike[str]) -> Scene:
    """Read a scene TOML file (format in ``docs/formats.md``)."""
    return scene_from_dict(load_toml(path), str(Path(path)))
