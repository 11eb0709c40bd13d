"""Ready-made scenes: the two set-ups of the papers, a corridor, and a scalable crowd.

- ``hall`` — [C]: a ≈30 × 30 m exhibition floor, 4 SICK LMS200-like scanners
  (361 beams over 180°, 30 Hz) at leg height around it, real people replayed
  from UCY ``students03`` scaled ×1.6 in space *and* time (walking speeds stay
  real) to fill the floor.
- ``lab`` — [R]: an 8 × 6 m room, 2 multilayer-like scanners (441 beams over
  110°, 0.25°, 12.5 Hz) in two opposite corners at body height; 6 people
  (mostly in groups of 2–3) who often walk and stand shoulder to shoulder and
  leave and come back through a door, keeping 2–6 in the room.
- ``corridor`` — a 20 × 3 m corridor, two Hokuyo UTM-30LX-like scanners
  (1081 beams over 270°, 40 Hz) on the side walls at leg height,
  bidirectional flow.
- ``crowd`` — ``people`` walkers (1–500) on a floor that grows with them
  (≈ 6 m² per person), ``scanners`` LMS200-like scanners around it.

Every preset's scanners have Gaussian range noise (1–2 cm), mm quantisation,
dropouts (0.1–0.2 %) and mixed pixels at 5 % of depth edges.
"""

from __future__ import annotations

import math

from crowdscan.errors import ConfigError
from crowdscan.simulation.scene import (
    FloorParams,
    FurnitureParams,
    PeopleParams,
    PillarParams,
    Scene,
    SensorParams,
    WallParams,
)

PRESETS = ("hall", "lab", "corridor", "crowd")
MIXED_PIXEL = 0.05
"""Probability of a mixed pixel per depth edge in every preset."""


def _phase(k: int, rate: float) -> float:
    # fixed, irregular phase offsets: unsynchronised but reproducible
    return ((0.137 + 0.381 * k) % 1.0) / rate


def ring_scanners(floor: FloorParams, n: int, *, margin: float, fov_deg: float, n_beams: int,
                  rate: float, range_max: float, noise_sigma: float, dropout: float,
                  mixed_pixel: float = MIXED_PIXEL) -> tuple[SensorParams, ...]:
    """``n`` scanners around the floor, ``margin`` outside its edge, facing its centre.

    Topics are ``/scan_0`` … (zero-padded beyond 10 scanners so that name
    order, which readers use, is scanner order).

    Scanner ``k`` sits in direction ``−90° + k·360°/n`` from the centre, so 4
    scanners are at the middles of the four edges.
    """
    cx, cy = (floor.xmin + floor.xmax) / 2, (floor.ymin + floor.ymax) / 2
    hx, hy = (floor.xmax - floor.xmin) / 2, (floor.ymax - floor.ymin) / 2
    out = []
    width = len(str(n - 1)) if n > 10 else 1
    for k in range(n):
        th = -math.pi / 2 + 2 * math.pi * k / n
        ux, uy = math.cos(th), math.sin(th)
        s = min(hx / abs(ux) if abs(ux) > 1e-12 else math.inf,
                hy / abs(uy) if abs(uy) > 1e-12 else math.inf)
        out.append(SensorParams(
            name=f"/scan_{k:0{width}d}", x=round(cx + ux * (s + margin), 6),
            y=round(cy + uy * (s + margin), 6),
            yaw_deg=round(math.degrees(th + math.pi), 6), fov_deg=fov_deg, n_beams=n_beams,
            rate=rate, phase=_phase(k, rate), range_max=range_max, noise_sigma=noise_sigma,
            dropout=dropout, mixed_pixel=mixed_pixel))
    return tuple(out)


def _check_count(name: str, value: int | None, lo: int, hi: int) -> None:
    if value is not None and not lo <= value <= hi:
        raise ConfigError(f"{name} = {value} must be in [{lo}, {hi}]")


def hall(people: int | None = None, scanners: int | None = None) -> Scene:
    """The [C] set-up (see module docstring); ``people`` keeps a random subset of the data."""
    _check_count("scanners", scanners, 1, 64)
    floor = FloorParams(-15.0, 15.0, -15.0, 15.0)
    wall = WallParams(((-17.0, -17.0), (17.0, -17.0), (17.0, 17.0), (-17.0, 17.0)), closed=True)
    pillars = tuple(PillarParams(x, y, 0.4) for x in (-16.2, 16.2) for y in (-9.0, 9.0))
    booths = (FurnitureParams(-9.0, 16.3, 3.0, 0.8), FurnitureParams(9.0, -16.3, 3.0, 0.8))
    sensors = ring_scanners(floor, scanners or 4, margin=0.5, fov_deg=180.0, n_beams=361,
                            rate=30.0, range_max=30.0, noise_sigma=0.01, dropout=0.001)
    return Scene("hall", "legs", floor, sensors, (wall,), pillars, booths, PeopleParams(
        source="replay", file="students03/obsmat.txt", count=people or 0, scale=1.6,
        offset=(0.0, 0.0), start=0.0, loop=True))


def lab(people: int | None = None, scanners: int | None = None) -> Scene:
    """The [R] set-up (see module docstring)."""
    _check_count("scanners", scanners, 1, 4)
    floor = FloorParams(0.0, 8.0, 0.0, 6.0)
    # the room's walls, with a 1 m door in the far wall through which people come and go
    wall = WallParams(((4.5, 6.0), (8.0, 6.0), (8.0, 0.0), (0.0, 0.0), (0.0, 6.0), (3.5, 6.0)))
    corners = [(0.15, 0.15, 45.0), (7.85, 5.85, -135.0), (7.85, 0.15, 135.0),
               (0.15, 5.85, -45.0)]
    sensors = tuple(SensorParams(
        name=f"/scan_{k}", x=x, y=y, yaw_deg=yaw, fov_deg=110.0, n_beams=441, rate=12.5,
        phase=_phase(k, 12.5), range_max=20.0, noise_sigma=0.02, dropout=0.002,
        mixed_pixel=MIXED_PIXEL)
        for k, (x, y, yaw) in enumerate(corners[: scanners or 2]))
    furniture = (FurnitureParams(6.4, 1.0, 1.6, 0.8), FurnitureParams(0.3, 4.0, 0.6, 1.8))
    return Scene("lab", "bodies", floor, sensors, (wall,), (), furniture, PeopleParams(
        source="crowd", count=6 if people is None else people, group_fraction=0.7,
        stand_probability=0.6, stand_min=3.0, stand_max=15.0, speed_mean=1.1, speed_sd=0.15,
        doors=((4.0, 6.0),), leave_probability=0.3, away_min=5.0, away_max=40.0,
        min_present=2))


def corridor(people: int | None = None, scanners: int | None = None) -> Scene:
    """A corridor with two-way flow (see module docstring)."""
    _check_count("scanners", scanners, 1, 8)
    floor = FloorParams(-10.0, 10.0, -1.5, 1.5)
    walls = (WallParams(((-11.0, -1.6), (11.0, -1.6))), WallParams(((-11.0, 1.6), (11.0, 1.6))))
    n = scanners or 2
    sensors = tuple(SensorParams(
        name=f"/scan_{k}", x=round(-5.0 + 10.0 * k / max(n - 1, 1), 6) if n > 1 else 0.0,
        y=-1.55 if k % 2 == 0 else 1.55, yaw_deg=90.0 if k % 2 == 0 else -90.0,
        fov_deg=270.0, n_beams=1081, rate=40.0, phase=_phase(k, 40.0), range_max=30.0,
        noise_sigma=0.01, dropout=0.002, mixed_pixel=MIXED_PIXEL) for k in range(n))
    return Scene("corridor", "legs", floor, sensors, walls, (), (), PeopleParams(
        source="crowd", count=12 if people is None else people, goals="ends",
        group_fraction=0.3, stand_probability=0.1))


def crowd(people: int | None = None, scanners: int | None = None) -> Scene:
    """A crowd of any size for scaling experiments (see module docstring)."""
    _check_count("people", people, 0, 5000)
    _check_count("scanners", scanners, 1, 64)
    n = 50 if people is None else people
    side = round(max(8.0, math.sqrt(6.0 * n)), 1)
    floor = FloorParams(-side / 2, side / 2, -side / 2, side / 2)
    sensors = ring_scanners(floor, scanners or 4, margin=0.5, fov_deg=180.0, n_beams=361,
                            rate=30.0, range_max=max(30.0, 1.5 * side + 2), noise_sigma=0.01,
                            dropout=0.001)
    return Scene("crowd", "legs", floor, sensors, (), (), (), PeopleParams(
        source="crowd", count=n, group_fraction=0.3, stand_probability=0.2))


def preset(name: str, people: int | None = None, scanners: int | None = None) -> Scene:
    """The scene of preset ``name`` (one of :data:`PRESETS`)."""
    makers = {"hall": hall, "lab": lab, "corridor": corridor, "crowd": crowd}
    if name not in makers:
        raise ConfigError(f"unknown preset {name!r} (known: {', '.join(PRESETS)})")
    if people is not None and people < 0:
        raise ConfigError(f"people = {people} must be >= 0")
    return makers[name](people, scanners)
