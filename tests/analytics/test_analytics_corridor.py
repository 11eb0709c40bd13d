"""Counts from the tracker against the truth: a corridor with two-way flow.

120 s of ``corridor`` (seed 5, which no default was chosen on: the
hysteresis was looked at on seeds 2 and 3), tracked with the background
learnt from the empty scene; the first 2 s (the tracker's confirmation) are
skipped.  Measured there: the line ``middle`` 39 forward / 41 backward
against 40 / 39 true, all three lines 120 / 124 against 119 / 121 (without
``[pipeline] tentative_history``, whose trajectories start ≈ 0.5 s earlier:
39 / 39 and 119 / 122).  Over seeds 2–6 (docs/results.md, measured without
it) the middle line is within 5 % per direction on 8 of 10 counts (41 of 39,
+5.1 %; 37 of 40, −7.5 %), the three lines pooled on all 10 (at most −5.0 %).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from crowdscan import app
from crowdscan.analytics.presets import preset_zones
from crowdscan.app.analyze import analyze
from crowdscan.config import Config


@pytest.fixture(scope="module")
def corridor(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("corridor")
    app.simulate("corridor", root / "rec", duration=120.0, seed=5)
    app.track(Config(), root / "rec" / "recording.mcap", root / "res",
              learn=root / "rec" / "background.mcap")
    return root


def test_line_counts_within_five_percent_per_direction(corridor: Path, tmp_path: Path) -> None:
    zs = preset_zones("corridor", (-10.0, 10.0, -1.5, 1.5))
    s = analyze(corridor / "res", zs, tmp_path, gt=corridor / "rec" / "gt.csv", start=2.0,
                figures=False)
    assert s.errors is not None
    lines = s.errors["lines"]
    for d in ("forward", "backward"):
        mid = lines["middle"][d]
        assert mid["truth"] >= 30                       # both directions really flow
        # within 5 % or two crossings
        assert abs(mid["tracked"] - mid["truth"]) <= max(2, 0.05 * mid["truth"]), (d, mid)
        pooled = [sum(v[d][k] for v in lines.values()) for k in ("tracked", "truth")]
        assert abs(pooled[0] - pooled[1]) <= 0.05 * pooled[1], (d, pooled)
    # the zones: mean occupancy within 0.2 people of the truth in each
    for name, z in s.errors["zones"].items():
        assert abs(z["mean_tracked"] - z["mean_truth"]) < 0.2, name
