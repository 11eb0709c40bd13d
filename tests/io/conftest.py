"""Shared fixtures for the I/O tests: the real bags and small synthetic recordings."""

from __future__ import annotations

import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path

import pytest

from crowdscan.io.bagwrite import write_recording
from crowdscan.types import Scan, Scanner

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
DEMO_BAG = DATA / "demo_stationary_simple_environment.bag"
PERSON_ZIP = DATA / "person_following_outdoor_1.bag.zip"


@pytest.fixture(scope="session")
def demo_bag() -> Path:
    if not DEMO_BAG.exists():
        pytest.skip(f"{DEMO_BAG} not available")
    return DEMO_BAG


@pytest.fixture(scope="session")
def person_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if not PERSON_ZIP.exists():
        pytest.skip(f"{PERSON_ZIP} not available")
    out = tmp_path_factory.mktemp("person")
    with zipfile.ZipFile(PERSON_ZIP) as zf:
        zf.extractall(out)
    return out / "person_following_outdoor_1.bag"


WriteFn = Callable[..., Path]


@pytest.fixture
def write_mcap(tmp_path: Path) -> WriteFn:
    def write(scanners: Sequence[Scanner], scans: Sequence[Scan], name: str = "rec.mcap",
              fixed_frame: str = "world") -> Path:
        path = tmp_path / name
        write_recording(path, scanners, sorted(scans, key=lambda s: s.stamp_ns),
                        fixed_frame=fixed_frame)
        return path
    return write
