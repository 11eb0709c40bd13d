"""The real person-following bag (a moving robot, 245 beams, 720 s) through crowdscan count."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from crowdscan.cli import main

PERSON_ZIP = (Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
              / "person_following_outdoor_1.bag.zip")


def test_count_on_the_real_person_following_bag(tmp_path: Path) -> None:
    if not PERSON_ZIP.exists():
        pytest.skip(f"{PERSON_ZIP} not available")
    with zipfile.ZipFile(PERSON_ZIP) as zf:
        zf.extractall(tmp_path)
    bag = tmp_path / "person_following_outdoor_1.bag"
    res = CliRunner().invoke(main, ["count", str(bag), "--out", str(tmp_path / "c")])
    assert res.exit_code == 0, res.output
    c = np.genfromtxt(tmp_path / "c" / "counts.csv", delimiter=",", names=True, dtype=None,
                      encoding="utf-8")
    scans = c[c["scanner"] == "/scan_base2"]
    assert len(scans) == 7170 and (c["scanner"] == "fused").sum() == 7170
    assert np.isfinite(c["count"]).all() and (c["count"] >= 0).all()
    # one person followed, a few passers-by: a plausible range, not the moving scene
    assert c["count"].max() < 15 and 0.1 < scans["count"].mean() < 5
    # the recording's own (epoch) clock, in order
    assert scans["time"].min() > 1.4e9 and (np.diff(scans["time"]) > 0).all()
