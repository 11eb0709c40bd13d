"""Registration on the simulated hall: initial poses off by up to 0.3 m and 5°.

The issue's goal is 2 cm / 0.2° per scanner.  The hall's adjacent scanners
share no static structure, so their link rests on leg centres: fitted as
circles to their returns and weighted by their (bearing-limited) covariance,
they give a worst scanner error of 0.38–1.28 cm and ≤ 0.037° over simulation
seeds 1–12 (docs/results.md).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from crowdscan.registration import pose_error, register_scans
from crowdscan.simulation import Simulation, simulate
from crowdscan.types import ScannerPose


@pytest.fixture(scope="module")
def hall() -> Simulation:
    return simulate("hall", duration=10.0, seed=3)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_hall_registration_within_2cm_and_0p2deg(hall: Simulation, seed: int) -> None:
    rng = np.random.default_rng(seed)
    initial = [hall.scanners[0]]
    for sc in hall.scanners[1:]:
        ang, d = rng.uniform(0, 2 * np.pi), rng.uniform(0.2, 0.3)
        yaw = math.radians(rng.uniform(3.0, 5.0) * rng.choice([-1, 1]))
        initial.append(sc.with_pose(ScannerPose(sc.pose.x + d * math.cos(ang),
                                                sc.pose.y + d * math.sin(ang),
                                                sc.pose.yaw + yaw), "toml"))
    result = register_scans(initial, hall.scans)
    for est, true in zip(result.scanners, hall.scanners, strict=True):
        exy, eyaw = pose_error(est.pose, true.pose)
        assert exy <= 0.02 and eyaw <= math.radians(0.2), (est.name, exy, math.degrees(eyaw))
    # adjacent scanners share no wall in the hall: their pairs hold by the legs
    assert any(p.accepted and p.matched < 30 and p.blobs >= 6 for p in result.pairs)
    # every pair is registered: the opposite scanners share the walls, and a pair whose
    # initial guess is outside its basin is caught by the second pass
    assert len(result.pairs) == 6 and all(p.accepted for p in result.pairs), [
        p.reason for p in result.pairs]
