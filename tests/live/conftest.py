"""Simulated recordings for the live tests (small: a few seconds of ``lab``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from crowdscan.io.bagwrite import write_recording
from crowdscan.simulation import simulate

DURATION = 4.0


@pytest.fixture(scope="package")
def sim():
    """4 s of the ``hall`` preset (4 scanners at 30 Hz), in memory."""
    return simulate("hall", duration=DURATION, seed=5)


@pytest.fixture(scope="package")
def recording(sim, tmp_path_factory) -> Path:
    """``sim`` as a recording file."""
    path = tmp_path_factory.mktemp("live") / "recording.mcap"
    write_recording(path, sim.scanners, sim.scans)
    return path


@pytest.fixture(scope="package")
def silent_recording(sim, tmp_path_factory) -> Path:
    """``sim`` with scanner 1 sending nothing from 2.0 s to 3.0 s after the start."""
    t0 = min(s.stamp_ns for s in sim.scans)
    gone = sim.scanners[1].name
    keep = [s for s in sim.scans
            if not (s.scanner.name == gone and 2.0e9 <= s.stamp_ns - t0 < 3.0e9)]
    path = tmp_path_factory.mktemp("live") / "silent.mcap"
    write_recording(path, sim.scanners, keep)
    return path
