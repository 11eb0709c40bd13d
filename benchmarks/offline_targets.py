"""Causal vs offline tracking against issue 18's targets, on presets, scenes and family seeds.

For every run: the scene is simulated (``crowdscan simulate``), ``crowdscan
track`` runs on ``recording.mcap`` with the defaults (no ``--learn``: the
whole-recording first pass) and ``--keep-causal`` (:func:`crowdscan.app.track`),
and both ``tracks_causal.csv`` and ``tracks.csv`` are scored against ``gt.csv``
(:func:`crowdscan.app.evaluate`: MOTA, IDF1, HOTA, ID switches, FP, FN, [C]
success) with the failure classes of each
(:func:`crowdscan.evaluation.breakdown.error_breakdown`).  The causal run also
keeps its rows (``causal_rows.npz``) and the offline stage's input
(``offline_rows.npz``: with the tentative rows of ``[pipeline]
tentative_history``, as ``crowdscan track`` gives it), so that the stage
can be re-run with other ``[tracking.offline]`` parameters without the
pipeline (``--offline-config``, for tuning on seeds that are not reported).

Runs are ``NAME:SEED``: a preset (``hall``, ``corridor``, ``lab``, ``crowd``),
``random-legs`` / ``random-bodies`` (the randomised family), ``pairs`` (the
shoulder-to-shoulder scene, :data:`PAIRS`) or a scene TOML path::

    python benchmarks/offline_targets.py hall:1 corridor:1 lab:1 crowd:1 --duration 60
    python benchmarks/offline_targets.py pairs:1 --duration 120
    python benchmarks/offline_targets.py hall:2 random-legs:5 --offline-config try.toml

The folders go to ``--out`` (default ``/tmp/offline-targets``); a run whose
``offline_rows.npz`` is there is not simulated or tracked again.  JSON on
stdout, one object per run; progress on stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
import tomllib
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from crowdscan import app
from crowdscan.app.tracking import with_history
from crowdscan.config import Config
from crowdscan.evaluation.breakdown import error_breakdown
from crowdscan.evaluation.tracking import (
    Hypotheses,
    TrackingMetrics,
    evaluate_tracking,
    frame_matches,
)
from crowdscan.io.groundtruth import read_gt_csv
from crowdscan.pipeline import Pipeline
from crowdscan.simulation import run_scene, write_simulation
from crowdscan.simulation.scene import load_scene
from crowdscan.simulation.walkers import SocialForceParams
from crowdscan.tracking.offline import CausalRows, OfflineParams, TrackletCollector, run_offline
from crowdscan.types import StepResult

_FIELDS = ("stamp_ns", "frame", "track_id", "mean", "cov", "existence")


def _save_rows(rows: CausalRows, path: Path) -> None:
    np.savez(path, **{f: getattr(rows, f) for f in _FIELDS})


def _load_rows(path: Path) -> CausalRows:
    with np.load(path) as z:
        return CausalRows(*(z[f] for f in _FIELDS))


PAIRS = Path(__file__).parent / "scenes" / "pairs.toml"
"""Bodies mode, two corner scanners, 5 people mostly in pairs who stand shoulder to shoulder."""
PAIRS_SOCIAL = SocialForceParams(slot_spacing=0.4)
"""Group slots 0.4 m apart: with the bodies' repulsion, pairs stand 0.50–0.58 m apart
(centre to centre, 5th–95th percentile; the default 0.6 m gives 0.57–0.69 m)."""


def _simulate(name: str, seed: int, duration: float, rec: Path) -> None:
    if name == "pairs":
        write_simulation(run_scene(load_scene(PAIRS), duration, seed, social=PAIRS_SOCIAL), rec)
    elif name.startswith("random-"):
        app.simulate("random", rec, duration=duration, seed=seed, mode=name[7:])
    elif name.endswith(".toml"):
        app.simulate("scene", rec, duration=duration, seed=seed, scene=name)
    else:
        app.simulate(name, rec, duration=duration, seed=seed)


def causal_run(name: str, seed: int, duration: float, out: Path) -> Path:
    """Simulate and track one run (once: kept in ``out``); the run's folder."""
    folder = out / f"{Path(name).stem}-{seed}-{duration:g}s"
    if (folder / "offline_rows.npz").exists():
        return folder
    rec = folder / "rec"
    if not (rec / "recording.mcap").exists():
        _simulate(name, seed, duration, rec)
    mode = load_scene(rec / "scene.toml").mode
    collector, tentative = TrackletCollector(), TrackletCollector()
    cfg = Config().with_pipeline(mode=mode)

    def keep(pipe: Pipeline, res: StepResult) -> None:
        collector.add(res.frame.stamp_ns, res.tracks)
        if cfg.pipeline.tentative_history:
            tentative.add(res.frame.stamp_ns, pipe.tracker.estimates(tentative=True))

    s = app.track(cfg, rec / "recording.mcap", folder / "track", keep_causal=True,
                  observers=(keep,))
    rows = collector.rows()
    _save_rows(rows, folder / "causal_rows.npz")
    # the offline stage's input as ``crowdscan track`` gives it (``tentative_history``)
    _save_rows(with_history(rows, tentative.rows()) if cfg.pipeline.tentative_history
               else rows, folder / "offline_rows.npz")
    (folder / "timing.json").write_text(json.dumps({
        "pipeline_s": s.pipeline_s, "wall_s": s.wall_s, "frames": s.frames,
        "offline_s": s.offline.seconds if s.offline else None}))
    return folder


def _metrics(m: TrackingMetrics) -> dict[str, Any]:
    return {"mota": round(m.mota, 6), "idf1": round(m.idf1, 6), "hota": round(m.hota, 6),
            "id_switches": m.id_switches, "false_positives": m.false_positives,
            "misses": m.misses, "success": round(m.success_ratio, 6),
            "failures": dict(m.failures)}


VISIT_GAP = 3.0
"""``--visit-gap`` of the per-visit scores (``*_visit``): a person out of the scene for
longer than the stitching horizon (``max_gap``) comes back as a new identity."""


def score(folder: Path, params: OfflineParams | None, breakdown: bool) -> dict[str, Any]:
    """Causal and offline metrics of one run (the offline stage re-run with ``params``)."""
    rec = folder / "rec"
    cfg = Config()
    per_visit = replace(cfg.evaluation, visit_gap=VISIT_GAP)
    gt = read_gt_csv(rec / "gt.csv")
    rows = _load_rows(folder / "causal_rows.npz")
    frames = rows.stamp_ns / 1e9
    causal_hyp = Hypotheses(frames[rows.frame], rows.track_id, rows.mean[:, 0],
                            rows.mean[:, 1])
    motion = cfg.tracker.motion
    res = run_offline(_load_rows(folder / "offline_rows.npz"), params or cfg.offline, motion.q,
                      motion.backward_tolerance)
    t = res.tracks
    off_hyp = Hypotheses(t.time, t.track_id, t.x, t.y)
    out: dict[str, Any] = {"run": folder.name}
    scene = load_scene(rec / "scene.toml")
    xy = np.array([[s.x, s.y] for s in scene.scanners])
    for kind, hyp in (("causal", causal_hyp), ("offline", off_hyp)):
        out[kind] = _metrics(evaluate_tracking(hyp, gt, cfg.evaluation, frames))
        v = evaluate_tracking(hyp, gt, per_visit, frames)
        out[kind] |= {"idf1_visit": round(v.idf1, 6), "id_switches_visit": v.id_switches,
                      "success_visit": round(v.success_ratio, 6)}
        if breakdown:
            b = error_breakdown(frame_matches(hyp, gt, cfg.evaluation, frames), gt, xy,
                                free=scene.obstacle_free)
            out[kind]["breakdown"] = {"false_positives": b["false_positives"],
                                      "id_switches": b["id_switches"],
                                      "misses": b["misses"]["total"]}
    out["stats"] = {k: v for k, v in vars(res.stats).items()}
    timing = json.loads((folder / "timing.json").read_text())
    out["stage_share"] = round(res.stats.seconds / max(timing["pipeline_s"], 1e-9), 4)
    out["pipeline_s"] = round(timing["pipeline_s"], 2)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="+", help="NAME:SEED (preset, random-legs, scene.toml)")
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--out", type=Path, default=Path("/tmp/offline-targets"))
    ap.add_argument("--offline-config", type=Path,
                    help="TOML of [tracking.offline] parameters to score the stage with")
    ap.add_argument("--breakdown", action="store_true", help="add the failure classes")
    args = ap.parse_args(argv)
    params = None
    if args.offline_config is not None:
        table = tomllib.loads(args.offline_config.read_text())
        params = replace(OfflineParams(), **table.get("tracking", {}).get("offline", table))
    for spec in args.runs:
        name, _, seed = spec.rpartition(":")
        print(f"{spec} ...", file=sys.stderr, flush=True)
        folder = causal_run(name, int(seed), args.duration, args.out)
        print(json.dumps(score(folder, params, args.breakdown)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
