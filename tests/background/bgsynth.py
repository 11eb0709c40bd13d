"""Hand ray-cast synthetic scans for the background tests: a round room and discs."""

from __future__ import annotations

import numpy as np

from crowdscan.types import NS_PER_S, FloatArray, Scan, Scanner, ScannerPose


def make_scanner(name: str = "/scan", rate: float = 10.0, n_beams: int = 361,
                 pose: ScannerPose | None = None, range_max: float = 8.0) -> Scanner:
    """A 180° scanner at ``pose``."""
    return Scanner(name, name.strip("/"), -np.pi / 2, np.pi / (n_beams - 1), n_beams, 0.05,
                   range_max, pose or ScannerPose(), 1.0 / rate, 0.0, "simulation")


def cast(scanner: Scanner, room: float, discs: list[tuple[float, float, float]],
         rng: np.random.Generator, sigma: float = 0.01) -> tuple[FloatArray, np.ndarray]:
    """Ranges (n_beams,) of a round room of radius ``room`` centred on the scanner
    plus discs ``(x, y, radius)`` in the scanner frame; and the hit id per beam
    (-1 room, k = disc k, -2 none)."""
    a = scanner.angles
    d = np.stack((np.cos(a), np.sin(a)), axis=1)
    r = np.full(a.shape, room)
    hit = np.full(a.shape, -1)
    for k, (cx, cy, rad) in enumerate(discs):
        b = d @ np.array([cx, cy])
        c = cx * cx + cy * cy - rad * rad
        disc = b * b - c
        t = b - np.sqrt(np.maximum(disc, 0.0))
        ok = (disc > 0) & (t > 0) & (t < r)
        r = np.where(ok, t, r)
        hit = np.where(ok, k, hit)
    r = r + rng.normal(0.0, sigma, r.shape)
    out = np.where(r < scanner.range_max, r, np.inf)
    hit = np.where(np.isfinite(out), hit, -2)
    return out, hit


def scan_at(scanner: Scanner, k: int, ranges: FloatArray) -> Scan:
    """Scan number ``k`` at the scanner's nominal rate."""
    return Scan(scanner, round(k * scanner.scan_time * NS_PER_S), ranges, k)
