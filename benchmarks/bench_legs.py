"""Benchmark of the legs detectors: accumulation + Parzen + maxima per frame.

Scene: ``n_people`` walkers with a stance/swing gait (stride 1.3 m, 1.1 s,
stance 60 %), feet as 5 cm circles, four 361-beam 180° scanners at 30 Hz in
the corners of a square floor, ray-cast with occlusion
(:mod:`crowdscan.simulation.raycast`).  The same crowd is timed on a
30 × 30 m and a 100 × 100 m floor: the sparse accumulator has no floor, so
its cost follows the number of points, not the area.  When the project's
``hall`` simulation is importable its foreground points are timed too.
"""

from __future__ import annotations

import json
import time
from typing import Any

import numpy as np

from crowdscan.legs.accumulation import AccumulationParams, Accumulator
from crowdscan.legs.clustering import cluster_points
from crowdscan.simulation.raycast import beam_directions, cast_circles
from crowdscan.types import Points

FPS = 30.0
PERIOD_NS = round(1e9 / FPS)


def _feet(t: float, start: np.ndarray, heading: np.ndarray, phase: np.ndarray,
          stride: float = 1.3, cycle: float = 1.1) -> np.ndarray:
    """(2P, 2) foot positions of P walkers at time ``t`` (left, right alternating)."""
    fwd = np.stack((np.cos(heading), np.sin(heading)), axis=1)
    side = np.stack((-fwd[:, 1], fwd[:, 0]), axis=1)
    out = []
    for off, lat in ((0.0, 0.1), (0.5, -0.1)):
        u = t / cycle + phase + off
        n, frac = np.floor(u), u - np.floor(u)
        swing = np.clip((frac - 0.6) / 0.4, 0.0, 1.0)
        s = stride * (n + swing * swing * (3 - 2 * swing))  # smooth swing
        out.append(start + s[:, None] * fwd + lat * side)
    return np.stack(out, axis=1).reshape(-1, 2)


def scene(size: float, n_people: int, n_frames: int, seed: int = 0,
          noise: float = 0.01) -> list[Points]:
    """Foreground points of a walking crowd seen by four corner scanners."""
    rng = np.random.default_rng(seed)
    start = rng.uniform(0.15 * size, 0.85 * size, (n_people, 2))
    heading = rng.uniform(-np.pi, np.pi, n_people)
    phase = rng.uniform(0, 1, n_people)
    angles = np.deg2rad(np.linspace(0.0, 90.0, 181))  # the 90° that look inwards
    corners = [(np.array([0.0, 0.0]), 0.0), (np.array([size, 0.0]), np.pi / 2),
               (np.array([size, size]), np.pi), (np.array([0.0, size]), -np.pi / 2)]
    frames = []
    for k in range(n_frames):
        feet = _feet(k / FPS, start, heading, phase)
        xy, who, beam = [], [], []
        for s, (origin, yaw) in enumerate(corners):
            dirs = beam_directions(yaw, angles)
            r, idx = cast_circles(origin, dirs, feet, np.full(len(feet), 0.05))
            hit = idx >= 0
            rr = r[hit] + rng.normal(0.0, noise, int(hit.sum()))
            xy.append(origin + rr[:, None] * dirs[hit])
            who.append(np.full(int(hit.sum()), s))
            beam.append(np.flatnonzero(hit))
        frames.append(Points(np.vstack(xy), np.concatenate(who), np.concatenate(beam)))
    return frames


def _time(frames: list[Points], params: AccumulationParams, warm: int,
          stamps: list[int] | None = None) -> dict[str, float]:
    """Per-frame cost of ``Accumulator.step`` (CPU time: robust to other load)."""
    acc = Accumulator(params)
    cpu, wall = [], []
    n_new = n_max = 0
    for k, p in enumerate(frames):
        stamp = stamps[k] if stamps is not None else (k + 1) * PERIOD_NS
        c0, w0 = time.process_time(), time.perf_counter()
        d = acc.step(p, stamp)
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
        if k >= warm:
            n_new += int(d.new.sum())
            n_max += len(d)
    c = np.array(cpu[warm:]) * 1e3
    w = np.array(wall[warm:]) * 1e3
    cluster_t = []
    for k, p in enumerate(frames[warm:warm + 100]):
        c0 = time.process_time()
        cluster_points(p, k)
        cluster_t.append(time.process_time() - c0)
    n = max(len(frames) - warm, 1)
    return {"cpu_ms_per_frame_mean": float(c.mean()),
            "cpu_ms_per_frame_median": float(np.median(c)),
            "wall_ms_per_frame_median": float(np.median(w)),
            "wall_ms_per_frame_p95": float(np.percentile(w, 95)),
            "points_per_frame": float(np.mean([len(p) for p in frames[warm:]])),
            "occupied_cells_last": int(acc.occupied[1].size),
            "maxima_per_frame": n_max / n,
            "new_per_second": n_new / n * FPS,
            "clustering_cpu_ms_per_frame": float(np.mean(cluster_t) * 1e3)}


def run() -> dict[str, object]:
    """Time the accumulator on ``hall`` and on the synthetic crowd on two floor sizes."""
    params = AccumulationParams()
    out: dict[str, Any] = {"params": {"window": params.window, "cell": params.cell,
                                      "h": params.h, "recent": params.recent},
                           "note": "cpu = process time of Accumulator.step (accumulate + "
                                   "Parzen + maxima + novelty); wall times suffer from "
                                   "other jobs on the machine"}
    warm = 30
    try:
        out["hall_true_foreground"] = _hall(params, warm)
    except ImportError as err:  # the simulator is another module's work
        out["hall_true_foreground"] = f"unavailable: {err}"
    for size in (30.0, 100.0):
        frames = scene(size, 50, 240)
        res = _time(frames, params, warm)
        res["dense_image_cells_would_be"] = int((size / params.cell) ** 2)
        out[f"synthetic_{int(size)}x{int(size)}m_50_people"] = res
        if size == 30.0:
            shifted = [Points(p.xy + 70.0, p.scanner_index, p.beam) for p in frames]
            out["synthetic_30x30_crowd_at_(70,70)_of_100x100m"] = _time(shifted, params, warm)
    return out


def _hall(params: AccumulationParams, warm: int) -> dict[str, float]:
    """The ``hall`` preset (4 × 361 beams, 30 Hz, ≈ 50 people), true foreground."""
    from crowdscan.simulation import simulate

    sim = simulate("hall", duration=10.0, seed=1)
    frames, stamps = _sim_points(sim)
    res = _time(frames, params, warm, stamps)
    res["people_max"] = float(max((s.stop - s.start) for _, s in sim.gt.frames()))
    return res


def _sim_points(sim: Any) -> tuple[list[Points], list[int]]:
    """Per frame, the returns that hit a person (the simulator's own labels)."""
    from crowdscan.geometry import polar_to_xy, transform_points

    frames, stamps = [], []
    for row in sim.frames:
        xy, who, beam = [], [], []
        stamp = 0
        for s, i in enumerate(row.tolist()):
            if i < 0:
                continue
            scan, scanner = sim.scans[i], sim.scanners[s]
            stamp = max(stamp, scan.stamp_ns)
            hit = np.flatnonzero((sim.hit_id[i] >= 0) & np.isfinite(scan.ranges))
            xy.append(transform_points(scanner.pose, polar_to_xy(scan.ranges[hit],
                                                                 scanner.angles[hit])))
            who.append(np.full(hit.size, s))
            beam.append(hit)
        frames.append(Points(np.vstack(xy), np.concatenate(who), np.concatenate(beam)))
        stamps.append(stamp)
    return frames, stamps


REAL_BAG = "../shared/data/real/demo_stationary_simple_environment.bag"


def figure(out: str, bag: str = REAL_BAG, picks: tuple[float, ...] = (20.0, 45.0, 70.0, 95.0),
           history: float = 3.0) -> None:
    """Plot the detector on the real demo bag: returns, foreground, new and current maxima."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from crowdscan.background import make_background
    from crowdscan.io.rosbag import open_recording
    from crowdscan.worldpoints import world_points

    log = []
    with open_recording(bag) as rec:
        model = make_background("reference", rec.scanners)
        index = {s.name: i for i, s in enumerate(rec.scanners)}
        acc = Accumulator()
        t0 = None
        for frame in rec.frames():
            masks = [model.foreground(s) for s in frame.scans]
            fg = world_points(frame, masks, index)
            every = world_points(frame, [np.ones(s.ranges.shape, bool) for s in frame.scans],
                                 index)
            d = acc.step(fg, frame.stamp_ns)
            t0 = frame.time if t0 is None else t0
            log.append((frame.time - t0, every.xy, fg.xy, d.xy, d.new))
    times = np.array([e[0] for e in log])
    fig, axes = plt.subplots(1, len(picks), figsize=(3.0 * len(picks), 3.3), sharey=True)
    for ax, tp in zip(np.atleast_1d(axes), picks, strict=True):
        k = int(np.argmin(np.abs(times - tp)))
        t, allxy, fgxy, dxy, _ = log[k]
        lo = int(np.searchsorted(times, t - history))
        trail = np.vstack([log[j][2] for j in range(lo, k + 1)])
        ax.scatter(allxy[:, 0], allxy[:, 1], s=1, c="0.75", lw=0)
        ax.scatter(trail[:, 0], trail[:, 1], s=1, c="tab:blue", alpha=0.25, lw=0)
        ax.scatter(fgxy[:, 0], fgxy[:, 1], s=4, c="tab:blue", lw=0)
        for j in range(lo, k + 1):
            tj, new_xy = log[j][0], log[j][3][log[j][4]]
            alpha = 0.25 + 0.75 * (1 - (t - tj) / history)
            ax.scatter(new_xy[:, 0], new_xy[:, 1], s=18, color=(1.0, 0.2, 0.1, alpha), lw=0)
        ax.scatter(dxy[:, 0], dxy[:, 1], s=60, facecolors="none", edgecolors="k", lw=0.8)
        ax.set_title(f"t = {t:.1f} s", fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlim(-0.5, 5.0)
        ax.set_ylim(-3.2, 3.2)
        ax.tick_params(labelsize=7)
        ax.set_xlabel("x (m)", fontsize=8)
    np.atleast_1d(axes)[0].set_ylabel("y (m)", fontsize=8)
    fig.suptitle("demo_stationary_simple_environment.bag — grey: returns, blue: foreground "
                 f"(last {history:g} s faint), red: new stance-foot maxima (last {history:g} s, "
                 "fading), rings: current maxima", fontsize=7)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(out, dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    import sys

    if len(sys.argv) == 3 and sys.argv[1] == "--figure":
        figure(sys.argv[2])
    else:
        print(json.dumps(run(), indent=2))
