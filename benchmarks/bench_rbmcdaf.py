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
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from crowdscan.tracking.rbmcdaf import GroupProblem, RBMCDAFParams, group_step, init_particles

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
        out = group_step(ps, GroupProblem(stamp, z, R, 0.5, params.p_detect,
                                          clutter_density=0.05), params, rng)
        times.append(time.perf_counter() - t0)
        ps = out.particles
    ms = 1e3 * np.asarray(times)
    return {"targets": n_targets, "particles": n_particles, "measurements": n_targets + 1,
            "ms_per_step_median": round(float(np.median(ms)), 4),
            "ms_per_step_p90": round(float(np.percentile(ms, 90)), 4)}


def group_cost(repeats: int = 40) -> list[dict[str, float]]:
    """Median/p90 ms of one RBMC-DAF step (with measurements) per group size × particles."""
    return [_group_case(t, p, repeats) for t in (2, 4, 8, 16) for p in (50, 100, 200)]


def simulate_frames(preset: str, seconds: float, seed: int) -> tuple[Any, list[Any]]:
    """A seeded simulation of ``preset`` and its frames (shared with peer_stonesoup.py)."""
    from crowdscan.pipeline import frames_of
    from crowdscan.simulation import simulate

    sim = simulate(preset, duration=seconds, seed=seed)
    groups: Any = sim.frames   # (K,) index arrays per frame: sequences of ints
    return sim, list(frames_of(sim.scans, groups))


def run_pipeline(sim: Any, frames: list[Any], association: str, seed: int = 0,
                 mode: str = "legs") -> dict[str, Any]:
    """Every frame through the pipeline: ms per frame by stage, metrics, detections.

    The background is learned from the simulator's empty scene first (as
    ``crowdscan track --learn background.mcap``), so that every frame is
    tracked: learning in-recording would leave the first ``learn_time``
    seconds without foreground, and their nearly free frames would dilute
    the cost per frame (and the metrics).  ``ms_per_frame`` is the wall time
    inside :meth:`Pipeline.step` (not this loop's own bookkeeping of the
    tracks for the evaluation).
    """
    from crowdscan.config import Config
    from crowdscan.evaluation.tracking import Hypotheses, evaluate_tracking
    from crowdscan.pipeline import Pipeline
    from crowdscan.simulation.writer import background_scans

    cfg = Config().with_pipeline(association=association, mode=mode, seed=seed)
    pipe = Pipeline(cfg, sim.scanners)
    pipe.background.learn(background_scans(sim))
    t_, i_, x_, y_, ft = [], [], [], [], []
    stages: dict[str, float] = {}
    detections = []
    wall = 0.0
    for fr in frames:
        t0 = time.perf_counter()
        res = pipe.step(fr)
        wall += time.perf_counter() - t0
        for k, v in res.timings.items():
            stages[k] = stages.get(k, 0.0) + v
        ft.append(fr.stamp_ns / NS)
        detections.append(res.detections)
        for e in res.tracks:
            t_.append(fr.stamp_ns / NS)
            i_.append(e.id)
            x_.append(float(e.state[0]))
            y_.append(float(e.state[1]))
    metrics = evaluate_tracking(Hypotheses(np.array(t_), np.array(i_, dtype=np.int64),
                                           np.array(x_), np.array(y_)), sim.gt,
                                frame_times=np.array(ft))
    n = max(len(frames), 1)
    return {"association": association, "frames": len(frames),
            "ms_per_frame": round(1e3 * wall / n, 3),
            "stages_ms_per_frame": {k: round(1e3 * v / n, 3) for k, v in stages.items()},
            "metrics": {k: v for k, v in metrics.as_dict().items()
                        if k in ("mota", "motp", "idf1", "id_switches", "false_positives",
                                 "misses", "success_ratio", "failures")},
            "detections": detections}


def pipeline_hall(seconds: float = 30.0, seed: int = 1, repeats: int = 3) -> dict[str, Any]:
    """The full legs pipeline on ``hall``, RBMC-DAF and independent: ms per frame by stage.

    Each association runs ``repeats`` times on a fresh pipeline (the outputs
    are the same every time: seeded); ``ms_per_frame`` and the stages are
    those of the fastest run, as ``timeit`` reports its best: the slower
    runs were slowed by the other processes of the machine, and
    ``ms_per_frame_runs`` lists them all.
    """
    try:
        sim, frames = simulate_frames("hall", seconds, seed)
    except ImportError as err:  # pragma: no cover - the pipeline is part of the package
        return {"skipped": f"pipeline or simulator not available: {err}"}
    people = int(np.bincount(np.unique(sim.gt.time, return_inverse=True)[1]).max())
    out: dict[str, Any] = {"seconds": seconds, "seed": seed, "people_at_once_max": people}
    for assoc in ("rbmcdaf", "independent"):
        runs = [run_pipeline(sim, frames, assoc, seed) for _ in range(repeats)]
        best = min(runs, key=lambda r: r["ms_per_frame"])
        best.pop("detections")
        best["ms_per_frame_runs"] = [r["ms_per_frame"] for r in runs]
        out[assoc] = best
    return out


def _track_two(strategy: Any, pos: np.ndarray, vel: np.ndarray, sigma: float, seed: int,
               dt: float = 0.1) -> Iterator[np.ndarray]:
    """Two tracks started on the truth ``pos[0]``, ``vel``; yields their means after each
    step 1.. of ``pos`` (90 % detection, ``sigma`` noise, shuffled detections)."""
    from crowdscan.tracking import kalman
    from crowdscan.tracking.association import AssociationProblem

    rng = np.random.default_rng(seed)
    mean = np.concatenate([pos[0], vel], axis=1)
    cov = np.broadcast_to(np.diag([sigma**2, sigma**2, 0.1, 0.1]), (2, 4, 4)).copy()
    for k in range(1, pos.shape[0]):
        seen = rng.random(2) < 0.9
        z = pos[k][seen] + rng.normal(0, sigma, (int(seen.sum()), 2))
        z = z[rng.permutation(len(z))]
        pm, pc = kalman.predict(mean, cov, dt, 0.5)
        m = len(z)
        prob = AssociationProblem(
            np.array([1, 2]), mean, cov, np.full(2, dt), 0.5, pm, pc, mean[:, :2], z,
            np.broadcast_to(np.eye(2) * sigma**2, (m, 2, 2)).copy(), np.zeros((2, 2, 2)),
            np.ones(m), None, np.full(2, 0.9), 0.05, 11.8, 1.5)
        res = strategy.associate(prob)
        mean, cov = res.mean, res.cov
        yield mean


def crossings(n: int = 40, angle: float = 0.35, sigma: float = 0.12) -> dict[str, Any]:
    """Two people crossing at a shallow angle, ``n`` seeds: ID swaps of each association.

    Walkers at 1.2 m/s on straight lines crossing at the origin, ±``angle``
    rad from the x axis; 10 Hz, 90 % detection, ``sigma`` noise, shuffled
    detections; two tracks started on the truth.  A run counts as swapped
    when at the end each track is nearer the other person.
    """
    from crowdscan.tracking.association import IndependentMAP
    from crowdscan.tracking.rbmcdaf import RBMCDAF

    def swapped(strategy: Any, seed: int) -> bool:
        dt, steps = 0.1, 80
        t = np.arange(steps) * dt - steps * dt / 2
        vel = 1.2 * np.array([[np.cos(angle), np.sin(angle)], [np.cos(angle), -np.sin(angle)]])
        pos = t[:, None, None] * vel[None]
        *_, mean = _track_two(strategy, pos, vel, sigma, seed, dt)
        same = np.linalg.norm(mean[:, :2] - pos[-1], axis=1).sum()
        return bool(np.linalg.norm(mean[:, :2] - pos[-1][::-1], axis=1).sum() < same)

    ind = sum(swapped(IndependentMAP(), s) for s in range(n))
    rb = sum(swapped(RBMCDAF(rng=np.random.default_rng(s)), s) for s in range(n))
    return {"runs": n, "angle_rad": angle, "sigma_m": sigma,
            "swaps_independent": int(ind), "swaps_rbmcdaf": int(rb)}


def side_by_side(n: int = 20, gap: float = 0.4, sigma: float = 0.12) -> dict[str, Any]:
    """Two people walking side by side, ``n`` seeds: label flips of each association.

    Both at 1.2 m/s along x, ``gap`` apart, swaying ±0.1 m in antiphase
    (period 3 s), 10 Hz, 90 % detection, ``sigma`` noise, 10 s; two tracks
    started on the truth.  A flip is a frame where the nearer-person labelling
    of the two tracks changes; also counted are the frames spent swapped (of
    ``n · 99``) and the runs that end swapped — a swap undone later is two
    flips but fewer swapped frames than one kept.
    """
    from crowdscan.tracking.association import IndependentMAP
    from crowdscan.tracking.rbmcdaf import RBMCDAF

    def labelling(strategy: Any, seed: int) -> tuple[int, int, bool]:
        """Flips, frames swapped, ends swapped."""
        dt, steps = 0.1, 100
        t = np.arange(steps) * dt
        sway = [0.1 * np.sin(2 * np.pi * t / 3 + k * np.pi) for k in range(2)]
        pos = np.stack([np.stack([1.2 * t, s * gap / 2 + sway[k]], axis=1)
                        for k, s in enumerate((1.0, -1.0))], axis=1)
        vel = np.array([[1.2, 0.0], [1.2, 0.0]])
        count, swapped, prev = 0, 0, False
        for k, mean in enumerate(_track_two(strategy, pos, vel, sigma, seed, dt), start=1):
            same = np.linalg.norm(mean[:, :2] - pos[k], axis=1).sum()
            cur = bool(np.linalg.norm(mean[:, :2] - pos[k][::-1], axis=1).sum() < same)
            count += cur != prev
            swapped += cur
            prev = cur
        return count, swapped, prev

    out: dict[str, Any] = {"runs": n, "gap_m": gap, "sigma_m": sigma}
    for name, make in (("independent", lambda s: IndependentMAP()),
                       ("rbmcdaf", lambda s: RBMCDAF(rng=np.random.default_rng(s)))):
        runs = [labelling(make(s), s) for s in range(n)]
        out[f"flips_{name}"] = sum(r[0] for r in runs)
        out[f"swapped_frames_{name}"] = sum(r[1] for r in runs)
        out[f"ends_swapped_{name}"] = sum(r[2] for r in runs)
    return out


def close_pairs(seconds: float = 60.0, seeds: tuple[int, ...] = (1, 2, 3, 4, 5)
                ) -> dict[str, Any]:
    """Pairs side by side and people crossing: the ``corridor`` preset (two-way flow,
    30 % walking in groups) of each simulation seed through the full pipeline with each
    association (per seed and summed), and the synthetic :func:`crossings` and
    :func:`side_by_side`."""
    runs: dict[str, Any] = {}
    total = {a: {"id_switches": 0, "false_positives": 0, "misses": 0}
             for a in ("rbmcdaf", "independent")}
    for seed in seeds:
        sim, frames = simulate_frames("corridor", seconds, seed)
        runs[str(seed)] = {}
        for assoc in ("rbmcdaf", "independent"):
            m = run_pipeline(sim, frames, assoc, seed)["metrics"]
            m.pop("failures", None)
            runs[str(seed)][assoc] = m
            for k in total[assoc]:
                total[assoc][k] += int(m[k])
    return {"corridor": {"seconds": seconds, "seeds": list(seeds), "per_seed": runs,
                         "total": total},
            "crossings": crossings(), "side_by_side": side_by_side()}


def run() -> dict[str, object]:
    """Everything this benchmark measures."""
    return {"group_cost": group_cost(), "pipeline_hall": pipeline_hall(),
            "close_pairs": close_pairs()}


if __name__ == "__main__":
    import sys

    parts: dict[str, Callable[[], Any]] = {"group_cost": group_cost, "pipeline_hall": pipeline_hall,
             "close_pairs": close_pairs, "crossings": crossings,
             "side_by_side": side_by_side}
    wanted = sys.argv[1:] or list(parts)
    print(json.dumps({name: parts[name]() for name in wanted}, indent=2))
