"""RBMC-DAF cost: one group step against group size × particles; full legs pipeline on hall.

``python benchmarks/bench_rbmcdaf.py`` prints JSON.  The group benchmark is
standalone (synthetic targets in one cluster, one measurement each plus one
clutter point); the pipeline benchmark runs the simulator's ``hall`` preset
through the full legs pipeline with ``association = "rbmcdaf"`` when the
pipeline and simulator are available, reporting ms per frame stage by stage.
"""

from __future__ import annotations

import json
import time
from typing import Any

import numpy as np

from crowdscan.tracking.rbmcdaf import RBMCDAFParams, init_particles, rbmcdaf_step

NS = 1_000_000_000


def _group_case(n_targets: int, n_particles: int, repeats: int) -> dict[str, float]:
    rng = np.random.default_rng(n_targets * 1000 + n_particles)
    # targets 0.4 m apart on a grid: every gate overlaps its neighbours'
    side = int(np.ceil(np.sqrt(n_targets)))
    grid = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:n_targets]
    mean = np.zeros((n_targets, 4))
    mean[:, 0:2] = grid * 0.4
    mean[:, 2] = 1.0
    cov = np.broadcast_to(np.diag([0.02, 0.02, 0.2, 0.2]), (n_targets, 4, 4)).copy()
    params = RBMCDAFParams(n_particles=n_particles, max_work=10**9)
    ps = init_particles(mean, cov, n_particles, 0)
    times = []
    for k in range(1, repeats + 1):
        stamp = k * NS // 30
        truth = mean[:, 0:2] + mean[:, 2:4] * stamp / NS
        z = np.concatenate([truth + rng.normal(0, 0.08, truth.shape),
                            rng.uniform(truth.min(0) - 0.3, truth.max(0) + 0.3, (1, 2))])
        z = z[rng.permutation(len(z))]
        R = np.broadcast_to(np.eye(2) * 0.01, (len(z), 2, 2))
        t0 = time.perf_counter()
        out = rbmcdaf_step(ps, stamp, z, R, q=0.5, rng=rng, params=params,
                           clutter_density=0.05)
        times.append(time.perf_counter() - t0)
        ps = out.particles
    ms = 1e3 * np.asarray(times)
    return {"targets": n_targets, "particles": n_particles, "measurements": n_targets + 1,
            "ms_per_step_median": round(float(np.median(ms)), 4),
            "ms_per_step_p90": round(float(np.percentile(ms, 90)), 4)}


def group_cost(repeats: int = 40) -> list[dict[str, float]]:
    """Median/p90 ms of one RBMC-DAF step (with measurements) per group size × particles."""
    return [_group_case(t, p, repeats) for t in (2, 4, 8, 16) for p in (50, 100, 200)]


def pipeline_hall(seconds: float = 20.0) -> dict[str, Any]:
    """The full legs pipeline on ``hall`` with RBMC-DAF, ms per frame by stage."""
    try:
        from crowdscan.pipeline import Pipeline  # noqa: F401
        from crowdscan.simulation import presets  # noqa: F401
    except ImportError as err:
        return {"skipped": f"pipeline or simulator not available: {err}"}
    from benchmarks_support import run_hall  # type: ignore[import-not-found]  # pragma: no cover
    return run_hall(seconds)  # type: ignore[no-any-return]  # pragma: no cover


def run() -> dict[str, object]:
    """Everything this benchmark measures."""
    return {"group_cost": group_cost(), "pipeline_hall": pipeline_hall()}


if __name__ == "__main__":
    print(json.dumps(run(), indent=2))
