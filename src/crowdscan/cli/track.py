"""``crowdscan track`` (recording → tracks.csv, counts.csv, config.toml), ``crowdscan evaluate``."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import click

from crowdscan.cli.base import handle_errors, main


@main.command()
@handle_errors
@click.argument("recording", type=click.Path(path_type=Path))
@click.option("--out", "out", type=click.Path(path_type=Path), required=True,
              help="Output folder: tracks.csv, counts.csv, config.toml.")
@click.option("--mode", type=click.Choice(["legs", "bodies"]), default=None,
              help="legs: ankle-height scanners, stance-foot detector ([C]); bodies: "
                   "waist-height scanners, fuzzy segments + fusion ([R]). "
                   "Default: [pipeline] mode of --config, else legs.")
@click.option("--scanners", "scanners_toml", type=click.Path(path_type=Path), default=None,
              help="Scanner poses TOML (default: the recording's /tf_static, or identity "
                   "for one scanner).")
@click.option("--config", type=click.Path(path_type=Path), default=None,
              help="Configuration TOML (see docs/cli.md; unknown keys are errors).")
@click.option("--background", type=click.Choice(["reference", "occupancy"]), default=None,
              help="Static/dynamic separation (default: [pipeline] background, else "
                   "reference).")
@click.option("--association", type=click.Choice(["independent", "rbmcdaf"]), default=None,
              help="Data association: rbmcdaf = joint RBMC-DAF for people walking close, "
                   "independent MAP elsewhere ([C] §6.3); independent = [C] §6.2 only. "
                   "Default: [pipeline] association of --config when it sets one, else "
                   "rbmcdaf.")
@click.option("--learn", "learn", type=click.Path(path_type=Path), default=None,
              help="Learn the reference background from this (empty) recording of the same "
                   "scanners instead of the first learn_time seconds.")
def track(recording: Path, out: Path, mode: str | None, scanners_toml: Path | None,
          config: Path | None, background: str | None, association: str | None,
          learn: Path | None) -> None:
    """Track every person in RECORDING; write tracks.csv, counts.csv and config.toml."""
    from rich.console import Console
    from rich.progress import Progress

    from crowdscan.background import learn_from_recording
    from crowdscan.config import Config
    from crowdscan.io.atomic import ensure_dir
    from crowdscan.io.results import FUSED, CountsWriter, TracksWriter, write_config_toml
    from crowdscan.io.rosbag import open_recording
    from crowdscan.pipeline import Pipeline

    cfg = Config.load(config) if config is not None else Config()
    changes: dict[str, Any] = {}
    if mode is not None:
        changes["mode"] = mode
    if background is not None:
        changes["background"] = background
    if association is not None:
        changes["association"] = association
    if changes:
        cfg = cfg.with_pipeline(**changes)
    out_dir = ensure_dir(out)
    n_frames = 0
    ids: set[int] = set()
    t_start = time.perf_counter()
    with open_recording(recording, scanners_toml=scanners_toml) as rec:
        pipe = Pipeline.from_config(cfg, rec.scanners)
        if learn is not None:
            learn_from_recording(pipe.background, learn, rec.scanners)
        bodies = cfg.pipeline.mode == "bodies"
        with (TracksWriter(out_dir / "tracks.csv") as tw,
              CountsWriter(out_dir / "counts.csv") as cw,
              Progress(transient=True, console=Console(stderr=True)) as progress):
            task = progress.add_task("track", total=sum(rec.counts.values()) or None)
            for res in pipe.run(rec):
                stamp = res.frame.stamp_ns
                tw.write_estimates(stamp, res.tracks)
                cw.write_count(stamp, FUSED, float(len(res.tracks)))
                if bodies:
                    for scan in res.frame.scans:
                        got = pipe.scanner_counts.get(scan.scanner.name)
                        if got is not None and got[0] == scan.stamp_ns:
                            cw.write_count(scan.stamp_ns, scan.scanner.name, got[1])
                ids.update(t.id for t in res.tracks)
                n_frames += 1
                progress.update(task, advance=len(res.frame.scans))
    write_config_toml(out_dir, cfg.to_dict())
    elapsed = time.perf_counter() - t_start
    rate = f", {1000 * elapsed / n_frames:.1f} ms/frame" if n_frames else ""
    click.echo(f"{n_frames} frames, {len(ids)} tracks ({cfg.pipeline.mode} mode){rate} "
               f"→ {out_dir}", err=True)


@main.command()
@handle_errors
@click.argument("tracks", type=click.Path(path_type=Path))
@click.argument("gt", type=click.Path(path_type=Path))
@click.option("--max-dist", type=float, default=0.5, show_default=True,
              help="Largest person–track distance that is a match, metres.")
@click.option("--counts", "counts", type=click.Path(path_type=Path), default=None,
              help="counts.csv of the run: its 'fused' rows give every output frame time "
                   "(default: counts.csv beside TRACKS when present).")
@click.option("--start", type=float, default=0.0, show_default=True,
              help="Ignore ground truth earlier than this many seconds after its first "
                   "time (e.g. a background learning window).")
@click.option("--json", "as_json", is_flag=True, help="Print the metrics as JSON.")
def evaluate(tracks: Path, gt: Path, max_dist: float, counts: Path | None, start: float,
             as_json: bool) -> None:
    """Compare TRACKS (tracks.csv) with GT (gt.csv: time,person_id,x,y): CLEAR-MOT, IDF1, [C]."""
    import numpy as np

    from crowdscan.errors import InputError
    from crowdscan.evaluation.tracking import EvaluationParams, Hypotheses, evaluate_tracking
    from crowdscan.io.groundtruth import read_gt_csv
    from crowdscan.io.results import FUSED, read_counts_csv, read_tracks_csv

    if start < 0 or not np.isfinite(start):
        raise InputError(f"--start {start}: must be >= 0")
    params = EvaluationParams(max_dist=max_dist)
    table = read_tracks_csv(tracks)
    hyp = Hypotheses(table.time, table.track_id, table.x, table.y)
    truth = read_gt_csv(gt)
    if len(truth) == 0:
        raise InputError(f"{gt}: no rows")
    if start > 0:
        truth = truth.select(np.flatnonzero(truth.time >= truth.time.min() + start))
        if len(truth) == 0:
            raise InputError(f"{gt}: no rows after --start {start}")
    counts_path = counts if counts is not None else tracks.with_name("counts.csv")
    frame_times = None
    if counts is not None or counts_path.exists():
        ct = read_counts_csv(counts_path)
        fused = np.array([s == FUSED for s in ct.scanner], dtype=bool)
        if fused.any():
            frame_times = ct.stamp_ns[fused] / 1e9
    m = evaluate_tracking(hyp, truth, params, frame_times)
    if as_json:
        click.echo(json.dumps(m.as_dict(), indent=2))
        return
    d = m.as_dict()
    click.echo(f"MOTA {m.mota:.3f}   MOTP {m.motp:.3f} m   IDF1 {m.idf1:.3f}")
    click.echo(f"ID switches {m.id_switches}   FP {m.false_positives}   FN {m.misses}   "
               f"matches {m.matches} of {m.num_objects} ({m.num_frames} frames)")
    click.echo(f"mostly tracked {m.mostly_tracked}   partially {m.partially_tracked}   "
               f"mostly lost {m.mostly_lost}")
    ratio = "n/a" if d["success_ratio"] is None else f"{100 * m.success_ratio:.2f} %"
    click.echo(f"[C] success ratio {ratio} ({m.successful} of {m.trajectories} trajectories)")
    click.echo("failures: " + ", ".join(f"{k} {v}" for k, v in m.failures.items()))
