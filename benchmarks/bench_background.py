"""Throughput and quality of the static/dynamic separation and of registration (JSON).

Per scanner of 361 beams (the simulated ``hall``: [C]'s 4 × LMS200 at 30 Hz,
30 m range, a replayed crowd): scans per second of ``foreground()`` after
learning, for the reference background and the occupancy grid.  Targets
(issue 4): reference ≥ 20,000 scans/s, occupancy ≥ 5,000 scans/s.

Quality (docs/results.md): foreground precision / recall against the
simulator's per-return truth on 60 s of ``hall`` and ``lab`` (seed 1: a stream
after 15 s; the first pass and ``background.mcap`` from 0 s), and registration
errors on ``hall`` (10 s, seeds 1–8) from initial
poses perturbed by 0.2–0.3 m and 3–5°.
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


def foreground_quality(sim: object, method: str, after: float = 15.0,
                       learn: list | None = None, whole: bool = False) -> dict[str, float]:
    """:func:`crowdscan.evaluation.foreground.foreground_quality`, rounded for the JSON.

    ``whole``: the model learns from the whole recording first (the first
    pass of the commands on files).
    """
    from crowdscan.background import learn_whole, make_background
    from crowdscan.evaluation.foreground import foreground_quality as quality

    model = make_background(method, sim.scanners)  # type: ignore[arg-type,attr-defined]
    if whole:
        learn_whole(model, sim.scans)  # type: ignore[attr-defined]
    q = quality(sim, model, after=after, learn=learn)  # type: ignore[arg-type]
    return {k: round(v, 4) if isinstance(v, float) else v for k, v in q.items()}


def registration_quality(seeds: range = range(1, 9), duration: float = 10.0) -> dict[str, object]:
    """Worst per-scanner pose error of hall registrations from perturbed initial poses."""
    import math

    from crowdscan.registration import pose_error, register_scans
    from crowdscan.simulation import simulate
    from crowdscan.types import ScannerPose

    rows = []
    for seed in seeds:
        sim = simulate("hall", duration=duration, seed=seed)
        rng = np.random.default_rng(seed)
        initial = [sim.scanners[0]]
        for sc in sim.scanners[1:]:
            ang, d = rng.uniform(0, 2 * np.pi), rng.uniform(0.2, 0.3)
            yaw = math.radians(rng.uniform(3.0, 5.0) * rng.choice([-1, 1]))
            initial.append(sc.with_pose(ScannerPose(sc.pose.x + d * math.cos(ang),
                                                    sc.pose.y + d * math.sin(ang),
                                                    sc.pose.yaw + yaw), "toml"))
        start = time.perf_counter()
        result = register_scans(initial, sim.scans)
        took = time.perf_counter() - start
        errs = [pose_error(a.pose, b.pose) for a, b in zip(result.scanners, sim.scanners,
                                                           strict=True)]
        rows.append({"seed": seed, "max_error_cm": round(100 * max(e[0] for e in errs), 2),
                     "max_error_deg": round(math.degrees(max(e[1] for e in errs)), 3),
                     "seconds": round(took, 2)})
    return {"duration_s": duration, "runs": rows,
            "worst_cm": max(r["max_error_cm"] for r in rows),
            "worst_deg": max(r["max_error_deg"] for r in rows),
            "median_cm": float(np.median([r["max_error_cm"] for r in rows]))}


def run() -> dict[str, object]:
    from crowdscan.background import make_background
    from crowdscan.registration import register_scans
    from crowdscan.simulation import simulate
    from crowdscan.simulation.writer import background_scans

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
    quality: dict[str, object] = {}
    for preset in ("hall", "lab"):
        qsim = simulate(preset, duration=60.0, seed=1)
        for method in ("reference", "occupancy"):
            quality[f"{preset}/{method}"] = foreground_quality(qsim, method)
            quality[f"{preset}/{method} first pass, from t = 0"] = foreground_quality(
                qsim, method, after=0.0, whole=True)
        quality[f"{preset}/reference learned from background.mcap, from t = 0"] = (
            foreground_quality(qsim, "reference", after=0.0, learn=background_scans(qsim)))
    out["foreground_quality_60s_after_15s"] = quality
    out["registration_hall"] = registration_quality()
    out["numpy"] = np.__version__
    return out


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
