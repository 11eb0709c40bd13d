"""A hand ray-cast rectangular hall with boxes, seen by several scanners."""

from __future__ import annotations

import math

import numpy as np

from crowdscan.types import FloatArray, Scan, Scanner, ScannerPose


def box(cx: float, cy: float, hw: float, hh: float) -> list[tuple[float, float, float, float]]:
    """The 4 segments of an axis-aligned box."""
    c = [(cx - hw, cy - hh), (cx + hw, cy - hh), (cx + hw, cy + hh), (cx - hw, cy + hh)]
    return [(*c[k], *c[(k + 1) % 4]) for k in range(4)]


def hall(w: float = 20.0, h: float = 15.0) -> FloatArray:
    """(S, 4) segments: walls, a few boxes and an L-shaped partition."""
    segs = box(w / 2, h / 2, w / 2, h / 2)
    segs += box(5.0, 4.0, 0.4, 0.4) + box(14.0, 10.0, 0.6, 0.3) + box(8.0, 11.0, 0.3, 0.3)
    segs += [(12.0, 2.0, 12.0, 5.0), (12.0, 5.0, 15.0, 5.0)]
    return np.array(segs, dtype=np.float64)


def scanners_in_corners(w: float = 20.0, h: float = 15.0) -> list[Scanner]:
    """Four 270°-ish scanners near the corners, looking at the centre."""
    out = []
    spots = [(0.5, 0.5), (w - 0.5, 0.5), (w - 0.5, h - 0.5), (0.5, h - 0.5)]
    for k, (x, y) in enumerate(spots):
        yaw = math.atan2(h / 2 - y, w / 2 - x)
        n = 361
        fov = math.radians(180)
        out.append(Scanner(f"/scan_{k}", f"scan_{k}", -fov / 2, fov / (n - 1), n, 0.05, 30.0,
                           ScannerPose(x, y, yaw), 1 / 30, 0.0, "simulation"))
    return out


def cast(scanner: Scanner, segs: FloatArray, rng: np.random.Generator,
         sigma: float = 0.01) -> FloatArray:
    """(n_beams,) ranges from ``scanner`` against segments, Gaussian noise ``sigma``."""
    pose = scanner.pose
    a = scanner.angles + pose.yaw
    d = np.stack((np.cos(a), np.sin(a)), axis=1)                    # (B, 2)
    o = np.array([pose.x, pose.y])
    p1, p2 = segs[:, :2], segs[:, 2:]
    e = p2 - p1                                                      # (S, 2)
    # solve o + t d = p1 + u e
    den = d[:, None, 0] * (-e[None, :, 1]) - d[:, None, 1] * (-e[None, :, 0])
    rel = p1[None, :, :] - o[None, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (rel[..., 0] * (-e[None, :, 1]) - rel[..., 1] * (-e[None, :, 0])) / den
        u = (d[:, None, 0] * rel[..., 1] - d[:, None, 1] * rel[..., 0]) / den
    ok = (np.abs(den) > 1e-12) & (t > 1e-6) & (u >= 0) & (u <= 1)
    t = np.where(ok, t, np.inf).min(axis=1)
    r = t + rng.normal(0.0, sigma, t.shape)
    return np.where(r < scanner.range_max, r, np.inf)


def scans(scanner: Scanner, segs: FloatArray, n: int, rng: np.random.Generator) -> list[Scan]:
    """``n`` noisy scans of the hall."""
    return [Scan(scanner, round(k * scanner.scan_time * 1e9), cast(scanner, segs, rng), k)
            for k in range(n)]
