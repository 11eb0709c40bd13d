"""``crowdscan detect`` and ``crowdscan evaluate-detection`` (the "legs" detectors)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import click

from crowdscan.cli.base import handle_errors, main


def _configs(config: Path | None, background: str) -> tuple[Any, Any, Any]:
    """(background params, AccumulationParams, ClusteringParams) from a TOML file."""
    from crowdscan.background import background_params
    from crowdscan.legs import AccumulationParams, ClusteringParams
    from crowdscan.params import params_from_dict
    from crowdscan.tomlio import load_toml

    table = load_toml(config) if config is not None else {}
    bg = background_params(background, table)
    legs = table.get("legs", {})
    acc = params_from_dict(AccumulationParams, legs.get("accumulation", {}), "legs.accumulation")
    clu = params_from_dict(ClusteringParams, legs.get("clustering", {}), "legs.clustering")
    return bg, acc, clu


@main.command()
@handle_errors
@click.argument("recording", type=click.Path(path_type=Path))
@click.option("--out", "out", type=click.Path(path_type=Path), required=True,
              help="Output folder: detections.csv and config.toml.")
@click.option("--detector", type=click.Choice(["accumulation", "clustering"]),
              default="accumulation", show_default=True,
              help="Accumulated distribution ([C] §4.2) or single-frame clustering (§4.1).")
@click.option("--scanners", "scanners_toml", type=click.Path(path_type=Path), default=None,
              help="Scanner poses TOML (default: the recording's /tf_static).")
@click.option("--background", type=click.Choice(["reference", "occupancy"]),
              default="reference", show_default=True, help="Static/dynamic separation.")
@click.option("--learn", "learn", type=click.Path(path_type=Path), default=None,
              help="Learn the reference background from this (empty) recording instead of "
                   "the first learn_time seconds.")
@click.option("--config", type=click.Path(path_type=Path), default=None,
              help="TOML with [legs.accumulation], [legs.clustering], [background.<method>].")
def detect(recording: Path, out: Path, detector: str, scanners_toml: Path | None,
           background: str, learn: Path | None, config: Path | None) -> None:
    """Detect feet (or clusters) in every frame; write detections.csv."""
    from rich.console import Console
    from rich.progress import Progress

    from crowdscan.background import learn_from_recording, make_background
    from crowdscan.errors import InputError
    from crowdscan.io.atomic import atomic_write, ensure_dir
    from crowdscan.io.detections import write_detections_csv
    from crowdscan.io.rosbag import open_recording
    from crowdscan.legs import Accumulator, cluster_points
    from crowdscan.params import params_to_dict
    from crowdscan.tomlio import dumps_toml
    from crowdscan.types import Detections
    from crowdscan.worldpoints import world_points

    bg_params, acc_params, clu_params = _configs(config, background)
    if learn is not None and background != "reference":
        raise InputError(f"{learn}: --learn is for --background reference only")
    ensure_dir(out)
    results: list[Detections] = []
    with open_recording(recording, scanners_toml=scanners_toml) as rec:
        model = make_background(background, rec.scanners, bg_params)  # type: ignore[arg-type]
        if learn is not None:
            learn_from_recording(model, learn, rec.scanners)
        index = {s.name: i for i, s in enumerate(rec.scanners)}
        acc = Accumulator(acc_params)
        n_frames = 0
        with Progress(transient=True, console=Console(stderr=True)) as progress:
            task = progress.add_task("detect", total=sum(rec.counts.values()) or None)
            for frame in rec.frames():
                masks = [model.foreground(scan) for scan in frame.scans]
                points = world_points(frame, masks, index)
                if detector == "accumulation":
                    results.append(acc.step(points, frame.stamp_ns))
                else:
                    results.append(cluster_points(points, frame.stamp_ns, clu_params))
                n_frames += 1
                progress.update(task, advance=len(frame.scans))
        effective: dict[str, Any] = {
            "recording": str(recording), "detector": detector,
            "learn": str(learn) if learn is not None else "",
            "frames": n_frames,
            "background": {background: params_to_dict(bg_params)},
            "legs": {"accumulation": params_to_dict(acc_params),
                     "clustering": params_to_dict(clu_params)},
        }
        write_detections_csv(out / "detections.csv", results)
        atomic_write(out / "config.toml", dumps_toml(effective))
    n_det = sum(len(d) for d in results)
    n_new = sum(int(d.new.sum()) for d in results)
    click.echo(f"{out / 'detections.csv'}: {n_frames} frames, {n_det} detections "
               f"({n_new} new) by {detector}")


@main.command("evaluate-detection")
@handle_errors
@click.argument("detections", type=click.Path(path_type=Path))
@click.argument("gt", type=click.Path(path_type=Path))
@click.option("--radius", type=float, default=None,
              help="Match radius to a foot, metres [default: 0.15].")
@click.option("--every", type=int, default=None, help="Sample every N frames [default: 50].")
@click.option("--start", type=float, default=None,
              help="Skip the first seconds (warm-up) [default: 1 s after the first detection].")
@click.option("--margin", type=float, default=None,
              help="Shrink of the scanners' hull for situation II, metres [default: 2].")
@click.option("--scanners", "scanners_toml", type=click.Path(path_type=Path), default=None,
              help="Scanner poses TOML for the central area (default: scanners.toml beside "
                   "GT, if any).")
@click.option("--json", "as_json", is_flag=True, help="Print the full report as JSON.")
def evaluate_detection(detections: Path, gt: Path, radius: float | None, every: int | None,
                       start: float | None, margin: float | None, scanners_toml: Path | None,
                       as_json: bool) -> None:
    """[C] §5's detection ratios (situations I and II), late and noisy detections."""
    import numpy as np

    from crowdscan.evaluation.detection import (
        DetectionEvalParams,
        evaluate_detection,
        format_report,
    )
    from crowdscan.io.detections import read_detections_csv
    from crowdscan.io.groundtruth import read_gt_csv
    from crowdscan.io.scanners import load_scanners_toml

    kwargs: dict[str, Any] = {k: v for k, v in (("radius", radius), ("every", every),
                                                ("start", start), ("margin", margin))
                              if v is not None}
    params = DetectionEvalParams(**kwargs)
    table = read_gt_csv(gt)
    if scanners_toml is None and (gt.parent / "scanners.toml").is_file():
        scanners_toml = gt.parent / "scanners.toml"
    scanners_xy = None
    if scanners_toml is not None:
        _, poses = load_scanners_toml(scanners_toml)
        scanners_xy = np.array([[p.x, p.y] for p in poses.values()])
    dets = read_detections_csv(detections)
    report = evaluate_detection(dets, table, params, scanners_xy=scanners_xy,
                                source=str(detections))
    if as_json:
        click.echo(json.dumps(report.as_dict(), indent=2))
    else:
        click.echo(format_report(report))
