"""Helpers for the I/O tests (a uniquely named module; tests/ has no packages)."""

from __future__ import annotations

import numpy as np

from crowdscan.types import Scan, Scanner, ScannerPose


def f32(x: float) -> float:
    """The nearest float32 value, as a float (LaserScan stores float32)."""
    return float(np.float32(x))


def make_scanner(name: str = "/scan_0", frame_id: str = "laser_0", n: int = 181,
                 pose: ScannerPose | None = None, increment: float = np.pi / 180,
                 angle_min: float = -np.pi / 2, scan_time: float = 0.05) -> Scanner:
    return Scanner(name, frame_id, f32(angle_min), f32(increment), n, f32(0.05), f32(20.0),
                   pose or ScannerPose(), scan_time=f32(scan_time), time_increment=f32(1e-4))


def make_scans(scanner: Scanner, count: int, *, start_ns: int = 1_700_000_000_000_000_000,
               period_ns: int = 50_000_000, offset_ns: int = 0, seed: int = 0) -> list[Scan]:
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        r = rng.uniform(0.1, 19.0, scanner.n_beams).astype(np.float32).astype(np.float64)
        r[rng.random(scanner.n_beams) < 0.1] = np.inf
        r[rng.random(scanner.n_beams) < 0.05] = np.nan
        out.append(Scan(scanner, start_ns + offset_ns + i * period_ns, r, i))
    return out
