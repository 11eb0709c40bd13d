"""A randomised family of scenes, much wider than the presets (issue 17).

``random_scene(seed, mode)`` draws one scene: per ``(seed, mode, dense)``
always the same, and unrelated to the presets' random streams.  The seeds
below 1000 are for tuning, the seeds from 1000 on for reporting
(``benchmarks/bench_family.py``).  What each scene draws (uniformly in the
range unless said; ``FamilyDraw`` records it, ``Scene.description`` too):

Scanners
    1–6 (the *dense* sub-family: 4, one at each corner).  Each at a corner of
    the floor, on an edge (40 % / 40 %) or inside the floor (20 %; standing on
    a post in a social-force crowd, where nobody walks in a replay), facing
    into the floor (corners: towards its centre ± 5°; edges: across it
    ± 15°; inside: any way); at the edge 5–60 cm outside the floor (inside it,
    15–30 cm, in a room with doors).  With probability 0.7 all scanners are
    one model, otherwise each draws its own: 10–50 Hz, 180–1081 beams over
    180–270°, range limit 8–30 m, range noise σ 0.5–3 cm, dropouts (NaN)
    0–2 %, mixed pixels at 0–10 % of depth edges.  Phases are uniform in one
    period: the scanners are not synchronised.
Floor and clutter
    A rectangle centred on the origin.  Walls 0.4–3 m beyond its edge, each
    side present with probability 0.85 (a room with doors: walls on the
    edge, 1–2 door gaps of 1.2 m); 0–6 pillars (radius 0.15–0.5 m) and 0–5
    pieces of furniture (0.4–3 × 0.3–1.2 m, any yaw) on the floor or in the
    strip between floor and wall, ≥ 1 m from every scanner and 0.6 m from
    each other — in a replay, on the floor only where nobody walks.
People
    Density (mean people present per m² of floor) 0.05–0.4 (dense: 0.3–0.4);
    at most :data:`MAX_PEOPLE`.  Half the scenes replay ETH/UCY trajectories
    at their native scale (any of :data:`REPLAY_FILES`; above 0.15 /m² only
    the two student sets reach the density), rotated by 0–360°, from a start
    0–(length − 30 s) into the data, looped: the floor is the window of the
    data (aspect 1–1.6, side 5–30 m) whose density over the first
    :data:`SPAN` seconds comes nearest the drawn one, with at least one person
    on it at t = 0.  The others are social-force crowds on a floor of
    36–676 m² (aspect 1–2.5; 15 % corridors 2.5–6 m wide, 3–6 times as long,
    with two-way flow), speeds 1.0–1.5 ± 0.1–0.3 m/s,
    0–80 % in groups, stopping at goals with probability 0–0.7 for 1–5 up to
    3–25 s, 0–50 % of the groups standing at t = 0; 25 % of the crowds are
    rooms with doors through which people leave (0.1–0.4 per goal) and come
    back.  Everybody is on the floor from the first frame: there is no empty
    lead-in.
Legs mode (ankle height)
    Leg radii from [4–6.5, ≤ 8] cm; the stance foot lands anywhere from
    beside to a whole step ahead of the body (``GaitParams.pass_phase`` 0–1);
    step length 0.5–0.9 m at 1.34 m/s (through the walk ratio, ± 8 % per
    person); half stance width 5–12 cm; foot placement scatter 0.5–3 cm.
Bodies mode (waist height)
    Torso semi-axes 0.18–0.27 m (across) and 0.18 m–that (front-back) on
    average, ± 1 cm per person, clipped to ± 3 cm: every torso within
    0.15–0.30 m; arms as in the presets.
Coverage
    A layout where less than :data:`MIN_COVERAGE` of the free floor is
    within some scanner's view (field of view, range limit, no wall or
    clutter in between) is drawn again, so the drawn ranges are those of
    layouts that see their floor.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from crowdscan.errors import ConfigError, InputError
from crowdscan.io.trajectories import ROW_PERIOD, Trajectories, read_trajectories
from crowdscan.simulation.family_geometry import (
    Clear,
    Placed,
    clutter,
    coverage,
    doors_on_edges,
    draw_model,
    place_scanners,
    walls,
)
from crowdscan.simulation.gait import GaitParams
from crowdscan.simulation.replay import resolve_trajectory_file, transform
from crowdscan.simulation.scene import FloorParams, Mode, PeopleParams, Scene
from crowdscan.types import FloatArray

MODES: tuple[Mode, ...] = ("legs", "bodies")
REPLAY_FILES = ("students03/obsmat.txt", "students01/students001.txt", "zara01/obsmat.txt",
                "zara02/obsmat.txt", "hotel/obsmat.txt")
"""The ETH/UCY files a replay draws from (ETH's own ``eth/obsmat.txt`` does not
read: its frame numbers have no constant step)."""
DENSE_FILES = REPLAY_FILES[:2]
"""The student sets: the only ones with windows above ≈ 0.15 people per m²; a
drawn density above :data:`SPARSE_MAX` replays one of them."""
SPARSE_MAX = 0.15
SPAN = 30.0
"""Seconds over which a replay's density is measured (the scene does not depend on
the simulated duration)."""
MAX_PEOPLE = 90
MIN_COVERAGE = 0.9
WALK_SPEED = 1.34
"""Speed (m/s) at which the drawn step length holds (Weidmann's mean)."""
_STREAM = 17   # issue 17: the family's random stream, apart from any other use of a seed


@dataclass(frozen=True)
class FamilyDraw:
    """What one scene of the family drew (per scanner: tuples in scanner order)."""

    seed: int
    mode: str
    dense: bool
    source: str
    file: str
    floor: tuple[float, float]
    density_target: float
    density: float
    people: int
    coverage: float
    scanners: int
    placement: tuple[str, ...]
    rate_hz: tuple[float, ...]
    n_beams: tuple[int, ...]
    fov_deg: tuple[float, ...]
    range_max: tuple[float, ...]
    noise_sigma: tuple[float, ...]
    dropout: tuple[float, ...]
    walls: int
    doors: int
    pillars: int
    furniture: int
    group_fraction: float
    stand_at_start: float
    leg_radius: tuple[float, float]
    pass_phase: float
    step_length: float
    torso: tuple[float, float]
    attempts: int

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return {k: list(v) if isinstance(v, tuple) else v
                for k, v in dataclasses.asdict(self).items()}


@dataclass(frozen=True, eq=False)
class FamilyScene:
    """A drawn scene and what it drew."""

    scene: Scene
    drawn: FamilyDraw


@lru_cache(maxsize=8)
def _trajectories(name: str) -> Trajectories:
    return read_trajectories(resolve_trajectory_file(name))


@dataclass(frozen=True, eq=False)
class _Crowd:
    """The people of one draw: who, on what floor, and where nobody ever walks."""

    people: PeopleParams
    floor: FloorParams
    density: float
    clear: Clear | None
    corridor: bool = False


def _replay(rng: np.random.Generator, target: float, files: tuple[str, ...]) -> _Crowd:
    """A native-scale replay whose floor window has about ``target`` people per m²."""
    name = files[int(rng.integers(len(files)))]
    traj = _trajectories(name)
    rotation = round(rng.uniform(0.0, 360.0), 1)
    t, x, y = transform(traj, PeopleParams(source="replay", file=name, rotation_deg=rotation))
    aspect = rng.uniform(1.0, 1.6)
    sides = np.arange(5.0, 30.01, 0.5)
    half_w, half_h = sides * math.sqrt(aspect) / 2, sides / math.sqrt(aspect) / 2
    steps = round(SPAN / ROW_PERIOD)
    best: tuple[float, float, float, float, float, float] | None = None
    for _ in range(40):
        start = round(rng.uniform(0.0, max(float(t.max()) - SPAN, 0.0)), 1)
        cx = float(np.median(x)) + rng.uniform(-0.2, 0.2) * float(np.ptp(x))
        cy = float(np.median(y)) + rng.uniform(-0.2, 0.2) * float(np.ptp(y))
        span = (t >= start) & (t < start + SPAN)
        inside = ((np.abs(x[span] - cx)[None] <= half_w[:, None])
                  & (np.abs(y[span] - cy)[None] <= half_h[:, None]))
        density = inside.sum(axis=1) / steps / (4 * half_w * half_h)
        k = int(np.argmin(np.abs(density - target)))
        first = t[span] < start + ROW_PERIOD
        if not inside[k, first].any():
            continue
        if best is None or abs(density[k] - target) < abs(best[0] - target):
            best = (float(density[k]), start, cx, cy, float(half_w[k]), float(half_h[k]))
        if abs(density[k] - target) < 0.1 * target:
            break
    if best is None:
        raise InputError(f"{name}: no window of the data has anybody in it at its start")
    density, start, cx, cy, hw, hh = best
    people = PeopleParams(source="replay", file=name, count=0, rotation_deg=rotation,
                          offset=(round(-cx, 3), round(-cy, 3)), start=start, loop=True)
    floor = FloorParams(-round(hw, 2), round(hw, 2), -round(hh, 2), round(hh, 2))
    tree = cKDTree(np.column_stack((x - cx, y - cy)))

    def clear(xy: FloatArray, radius: float) -> bool:
        return bool(tree.query(np.asarray(xy, np.float64).reshape(2))[0] >= radius)

    return _Crowd(people, floor, density, clear)


def _social(rng: np.random.Generator, target: float) -> _Crowd:
    """A social-force crowd of ``target`` people per m² on a drawn floor."""
    corridor = rng.random() < 0.15
    if corridor:
        h = rng.uniform(2.5, 6.0)
        w = min(h * rng.uniform(3.0, 6.0), MAX_PEOPLE / target / h)
    else:
        aspect = rng.uniform(1.0, 2.5)
        area = min(rng.uniform(36.0, 676.0), MAX_PEOPLE / target)
        w = min(math.sqrt(area * aspect), 30.0)
        h = area / w
    floor = FloorParams(-round(w / 2, 2), round(w / 2, 2), -round(h / 2, 2), round(h / 2, 2))
    count = max(2, round(target * floor.area))
    stand_min = rng.uniform(1.0, 5.0)
    people = PeopleParams(
        source="crowd", count=count, goals="ends" if corridor else "random",
        group_fraction=round(rng.uniform(0.0, 0.8), 3),
        stand_probability=round(rng.uniform(0.0, 0.7), 3), stand_min=round(stand_min, 2),
        stand_max=round(stand_min + rng.uniform(2.0, 20.0), 2),
        speed_mean=round(rng.uniform(1.0, 1.5), 3), speed_sd=round(rng.uniform(0.1, 0.3), 3),
        stand_at_start=round(rng.uniform(0.0, 0.5), 3))
    return _Crowd(people, floor, count / floor.area, None, corridor)


def _with_doors(rng: np.random.Generator, crowd: _Crowd) -> tuple[_Crowd, tuple[
        tuple[float, float], ...]]:
    """A quarter of the (non-corridor) crowds: a room whose people leave and come back."""
    if crowd.clear is not None or crowd.corridor or rng.random() >= 0.25:
        return crowd, ()
    doors = doors_on_edges(rng, crowd.floor, int(rng.integers(1, 3)))
    away_min = rng.uniform(3.0, 10.0)
    people = dataclasses.replace(
        crowd.people, doors=doors, leave_probability=round(rng.uniform(0.1, 0.4), 3),
        away_min=round(away_min, 2), away_max=round(away_min + rng.uniform(5.0, 30.0), 2),
        min_present=max(1, crowd.people.count // 3))
    return dataclasses.replace(crowd, people=people), doors


def _shapes(rng: np.random.Generator, mode: Mode, people: PeopleParams
            ) -> tuple[PeopleParams, GaitParams, float]:
    """Legs, gait and torsos of the scene's people; also the step length drawn."""
    lo = rng.uniform(0.04, 0.065)
    a = rng.uniform(0.18, 0.27)
    people = dataclasses.replace(
        people, leg_radius_min=round(lo, 4), leg_radius_max=round(rng.uniform(lo, 0.08), 4),
        torso_a=round(a, 4), torso_b=round(rng.uniform(0.18, a), 4), torso_sd=0.01)
    step = rng.uniform(0.5, 0.9)
    ratio = step**2 / (60.0 * WALK_SPEED)        # L = sqrt(60 v W) (gait.py)
    half = rng.uniform(0.05, 0.09)
    gait = GaitParams(walk_ratio_mean=round(ratio, 6), walk_ratio_sd=round(0.08 * ratio, 7),
                      half_width_min=round(half, 4),
                      half_width_max=round(half + rng.uniform(0.0, 0.03), 4),
                      placement_sd=round(rng.uniform(0.005, 0.03), 4),
                      pass_phase=round(rng.uniform(0.0, 1.0), 3))
    return people, gait, step if mode == "legs" else math.nan


def _layout(rng: np.random.Generator, crowd: _Crowd, doors: tuple[tuple[float, float], ...],
            dense: bool) -> tuple[Placed, tuple[Any, ...], tuple[Any, ...], tuple[Any, ...], int]:
    """Scanners, walls and clutter of one attempt (walls, pillars, furniture, sides)."""
    n = 4 if dense else int(rng.integers(1, 7))
    one = rng.random() < 0.7
    models = [draw_model(rng)] * n if one else [draw_model(rng) for _ in range(n)]
    kinds = (["corner"] * 4 if dense else
             [str(rng.choice(["corner", "edge", "inside"], p=[0.4, 0.4, 0.2])) for _ in range(n)])
    sides: tuple[bool, ...]
    if doors:
        margin, sides = 0.0, (True, True, True, True)
        inset = (-0.3, -0.15)
    else:
        margin = rng.uniform(0.4, 3.0)
        sides = tuple(bool(v) for v in rng.random(4) < 0.85)
        inset = (0.05, min(0.6, margin - 0.15))
    placed = place_scanners(rng, crowd.floor, models, kinds, inset, crowd.clear)
    pillars, furniture = clutter(rng, crowd.floor, margin, placed.sensors, placed.posts,
                                 crowd.clear)
    wall = walls(crowd.floor, round(margin, 3), sides, doors)
    return placed, wall, pillars, furniture, sum(sides)


def random_scene(seed: int, mode: str = "legs", *, dense: bool = False) -> FamilyScene:
    """Draw scene ``seed`` of the family (module docstring) for ``mode``.

    Parameters
    ----------
    seed : int
        ``>= 0``; < 1000 for tuning, >= 1000 for reporting.
    mode : {"legs", "bodies"}
    dense : bool
        The dense sub-family: 4 corner scanners, 0.3–0.4 people per m².

    Returns
    -------
    FamilyScene

    Raises
    ------
    ConfigError
        A negative seed or an unknown mode.
    """
    if mode not in MODES:
        raise ConfigError(f"mode = {mode!r} must be 'legs' or 'bodies'")
    if not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"seed = {seed!r} must be an integer >= 0")
    the_mode: Mode = "legs" if mode == "legs" else "bodies"
    rng = np.random.default_rng([_STREAM, seed, MODES.index(the_mode), int(dense)])
    for attempt in range(1, 201):
        target = rng.uniform(0.3, 0.4) if dense else rng.uniform(0.05, 0.4)
        doors: tuple[tuple[float, float], ...] = ()
        if rng.random() < 0.5:
            files = DENSE_FILES if target > SPARSE_MAX else REPLAY_FILES
            crowd = _replay(rng, target, files)
        else:
            crowd, doors = _with_doors(rng, _social(rng, target))
        people, gait, step = _shapes(rng, the_mode, crowd.people)
        placed, wall, pillars, furniture, n_walls = _layout(rng, crowd, doors, dense)
        try:
            scene = Scene("random-dense" if dense else "random", the_mode, crowd.floor,
                          placed.sensors, wall, pillars, furniture, people, gait)
        except ConfigError:
            continue   # a crowd that does not fit beside this clutter: draw again
        seen = coverage(scene)
        if seen < MIN_COVERAGE:
            continue
        drawn = _record(seed, the_mode, dense, scene, placed, crowd, target, seen, n_walls,
                        len(doors), step, attempt)
        return FamilyScene(dataclasses.replace(scene, description=_describe(drawn)), drawn)
    raise ConfigError(f"seed {seed}: no layout seeing {MIN_COVERAGE:.0%} of its floor "
                      "in 200 draws")


def _record(seed: int, mode: Mode, dense: bool, scene: Scene, placed: Placed, crowd: _Crowd,
            target: float, seen: float, n_walls: int, n_doors: int, step: float,
            attempts: int) -> FamilyDraw:
    s, p = scene.scanners, scene.people
    legs = mode == "legs"
    return FamilyDraw(
        seed=seed, mode=mode, dense=dense, source=p.source, file=p.file,
        floor=(round(scene.floor.xmax - scene.floor.xmin, 2),
               round(scene.floor.ymax - scene.floor.ymin, 2)),
        density_target=round(target, 4), density=round(crowd.density, 4),
        people=round(crowd.density * scene.floor.area), coverage=round(seen, 4),
        scanners=len(s), placement=placed.kinds, rate_hz=tuple(x.rate for x in s),
        n_beams=tuple(x.n_beams for x in s), fov_deg=tuple(x.fov_deg for x in s),
        range_max=tuple(x.range_max for x in s), noise_sigma=tuple(x.noise_sigma for x in s),
        dropout=tuple(x.dropout for x in s), walls=n_walls, doors=n_doors,
        pillars=len(scene.pillars) - len(placed.posts), furniture=len(scene.furniture),
        group_fraction=p.group_fraction if p.source == "crowd" else math.nan,
        stand_at_start=p.stand_at_start,
        leg_radius=(p.leg_radius_min, p.leg_radius_max) if legs else (math.nan, math.nan),
        pass_phase=scene.gait.pass_phase if legs else math.nan,
        step_length=round(step, 3) if legs else math.nan,
        torso=(math.nan, math.nan) if legs else (p.torso_a, p.torso_b), attempts=attempts)


def _describe(d: FamilyDraw) -> str:
    """One line of what the scene drew, for ``scene.toml``."""
    where = ", ".join(f"{k} {d.placement.count(k)}" for k in ("corner", "edge", "inside")
                      if k in d.placement)
    people = (f"replay {d.file}" if d.source == "replay" else "social-force crowd")
    return (f"randomised family{' (dense)' if d.dense else ''}, seed {d.seed}, {d.mode}: "
            f"{people}, {d.people} people at {d.density:.3f} /m² (drawn {d.density_target:.3f})"
            f" on {d.floor[0]:g} × {d.floor[1]:g} m; {d.scanners} scanners ({where}), "
            f"coverage {d.coverage:.0%}")


def family_seeds(spec: str) -> list[int]:
    """Seeds of a ``"1000-1019"`` / ``"1,5,9"`` / ``"3"`` specification (ranges inclusive).

    Raises
    ------
    ConfigError
        Anything else, or a negative seed.
    """
    out: list[int] = []
    for part in spec.split(","):
        a, sep, b = part.strip().partition("-")
        try:
            lo = int(a)
            hi = int(b) if sep else lo
        except ValueError:
            raise ConfigError(f"seeds {spec!r}: {part.strip()!r} is not N or N-M") from None
        if lo < 0 or hi < lo:
            raise ConfigError(f"seeds {spec!r}: {part.strip()!r} must be 0 <= N <= M")
        out.extend(range(lo, hi + 1))
    return out

