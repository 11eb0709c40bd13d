"""Throughput of the static/dynamic separation and of registration (JSON).

Per scanner of 361 beams (the simulated ``hall``: [C]'s 4 × LMS200 at 30 Hz,
30 m range, a replayed crowd): scans per second of ``foreground()`` after
learning, for the reference background and the occupancy grid.  Targets
(issue 4): reference ≥ 20,000 scans/s, occupancy ≥ 5,000 scans/s.
"""

from __future__ import annotations

import json
import time

import numpy as np


def _rate(model: object, scans: list, repeats: int) -> float:
    fg = model.foreground  # type: ignore[attr-defined]
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        for scan in scans:
            fg(scan)
        best = max(best, len(scans) / (time.perf_counter() - start))
    return best


def run() -> dict[str, object]:
    from crowdscan.background import make_background
    from crowdscan.registration import register_scans
    from crowdscan.simulation import simulate

    sim = simulate("hall", duration=40.0, seed=1)
    beams = sorted({s.scanner.n_beams for s in sim.scans})
    out: dict[str, object] = {"scanners": len(sim.scanners), "beams_per_scan": beams,
                              "scans": len(sim.scans)}
    t_ready = 16.0
    warm = [s for s in sim.scans if s.time - sim.scans[0].time < t_ready]
    timed = [s for s in sim.scans if s.time - sim.scans[0].time >= t_ready]
    for method, target in (("reference", 20_000), ("occupancy", 5_000)):
        model = make_background(method, sim.scanners)  # type: ignore[arg-type]
        start = time.perf_counter()
        for scan in warm:
            model.foreground(scan)
        learn_rate = len(warm) / (time.perf_counter() - start)
        assert all(model.ready(s.name) for s in sim.scanners)
        # the timed pass keeps adapting (grid updates, receding) on unseen scans
        rate = _rate(model, timed, repeats=3)
        out[method] = {"scans_per_s": round(rate), "target_scans_per_s": target,
                       "meets_target": rate >= target,
                       "learning_phase_scans_per_s": round(learn_rate),
                       "us_per_scan": round(1e6 / rate, 1)}
    start = time.perf_counter()
    register_scans(sim.scanners, [s for s in sim.scans if s.time - sim.scans[0].time < 10.0])
    out["registration_10s_4_scanners_s"] = round(time.perf_counter() - start, 2)
    out["numpy"] = np.__version__
    return out


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
