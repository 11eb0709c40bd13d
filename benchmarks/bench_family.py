"""Recordings crowdscan has never seen: the randomised scene family (issue 17, item 4).

For every seed and mode the scene is drawn (:mod:`crowdscan.simulation.family`),
simulated and written as ``crowdscan simulate random --seed N --mode M`` writes it;
crowdscan then runs on the recording the way a user runs it — ``crowdscan track
recording.mcap --mode M --detections`` (:func:`crowdscan.app.track`): default
settings, no ``--learn`` (``background.mcap`` is written but never used) — and
the results are judged against ``gt.csv`` from the first frame on, nothing
skipped: CLEAR-MOT / IDF1 / [C]'s success ratio (``crowdscan evaluate``), the
detection ratio of situations I and II (``crowdscan evaluate-detection
--start 0``, legs), the fuzzy count's ``var(Δn)`` and mean ``|Δn|`` per scanner
(``crowdscan evaluate-count --recording``, bodies), ms per frame of the whole
``track`` call and of the pipeline, and where the errors come from
(:func:`crowdscan.evaluation.breakdown.error_breakdown`).  Per mode: the median
and the *worst decile* of every number (the 10th percentile of a number where
higher is better, the 90th where lower is better, linear interpolation).

Seeds below 1000 are for tuning; the seeds from 1000 on are held out: report
on them, never tune on them.  Usage::

    python benchmarks/bench_family.py                       # held out 1000-1019, both modes
    python benchmarks/bench_family.py --seeds 1-10 --mode legs          # tuning seeds
    python benchmarks/bench_family.py --dense --mode legs               # the dense sub-family
    python benchmarks/bench_family.py --association rbmcdaf,independent --table
    python benchmarks/bench_family.py --out /tmp/family-runs            # keep the folders
    python benchmarks/bench_family.py --config off.toml   # e.g. tentative_history = false
    python benchmarks/bench_family.py --seeds 1-6 --mode legs --stages  # where misses are lost

Every run also scores the causal tracker's rows (``tracks_causal.csv``, the keys
with the suffix ``_causal``) beside the default output of the offline stage.

JSON on stdout (``--table``: a compact text table instead, the JSON then in
``--out``/``family.json``); progress on stderr.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from crowdscan import app
from crowdscan.config import Config
from crowdscan.evaluation.breakdown import FP_CLASSES, error_breakdown
from crowdscan.evaluation.counting import CountEvalParams
from crowdscan.evaluation.detection import DetectionEvalParams
from crowdscan.evaluation.tracking import FAILURE_CLASSES, Hypotheses, frame_matches
from crowdscan.io.groundtruth import read_gt_csv
from crowdscan.io.results import FUSED, read_counts_csv, read_tracks_csv
from crowdscan.simulation import run_scene, write_simulation
from crowdscan.simulation.family import MODES, family_seeds, random_scene
from crowdscan.simulation.scene import Scene
from family_stages import StageProbe, pooled_stages, stage_losses

HELD_OUT = "1000-1019"
DURATION = 30.0
BENCH = {"seeds": "1000-1019", "dense_seeds": "1000-1009", "duration": 20.0}
"""What ``make bench`` runs (:func:`run`): 20 held-out seeds per mode and 10 of the
dense sub-family, 20 s each."""

LATE = 11.0
"""Seconds skipped by the ``*_late`` metrics, for comparison only: today's background
learns from the recording's first 10 s, blind (the headline metrics skip nothing)."""

CAUSAL = "_causal"
"""Suffix of the measures of the causal tracker's rows (``tracks_causal.csv``, before
the offline stage ``[tracking.offline]``), beside the default output's."""

_TRACK_HIGHER = ("mota", "idf1", "mota_late", "idf1_late", "success_ratio", "recall",
                 "precision")
_TRACK_LOWER = ("motp", "id_switches", "false_positives", "misses", "fp_rate", "fn_rate",
                "switch_rate")
HIGHER = (*_TRACK_HIGHER, *(k + CAUSAL for k in _TRACK_HIGHER), "det_ratio_I",
          "det_ratio_II", "realtime_factor")
LOWER = (*_TRACK_LOWER, *(k + CAUSAL for k in _TRACK_LOWER), "count_var",
         "count_var_worst", "count_mean_abs", "count_mean_abs_worst", "ms_per_frame_track",
         "ms_per_frame_pipeline")
TARGETS: dict[str, dict[str, str]] = {
    "legs": {"mota": "median >= 0.90, worst decile >= 0.80", "idf1": "median >= 0.85",
             "det_ratio_II": ">= 0.964 from the first frame",
             "ms_per_frame_pipeline": "<= 2 at 60 people, 4 scanners, 30 Hz",
             "realtime_factor": ">= 15"},
    "dense": {"mota": "median >= 0.85, worst decile >= 0.80"},
    "bodies": {"mota": ">= 0.90", "idf1": ">= 0.85", "count_var_worst": "<= 0.15 per scanner",
               "realtime_factor": ">= 15"},
}


def _hypotheses(results: Path, tracks: str = "tracks.csv") -> tuple[Hypotheses, np.ndarray]:
    """A tracks file and the output frames (``fused`` rows of ``counts.csv``), as
    ``crowdscan evaluate`` reads them."""
    t = read_tracks_csv(results / tracks)
    counts = read_counts_csv(results / "counts.csv")
    fused = np.array([s == FUSED for s in counts.scanner], bool)
    return Hypotheses(t.time, t.track_id, t.x, t.y), counts.stamp_ns[fused] / 1e9


def _detection(results: Path, rec: Path) -> dict[str, Any]:
    rep = app.evaluate_detection(results / "detections.csv", rec / "gt.csv",
                                 DetectionEvalParams(start=0.0))
    s = rep.situation
    return {"det_ratio_I": s["I"]["ratio_mean"], "det_ratio_II": s["II"]["ratio_mean"],
            "det_pooled_I": s["I"]["ratio_pooled"], "det_pooled_II": s["II"]["ratio_pooled"]}


def _counting(results: Path, rec: Path) -> dict[str, Any]:
    rep = app.evaluate_count(results / "counts.csv", rec / "gt.csv", CountEvalParams(),
                             recording=rec / "recording.mcap")
    per = {k: v.as_dict() for k, v in rep.stats.items() if k != FUSED and v.rows}
    var = [v["var"] for v in per.values()]
    mae = [v["mean_abs"] for v in per.values()]
    return {"count_var": float(np.mean(var)) if var else None,
            "count_var_worst": max(var) if var else None,
            "count_mean_abs": float(np.mean(mae)) if mae else None,
            "count_mean_abs_worst": max(mae) if mae else None,
            "count_per_scanner": {k: {"var": v["var"], "mean_abs": v["mean_abs"],
                                      "rows": v["rows"]} for k, v in per.items()}}


def _tracking(rec: Path, scene: Scene, results: Path, cfg: Config, duration: float,
              tracks: str = "tracks.csv") -> dict[str, Any]:
    """The tracking measures of one tracks file of a results folder against ``rec/gt.csv``."""
    m = app.evaluate(cfg, results / tracks, rec / "gt.csv", counts=results / "counts.csv")
    gt = read_gt_csv(rec / "gt.csv")
    hyp, frames = _hypotheses(results, tracks)
    matches = frame_matches(hyp, gt, cfg.evaluation, frames)
    xy = np.array([[s.x, s.y] for s in scene.scanners])
    out: dict[str, Any] = {
        "mota": m.mota, "motp": m.motp, "idf1": m.idf1, "id_switches": m.id_switches,
        "false_positives": m.false_positives, "misses": m.misses,
        "fp_rate": m.false_positives / m.num_objects, "fn_rate": m.misses / m.num_objects,
        "switch_rate": m.id_switches / m.num_objects, "recall": m.recall,
        "precision": m.precision, "success_ratio": m.success_ratio,
        "failures": dict(m.failures), "gt_rows": m.num_objects,
        "breakdown": error_breakdown(matches, gt, xy, free=scene.obstacle_free)}
    if duration > LATE + 1.0:
        late = app.evaluate(cfg, results / tracks, rec / "gt.csv",
                            counts=results / "counts.csv", start=LATE)
        out |= {"mota_late": late.mota, "idf1_late": late.idf1}
    return out


def judge(rec: Path, scene: Scene, results: Path, cfg: Config, duration: float
          ) -> dict[str, Any]:
    """Every measure of one ``track`` results folder against ``rec/gt.csv``: the
    default (offline) ``tracks.csv``, and the causal tracker's ``tracks_causal.csv``
    when present under the same names with the suffix ``_causal``."""
    out: dict[str, Any] = {"association": cfg.pipeline.association,
                           **_tracking(rec, scene, results, cfg, duration)}
    if (results / "tracks_causal.csv").is_file():
        causal = _tracking(rec, scene, results, cfg, duration, "tracks_causal.csv")
        out |= {f"{k}{CAUSAL}": v for k, v in causal.items()}
    out |= _detection(results, rec) if scene.mode == "legs" else _counting(results, rec)
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in out.items()}


def track_and_judge(rec: Path, scene: Scene, association: str | None, duration: float,
                    base: Config | None = None, stages: bool = False) -> dict[str, Any]:
    """``crowdscan track`` on ``rec/recording.mcap`` with defaults (or ``base``), then
    every measure; ``stages`` (legs mode): also where each missed row was lost
    (:mod:`family_stages`; the probe's work inflates the times)."""
    cfg = (base or Config()).with_pipeline(mode=scene.mode)
    if association is not None:
        cfg = cfg.with_pipeline(association=association)
    results = rec / f"track-{cfg.pipeline.association}"
    probe = StageProbe(read_gt_csv(rec / "gt.csv")) if stages and scene.mode == "legs" else None
    s = app.track(cfg, rec / "recording.mcap", results, detections=scene.mode == "legs",
                  keep_causal=True, observers=() if probe is None else (probe,))
    out = {"frames": s.frames, "ms_per_frame_track": 1e3 * s.wall_s / max(s.frames, 1),
           "ms_per_frame_pipeline": 1e3 * s.pipeline_s / max(s.frames, 1),
           "realtime_factor": duration / s.wall_s if s.wall_s > 0 else None,
           **judge(rec, scene, results, cfg, duration)}
    if probe is not None:
        hyp, frames = _hypotheses(results)
        out["stages"] = stage_losses(probe, frame_matches(hyp, probe.gt, cfg.evaluation, frames))
    return out


def run_seed(seed: int, mode: str, *, duration: float, dense: bool = False,
             associations: Sequence[str | None] = (None,), out: Path,
             base: Config | None = None, stages: bool = False) -> dict[str, Any]:
    """One seed of the family: draw, simulate, write, track (per association), judge."""
    t0 = time.perf_counter()
    fam = random_scene(seed, mode, dense=dense)
    sim = run_scene(fam.scene, duration, seed)
    rec = out / f"{'dense' if dense else 'random'}-{mode}-{seed}"
    write_simulation(sim, rec)
    per_frame = np.bincount(np.unique(sim.gt.time, return_inverse=True)[1])
    t_sim = time.perf_counter() - t0
    runs = [track_and_judge(rec, fam.scene, a, duration, base, stages) for a in associations]
    return {"seed": seed, "mode": mode, "dense": dense, "drawn": fam.drawn.as_dict(),
            "people_max": int(per_frame.max()) if per_frame.size else 0,
            "people_at_start": int(per_frame[0]) if per_frame.size else 0,
            "people_mean": float(per_frame.mean()) if per_frame.size else 0.0,
            "simulate_s": round(t_sim, 2), "total_s": round(time.perf_counter() - t0, 2),
            "runs": runs}


def _stat(values: list[float], key: str) -> dict[str, Any]:
    v = np.array([x for x in values if x is not None and math.isfinite(x)], np.float64)
    if v.size == 0:
        return {"median": None, "worst_decile": None, "n": 0}
    worst = np.percentile(v, 10 if key in HIGHER else 90)
    return {"median": float(np.median(v)), "worst_decile": float(worst), "n": int(v.size)}


def _pooled(runs: list[dict[str, Any]], suffix: str = "") -> dict[str, Any]:
    """The failure classes summed over the runs (misses: rows, misses and rate per bin);
    ``suffix`` :data:`CAUSAL`: the causal tracker's."""
    misses: dict[str, dict[str, dict[str, Any]]] = {}
    fps = dict.fromkeys(("total", *FP_CLASSES), 0)
    sw = {"total": 0, "close_pair": 0, "elsewhere": 0}
    c_fail = dict.fromkeys(FAILURE_CLASSES, 0)
    for r in runs:
        b = r["breakdown" + suffix]
        for axis, bins in b["misses"].items():
            if axis == "total":
                continue
            for name, cell in bins.items():
                acc = misses.setdefault(axis, {}).setdefault(name, {"rows": 0, "misses": 0})
                acc["rows"] += cell["rows"]
                acc["misses"] += cell["misses"]
        for k in fps:
            fps[k] += b["false_positives"][k]
        for k in sw:
            sw[k] += b["id_switches"][k]
        for k in c_fail:
            c_fail[k] += r["failures" + suffix].get(k, 0)
    for bins in misses.values():
        for cell in bins.values():
            cell["rate"] = cell["misses"] / cell["rows"] if cell["rows"] else None
    return {"misses": misses, "false_positives": fps, "id_switches": sw,
            "c_failures": c_fail}


def summarise(seeds: list[dict[str, Any]]) -> dict[str, Any]:
    """Per mode (and association): median and worst decile of every number, pooled classes."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for s in seeds:
        for r in s["runs"]:
            name = f"{'dense-' if s['dense'] else ''}{s['mode']}/{r['association']}"
            groups.setdefault(name, []).append(r | {"_seed": s})
    out: dict[str, Any] = {}
    for name, runs in groups.items():
        keys = [k for k in (*HIGHER, *LOWER) if any(isinstance(r.get(k), (int, float))
                                                   for r in runs)]
        stats = {k: _stat([r.get(k) for r in runs], k) for k in keys}
        stats["people_max"] = _stat([r["_seed"]["people_max"] for r in runs], "people_max")
        kind = "dense" if name.startswith("dense") else name.split("/")[0]
        out[name] = {"seeds": [r["_seed"]["seed"] for r in runs], "metrics": stats,
                     "classes": _pooled(runs), "targets": TARGETS.get(kind, {})}
        if all("breakdown" + CAUSAL in r for r in runs):
            out[name]["classes" + CAUSAL] = _pooled(runs, CAUSAL)
        if any("stages" in r for r in runs):
            out[name]["stages"] = pooled_stages(runs)
    return out


def measure(seeds: list[int], modes: Sequence[str], *, duration: float = DURATION,
            dense: bool = False, associations: Sequence[str | None] = (None,),
            out: Path | None = None, base: Config | None = None,
            stages: bool = False) -> dict[str, Any]:
    """Every seed of every mode, and the summary; recordings kept only in ``out``."""
    work = Path(tempfile.mkdtemp(prefix="family-")) if out is None else out
    results = []
    try:
        for mode in modes:
            for seed in seeds:
                r = run_seed(seed, mode, duration=duration, dense=dense,
                             associations=associations, out=work, base=base, stages=stages)
                first = r["runs"][0]
                print(f"{mode} seed {seed}: {r['drawn']['scanners']} scanners, "
                      f"{r['people_max']} people max, MOTA {first['mota']:.3f}, IDF1 "
                      f"{first['idf1']:.3f} (causal {first.get('mota_causal', math.nan):.3f}"
                      f" / {first.get('idf1_causal', math.nan):.3f}) ({r['total_s']:.0f} s)",
                      file=sys.stderr, flush=True)
                results.append(r)
                if out is not None:     # kept as it comes: a cut run keeps its seeds
                    with (out / "seeds.jsonl").open("a") as f:
                        f.write(json.dumps(r, default=str) + "\n")
    finally:
        if out is None:
            shutil.rmtree(work, ignore_errors=True)
    return {"duration_s": duration, "dense": dense, "seeds": seeds, "modes": list(modes),
            "held_out": all(s >= 1000 for s in seeds), "summary": summarise(results),
            "per_seed": results}


def _fmt(v: Any) -> str:
    if v is None:
        return "–"
    return f"{v:.3f}" if abs(v) < 10 else f"{v:.0f}"


def table(report: dict[str, Any]) -> str:
    """The summary as a compact text table: medians, worst deciles, pooled classes."""
    lines = []
    for name, g in report["summary"].items():
        lines.append(f"== {name}: {len(g['seeds'])} seeds, {report['duration_s']:g} s each")
        for k, st in g["metrics"].items():
            target = g["targets"].get(k, "")
            lines.append(f"  {k:<22} median {_fmt(st['median']):>8}   worst decile "
                         f"{_fmt(st['worst_decile']):>8}   {target}")
        for suffix in ("", CAUSAL):
            c = g.get("classes" + suffix)
            if c is None:
                continue
            lines.append(f"  -- failure classes{' (causal)' if suffix else ''}")
            for axis, bins in c["misses"].items():
                cells = "  ".join(f"{b}: {_fmt(v['rate'])} of {v['rows']}"
                                  for b, v in bins.items())
                lines.append(f"  miss rate {axis:<11} {cells}")
            lines.append("  false positives       " + "  ".join(
                f"{k} {v}" for k, v in c["false_positives"].items()))
            lines.append("  id switches           " + "  ".join(
                f"{k} {v}" for k, v in c["id_switches"].items()))
            lines.append("  [C] failures          " + "  ".join(
                f"{k} {v}" for k, v in c["c_failures"].items()))
        for returns, cell in g.get("stages", {}).items():
            lines.append(f"  stages, returns {returns:<7} " + "  ".join(
                f"{k} {v}" for k, v in cell.items()))
    return "\n".join(lines)


def run() -> dict[str, Any]:
    """``make bench``: the held-out report (:data:`BENCH`), both modes and the dense legs."""
    seeds, dense_seeds = family_seeds(BENCH["seeds"]), family_seeds(BENCH["dense_seeds"])
    main_report = measure(seeds, MODES, duration=BENCH["duration"])
    dense_report = measure(dense_seeds, ("legs",), duration=BENCH["duration"], dense=True)
    return {"family": {k: v for k, v in main_report.items() if k != "per_seed"},
            "dense": {k: v for k, v in dense_report.items() if k != "per_seed"},
            "per_seed": [{"seed": r["seed"], "mode": r["mode"], "dense": r["dense"],
                          "people_max": r["people_max"],
                          **{k: r["runs"][0].get(k) for k in (
                              "mota", "idf1", "id_switches", "mota_causal", "idf1_causal",
                              "id_switches_causal")}}
                         for r in main_report["per_seed"] + dense_report["per_seed"]]}


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default=HELD_OUT,
                        help="e.g. 1000-1019 (held out) or 1-10 (tuning); N, N-M, comma lists")
    parser.add_argument("--mode", choices=("legs", "bodies", "both"), default="both")
    parser.add_argument("--duration", type=float, default=DURATION, help="seconds per seed")
    parser.add_argument("--association", default=None,
                        help="rbmcdaf, independent or both comma-separated (default: the "
                             "configuration's default)")
    parser.add_argument("--dense", action="store_true",
                        help="the dense sub-family: 4 corner scanners, 0.3-0.4 people/m²")
    parser.add_argument("--out", type=Path, default=None, help="keep recordings and results")
    parser.add_argument("--table", action="store_true", help="print a text table, not JSON")
    parser.add_argument("--config", type=Path, default=None,
                        help="a config.toml instead of the defaults (e.g. one key changed)")
    parser.add_argument("--stages", action="store_true",
                        help="legs: where each missed row was lost (foreground, detector, "
                             "births, confirmation; family_stages.py)")
    args = parser.parse_args(argv)
    assoc: list[str | None] = ([None] if args.association is None
                               else [a.strip() for a in args.association.split(",")])
    modes = MODES if args.mode == "both" else (args.mode,)
    report = measure(family_seeds(args.seeds), modes, duration=args.duration,
                     dense=args.dense, associations=assoc, out=args.out,
                     base=None if args.config is None else Config.load(args.config),
                     stages=args.stages)
    text = json.dumps(report, indent=1, default=str)
    if args.out is not None:
        (args.out / "family.json").write_text(text + "\n")
    print(table(report) if args.table else text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
