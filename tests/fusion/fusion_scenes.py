"""Tiny exact ray caster for body-height test scenes (ellipse torsos, no scene)."""

from __future__ import annotations

import math

import numpy as np

from crowdscan.types import Scan, Scanner, ScannerPose

RES = math.radians(0.25)


def lab_scanners(n: int = 2) -> list[Scanner]:
    """Scanners in the corners of an 8 × 6 m room, ~110° FOV at 0.25°, looking inwards."""
    poses = [ScannerPose(0.15, 0.15, math.radians(45)), ScannerPose(7.85, 5.85, math.radians(-135)),
             ScannerPose(7.85, 0.15, math.radians(135)), ScannerPose(0.15, 5.85, math.radians(-45))]
    return [Scanner(f"/scan{k}", f"laser{k}", -math.radians(55), RES, 441, 0.05, 20.0, poses[k])
            for k in range(n)]


def cast(scanner: Scanner, centers: np.ndarray, axes: np.ndarray, yaws: np.ndarray,
         rng: np.random.Generator | None = None, sigma: float = 0.02) -> tuple[np.ndarray,
                                                                                np.ndarray]:
    """Ranges (n_beams,) (+inf where no person) and the person id per beam (-2 none)."""
    p = scanner.pose
    theta = p.yaw + scanner.angles
    d = np.stack((np.cos(theta), np.sin(theta)), axis=1)  # (B, 2)
    o = np.array([p.x, p.y])
    best = np.full(scanner.n_beams, np.inf)
    who = np.full(scanner.n_beams, -2)
    for k, (c, ax, yaw) in enumerate(zip(centers, axes, yaws, strict=True)):
        cy, sy = math.cos(yaw), math.sin(yaw)
        rot = np.array([[cy, sy], [-sy, cy]])
        oo = rot @ (o - c) / ax
        dd = (d @ rot.T) / ax
        A = (dd**2).sum(1)
        B = 2 * dd @ oo
        C = oo @ oo - 1
        disc = B * B - 4 * A * C
        t = np.where(disc >= 0, (-B - np.sqrt(np.maximum(disc, 0))) / (2 * A), np.inf)
        t = np.where(t > 0, t, np.inf)
        hit = t < best
        best = np.where(hit, t, best)
        who = np.where(hit, k, who)
    if rng is not None:
        best = best + rng.normal(0, sigma, best.shape)
    return best, who


def frame_scans(scanners: list[Scanner], centers, axes=None, yaws=None, seed: int = 0
                ) -> list[Scan]:
    centers = np.asarray(centers, dtype=float).reshape(-1, 2)
    n = centers.shape[0]
    axes = np.tile([0.22, 0.13], (n, 1)) if axes is None else np.asarray(axes, float)
    yaws = np.zeros(n) if yaws is None else np.asarray(yaws, float)
    rng = np.random.default_rng(seed)
    return [Scan(s, 0, cast(s, centers, axes, yaws, rng)[0], 0) for s in scanners]
