"""Cost of ``crowdscan analyze``: a tracked 60 s ``hall``, its 4 default lines and 4 zones.

Prints JSON (``make bench`` collects it): the wall time of the whole library
call (reading, measuring, writing CSV + Parquet, the four figures and
``report.html``) and without the figures, best of 3; the target is ≤ 2 s.
The rows measured and what the measures took alone are reported beside it.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path
from typing import Any

ROUNDS = 3


def _best(call: Any) -> float:
    best = float("inf")
    for _ in range(ROUNDS):
        t = time.perf_counter()
        call()
        best = min(best, time.perf_counter() - t)
    return round(best, 3)


def run() -> dict[str, object]:
    from crowdscan import app
    from crowdscan.analytics.analysis import analyze_samples
    from crowdscan.analytics.density import grid_extent
    from crowdscan.analytics.presets import preset_zones
    from crowdscan.app.analyze import analyze, results_samples
    from crowdscan.config import Config

    zones = preset_zones("hall", (-15.0, 15.0, -15.0, 15.0))
    with tempfile.TemporaryDirectory(prefix="bench-analytics-") as tmp:
        d = Path(tmp)
        app.simulate("hall", d / "rec", duration=60.0, seed=1)
        app.track(Config(), d / "rec" / "recording.mcap", d / "res",
                  learn=d / "rec" / "background.mcap")
        samples, timeline = results_samples(d / "res")
        extent = grid_extent(zones, samples)
        summary = analyze(d / "res", zones, d / "warm")
        return {
            "hall60": {
                "lines": len(zones.lines), "zones": len(zones.zones), "rows": len(samples),
                "frames": len(timeline),
                "analyze_s": _best(lambda: analyze(d / "res", zones, d / "a")),
                "analyze_no_figures_s": _best(lambda: analyze(d / "res", zones, d / "b",
                                                              figures=False)),
                "analyze_with_gt_s": _best(lambda: analyze(d / "res", zones, d / "c",
                                                           gt=d / "rec" / "gt.csv")),
                "measures_only_s": _best(lambda: analyze_samples(samples, timeline, zones,
                                                                 extent)),
                "read_s": _best(lambda: results_samples(d / "res")),
                "crossings": {k: [v["forward"], v["backward"]]
                              for k, v in summary.totals["lines"].items()},
                "target_s": 2.0,
            }
        }


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
