"""``crowdscan track`` (recording → tracks.csv, counts.csv, config.toml), ``crowdscan evaluate``."""

from __future__ import annotations

import json
import math
from pathlib import Path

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
@click.option("--background", type=click.Choice(["reference", "occupancy", "none"]),
              default=None,
              help="Static/dynamic separation (default: [pipeline] background, else "
                   "reference; none: every return, for a moving platform).")
@click.option("--platform", type=click.Choice(["auto", "fixed", "moving"]), default=None,
              help="Fixed scanners or a moving platform (background none, segments "
                   "detector); default: [pipeline] platform, else auto = as the recording "
                   "says (crowdscan info).")
@click.option("--association", type=click.Choice(["independent", "rbmcdaf"]), default=None,
              help="Data association: rbmcdaf = joint RBMC-DAF for people walking close, "
                   "independent MAP elsewhere ([C] §6.3); independent = [C] §6.2 only. "
                   "Default: [pipeline] association of --config when it sets one, else "
                   "rbmcdaf.")
@click.option("--learn", "learn", type=click.Path(path_type=Path), default=None,
              help="Learn the reference background from this (empty) recording of the same "
                   "scanners instead of from the recording itself.")
@click.option("--no-first-pass", "no_first_pass", is_flag=True,
              help="Without --learn: process the file as a live stream (background learned "
                   "from its first second on) instead of learning it from the whole "
                   "recording first ([pipeline] first_pass = false).")
@click.option("--detections", "detections", is_flag=True,
              help="Also write every frame's detections as detections.csv.")
@click.option("--timings", "timings", is_flag=True,
              help="Also write timings.json: each stage's wall time per frame (ms).")
@click.option("--fused-count", "fused_count", type=click.Choice(["tracks", "fusion"]),
              default="tracks", show_default=True,
              help="Bodies mode: the 'fused' rows of counts.csv hold the number of confirmed "
                   "tracks, or [R]'s fused count (as the demo writes them).")
@click.option("--causal", "causal", is_flag=True,
              help="Write the causal tracker's output only: what it knew at each frame "
                   "(no stitching, smoothing or gap filling; [tracking.offline] "
                   "enabled = false).")
@click.option("--fixed-frame", "fixed_frame", default=None,
              help="Place the scans in this frame by the recording's /tf chain at each "
                   "scan's stamp (default: the tf root, when /tf moves a scanner).")
@click.option("--keep-causal", "keep_causal", is_flag=True,
              help="With the offline stage, also write the causal tracker's rows as "
                   "tracks_causal.csv.")
def track(recording: Path, out: Path, mode: str | None, scanners_toml: Path | None,
          config: Path | None, background: str | None, platform: str | None,
          association: str | None,
          learn: Path | None, no_first_pass: bool, detections: bool, timings: bool,
          fused_count: str, causal: bool, keep_causal: bool, fixed_frame: str | None) -> None:
    """Track every person in RECORDING; write tracks.csv, counts.csv and config.toml."""
    from crowdscan.app.tracking import track as run_track
    from crowdscan.cli.base import load_config, progress_bar

    cfg = load_config(config, mode=mode, background=background, association=association,
                      first_pass=False if no_first_pass else None, platform=platform)
    if causal:
        cfg = cfg.with_section("offline", enabled=False)
    with progress_bar() as progress:
        s = run_track(cfg, recording, out, scanners_toml=scanners_toml, learn=learn,
                      detections=detections, timings=timings,
                      fused_count=fused_count,  # type: ignore[arg-type]
                      keep_causal=keep_causal and not causal, progress=progress,
                      fixed_frame=fixed_frame)
    rate = f", {s.ms_per_frame:.1f} ms/frame" if s.frames else ""
    what = (f"{s.track_ids} people from {s.causal_ids} causal tracks" if s.offline is not None
            else f"{s.track_ids} tracks")
    click.echo(f"{s.frames} frames, {what} ({s.mode} mode){rate} → {s.out_dir}", err=True)


@main.command()
@handle_errors
@click.argument("tracks", type=click.Path(path_type=Path))
@click.argument("gt", type=click.Path(path_type=Path))
@click.option("--max-dist", type=float, default=None,
              help="Largest person–track distance that is a match, metres "
                   "[default: [evaluation] max_dist of --config, else 0.5].")
@click.option("--counts", "counts", type=click.Path(path_type=Path), default=None,
              help="counts.csv of the run: its 'fused' rows give every output frame time "
                   "(default: counts.csv beside TRACKS when present).")
@click.option("--start", type=float, default=0.0, show_default=True,
              help="Ignore ground truth earlier than this many seconds after its first "
                   "time (e.g. a background learning window).")
@click.option("--visit-gap", type=float, default=None,
              help="A person absent from GT for longer than this many seconds comes back as a "
                   "new identity (one identity per visit) [default: [evaluation] visit_gap, "
                   "else 0 = never].")
@click.option("--json", "as_json", is_flag=True, help="Print the metrics as JSON.")
@click.option("--config", type=click.Path(path_type=Path), default=None,
              help="Configuration TOML: its [evaluation] table (e.g. the run's config.toml).")
@click.option("--protocol", type=click.Choice(["crowdscan", "leg_tracker"]),
              default="crowdscan", show_default=True,
              help="leg_tracker: score as leg_tracker's clear_mot.py (one frame per scan, "
                   "0.75 m; GT may be a recording with /ground_truth_people_tracks).")
@click.option("--topic", default=None,
              help="leg_tracker protocol: the scanner whose scans are the frames "
                   "(default: the recording's only one).")
@click.option("--gt-topic", default="/ground_truth_people_tracks", show_default=True,
              help="leg_tracker protocol: the labels' topic in the recording.")
@click.option("--scanners", "scanners_toml", type=click.Path(path_type=Path), default=None,
              help="leg_tracker protocol: scanner poses TOML, as given to track.")
@click.option("--fixed-frame", "fixed_frame", default=None,
              help="leg_tracker protocol: the tracks' frame where /tf moves the scanner, "
                   "as given to track.")
def evaluate(tracks: Path, gt: Path, max_dist: float | None, counts: Path | None, start: float,
             visit_gap: float | None, as_json: bool, config: Path | None, protocol: str,
             topic: str | None, gt_topic: str, scanners_toml: Path | None,
             fixed_frame: str | None) -> None:
    """Compare TRACKS (tracks.csv) with GT (gt.csv): CLEAR-MOT, IDF1, HOTA, [C] success.

    With --protocol leg_tracker, GT may be a recording with labels (either
    argument order: the one not ending in .csv is the recording).
    """
    from crowdscan.app.evaluation import evaluate as run_evaluate
    from crowdscan.cli.base import load_config

    if protocol == "leg_tracker":
        unused = [name for name, given in (("--counts", counts is not None),
                                           ("--start", start != 0.0),
                                           ("--visit-gap", visit_gap is not None),
                                           ("--config", config is not None)) if given]
        if unused:
            raise click.UsageError(f"{', '.join(unused)}: not part of --protocol leg_tracker")
        _leg_tracker(tracks, gt, max_dist, topic, gt_topic, scanners_toml, fixed_frame,
                     as_json)
        return
    only = [name for name, given in (("--topic", topic is not None),
                                     ("--gt-topic", gt_topic != "/ground_truth_people_tracks"),
                                     ("--scanners", scanners_toml is not None),
                                     ("--fixed-frame", fixed_frame is not None)) if given]
    if only:
        raise click.UsageError(f"{', '.join(only)}: for --protocol leg_tracker only")
    cfg = load_config(config)
    if max_dist is not None:
        cfg = cfg.with_section("evaluation", max_dist=max_dist)
    if visit_gap is not None:
        cfg = cfg.with_section("evaluation", visit_gap=visit_gap)
    m = run_evaluate(cfg, tracks, gt, counts=counts, start=start)
    d = m.as_dict()
    if as_json:
        click.echo(json.dumps(d, indent=2))
        return
    click.echo(f"MOTA {m.mota:.3f}   MOTP {m.motp:.3f} m   IDF1 {m.idf1:.3f}")
    click.echo(f"HOTA {m.hota:.3f}   DetA {m.deta:.3f}   AssA {m.assa:.3f}   LocA {m.loca:.3f}")
    click.echo(f"ID switches {m.id_switches}   FP {m.false_positives}   FN {m.misses}   "
               f"matches {m.matches} of {m.num_objects} ({m.num_frames} frames)")
    click.echo(f"mostly tracked {m.mostly_tracked}   partially {m.partially_tracked}   "
               f"mostly lost {m.mostly_lost}")
    ratio = "n/a" if d["success_ratio"] is None else f"{100 * m.success_ratio:.2f} %"
    click.echo(f"[C] success ratio {ratio} ({m.successful} of {m.trajectories} trajectories)")
    click.echo("failures: " + ", ".join(f"{k} {v}" for k, v in m.failures.items()))


def _leg_tracker(tracks: Path, gt: Path, max_dist: float | None, topic: str | None,
                 gt_topic: str, scanners_toml: Path | None, fixed_frame: str | None,
                 as_json: bool) -> None:
    """``evaluate --protocol leg_tracker``: print the peer's counts."""
    from crowdscan.app.legtracker import evaluate_leg_tracker
    from crowdscan.evaluation.legtracker import MATCH_THRESHOLD

    if tracks.suffix.lower() != ".csv" and gt.suffix.lower() == ".csv":
        tracks, gt = gt, tracks   # RECORDING TRACKS: the recording is recognisable
    m = evaluate_leg_tracker(gt, tracks, topic=topic, gt_topic=gt_topic,
                             max_dist=MATCH_THRESHOLD if max_dist is None else max_dist,
                             scanners_toml=scanners_toml, fixed_frame=fixed_frame)
    if as_json:
        click.echo(json.dumps(m.as_dict(), indent=2))
        return
    click.echo(f"valid {m.valid}   ID switches {m.id_switches}   misses {m.misses}   "
               f"FP {m.false_positives}   MOTA {m.mota:.3f}   MOTP {m.motp:.3f} m   "
               f"({m.objects} objects, {m.frames} frames)")
    if not math.isnan(m.mota_seen):
        click.echo(f"FP on unseen people {m.on_unseen}   MOTA with them not false "
                   f"{m.mota_seen:.3f}")
