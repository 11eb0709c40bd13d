"""Speed of Reuter's fuzzy segmentation, the threshold baseline and the fusion.

``run()`` times, for 2, 6, 20 and 50 people standing in an 8 × 6 m room seen by
two corner scanners of 441 beams over 110° (the [R] / ``lab`` set-up; exact
ray casting of torso ellipses, 2 cm range noise): fuzzy segmentation + count
per scan, threshold segmentation per scan, and the fusion of the two
scanners' fuzzy segmentations per frame.  The people's returns are the
foreground (no background model in the loop).

``python benchmarks/bench_segmentation.py --table [SEED ...]`` instead prints
the [R] Table 1 comparison on 130 s ``lab`` simulations (docs/results.md).
"""

from __future__ import annotations

import json
import math
import sys
import time

import numpy as np

from count_comparison import compare_on_simulation, format_comparison
from crowdscan.fusion import FusionParams, fuse
from crowdscan.segmentation import FuzzyParams, ThresholdParams, segment_scan
from crowdscan.segmentation.threshold import segment_scan_threshold
from crowdscan.simulation.raycast import beam_directions, cast_ellipses
from crowdscan.types import Scan, Scanner, ScannerPose

RES = math.radians(0.25)


def _scanners() -> list[Scanner]:
    poses = [ScannerPose(0.15, 0.15, math.radians(45)), ScannerPose(7.85, 5.85, math.radians(-135))]
    return [Scanner(f"/scan_{k}", f"scan_{k}", -math.radians(55), RES, 441, 0.05, 20.0, p)
            for k, p in enumerate(poses)]


def _people(n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` centres in the room, at least 0.5 m apart (rejection sampling)."""
    out: list[np.ndarray] = []
    while len(out) < n:
        p = rng.uniform([0.8, 0.8], [7.2, 5.2])
        if all(np.hypot(*(p - q)) >= 0.5 for q in out):
            out.append(p)
    return np.array(out)


def _frames(n_people: int, n_frames: int, seed: int = 0) -> list[list[Scan]]:
    rng = np.random.default_rng(seed)
    scanners = _scanners()
    frames = []
    for f in range(n_frames):
        centers = _people(n_people, rng)
        axes = np.column_stack((rng.normal(0.22, 0.015, n_people),
                                rng.normal(0.13, 0.015, n_people)))
        yaw = rng.uniform(-np.pi, np.pi, n_people)
        scans = []
        for s in scanners:
            dirs = beam_directions(s.pose.yaw, np.asarray(s.angles))
            r, _ = cast_ellipses(np.array([s.pose.x, s.pose.y]), dirs, centers, axes, yaw)
            r = np.where(np.isfinite(r), r + rng.normal(0, 0.02, r.shape), np.inf)
            scans.append(Scan(s, f, r, f))
        frames.append(scans)
    return frames


def _rate(fn, items: list, repeat: int) -> float:  # type: ignore[no-untyped-def,type-arg]
    """Items per second of CPU time (best of ``repeat``).

    CPU time, not wall time: the machine is shared, and a loaded neighbour
    would otherwise halve the numbers; ``wall_factor`` in the output says how
    much longer the wall clock took.
    """
    best = math.inf
    for _ in range(repeat):
        t0, w0 = time.process_time(), time.perf_counter()
        for it in items:
            fn(it)
        cpu, wall = time.process_time() - t0, time.perf_counter() - w0
        if cpu < best:
            best = cpu
            _WALL.append(wall / max(cpu, 1e-9))
    return len(items) / best


_WALL: list[float] = []


def run() -> dict[str, object]:
    """Scans/s and frames/s against the number of people."""
    fuzzy, thr, fusion = FuzzyParams(), ThresholdParams(), FusionParams()
    scanners = _scanners()
    out: dict[str, object] = {"beams": 441, "scanners": 2,
                              "setup": "lab corners, 110 deg, 0.25 deg"}
    per_people: dict[str, dict[str, float]] = {}
    for n in (2, 6, 20, 50):
        frames = _frames(n, 40, seed=n)
        scans = [s for f in frames for s in f]
        segs = [[segment_scan(s, fuzzy, None, k) for k, s in enumerate(f)] for f in frames]
        flat = [s for f in segs for s in f]
        weak = np.mean([int((s.strength < 1).sum()) for s in flat])
        per_people[str(n)] = {
            "returns_per_scan": float(np.mean([s.n_returns for s in flat])),
            "tree_nodes_per_scan": float(np.mean([len(s) for s in flat])),
            "weak_links_per_scan": float(weak),
            "fuzzy_scans_per_s": _rate(lambda s: segment_scan(s, fuzzy, None, 0), scans, 3),
            "threshold_scans_per_s": _rate(lambda s: segment_scan_threshold(s, thr, None, 0),
                                           scans, 3),
            "fusion_frames_per_s": _rate(lambda f: fuse(f, scanners, fusion), segs, 3),
            "mean_fuzzy_count": float(np.mean([s.count for s in flat])),
        }
    out["by_people"] = per_people
    out["rates"] = "per second of CPU time (best of 3)"
    out["wall_factor_median"] = float(np.median(_WALL)) if _WALL else 1.0
    six = per_people["6"]
    out["targets"] = {"fuzzy_scans_per_s_6_people >= 2000": six["fuzzy_scans_per_s"] >= 2000,
                      "fusion_frames_per_s_6_people >= 1000": six["fusion_frames_per_s"] >= 1000}
    return out


def table(seeds: list[int]) -> dict[str, object]:
    """[R] Table 1 on 130 s ``lab`` simulations of the given seeds."""
    from crowdscan.simulation import simulate

    out: dict[str, object] = {}
    for seed in seeds:
        sim = simulate("lab", duration=130.0, seed=seed)
        res = compare_on_simulation(sim, fuzzy=FuzzyParams(), fusion=FusionParams())
        print(f"## lab, 130 s, seed {seed}: {res['scans']} scans, {res['frames']} frames\n",
              file=sys.stderr)
        print(format_comparison(res) + "\n", file=sys.stderr)
        out[str(seed)] = res
    return out


def figure(path: str, seed: int = 12) -> dict[str, object]:
    """[R] Fig. 6: the split tree of two people standing close, from a ``lab`` scan.

    Picks, in a 130 s ``lab`` simulation, the scan of a pair of people less
    than 0.6 m apart with at least 20 returns each whose fuzzy segmentation
    (of the pair's returns alone, as [R] Fig. 3 and 6) is most ambiguous
    (``n_ped`` closest to 1.5), and draws every tree node as an ellipse
    labelled with ``P(p_i)``.
    """
    from crowdscan.segmentation import fuzzy_segmentation
    from crowdscan.segmentation.fuzzy import scan_returns
    from crowdscan.simulation import simulate
    from crowdscan.viz.plots import plot_segments, save_png

    sim = simulate("lab", duration=130.0, seed=seed)
    params = FuzzyParams()
    best: tuple[float, int, int, int] | None = None
    for i, scan in enumerate(sim.scans[::3]):
        i *= 3
        hit = sim.hit_id[i]
        ids, n = np.unique(hit[hit >= 0], return_counts=True)
        ids = ids[n >= 20]
        for a in range(ids.size):
            for b in range(a + 1, ids.size):
                mask = (hit == ids[a]) | (hit == ids[b])
                beams, r, ang = scan_returns(scan, mask)
                xy = np.stack((r * np.cos(ang), r * np.sin(ang)), axis=1)
                ca, cb = xy[hit[beams] == ids[a]].mean(0), xy[hit[beams] == ids[b]].mean(0)
                if np.hypot(*(ca - cb)) > 0.6:
                    continue
                seg = fuzzy_segmentation(r, ang, scan.scanner.resolution, params, beams=beams)
                score = abs(seg.count - 1.5)
                if best is None or score < best[0]:
                    best = (score, i, int(ids[a]), int(ids[b]))
    assert best is not None, "no close pair in this simulation"
    _, i, pa, pb = best
    scan = sim.scans[i]
    k = int(sim.scanner_index[i])
    from crowdscan.segmentation.fuzzy import segment_scan as seg_scan

    seg = seg_scan(scan, params, (sim.hit_id[i] == pa) | (sim.hit_id[i] == pb), k)
    fig = plot_segments(seg.to_segments(sim.scanners[k]), scanners=[sim.scanners[k]],
                        margin=0.3,
                        title=f"lab seed {seed}, scan {i} ({scan.scanner.name}), 2 people: "
                              f"n_ped = {seg.count:.2f}")
    save_png(fig, path, dpi=80)
    return {"scan": i, "scanner": scan.scanner.name, "people": [pa, pb],
            "n_ped": seg.count, "n_segments": float(seg.n_segments[0]),
            "nodes": len(seg), "path": path}


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[1] == "--figure":
        print(json.dumps(figure(sys.argv[2]), indent=2))
    elif len(sys.argv) > 1 and sys.argv[1] == "--table":
        print(json.dumps(table([int(a) for a in sys.argv[2:]] or [12, 31]), indent=2))
    else:
        print(json.dumps(run(), indent=2))
