"""``crowdscan detect`` and ``crowdscan evaluate-detection`` (the "legs" detectors)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import click

from crowdscan.cli.base import handle_errors, main


@main.command()
@handle_errors
@click.argument("recording", type=click.Path(path_type=Path))
@click.option("--out", "out", type=click.Path(path_type=Path), required=True,
              help="Output folder: detections.csv and config.toml.")
@click.option("--detector", type=click.Choice(["accumulation", "clustering", "segments"]),
              default=None,
              help="Accumulated distribution ([C] §4.2), single-frame clustering (§4.1) or "
                   "leg segments paired into people (no background) [default: [pipeline] "
                   "detector of --config, else accumulation; a moving platform: segments].")
@click.option("--scanners", "scanners_toml", type=click.Path(path_type=Path), default=None,
              help="Scanner poses TOML (default: the recording's /tf_static).")
@click.option("--background", type=click.Choice(["reference", "occupancy"]), default=None,
              help="Static/dynamic separation [default: [pipeline] background, else "
                   "reference].")
@click.option("--learn", "learn", type=click.Path(path_type=Path), default=None,
              help="Learn the reference background from this (empty) recording instead of "
                   "from the recording itself.")
@click.option("--no-first-pass", "no_first_pass", is_flag=True,
              help="Without --learn: process the file as a live stream (background learned "
                   "from its first second on) instead of learning it from the whole "
                   "recording first ([pipeline] first_pass = false).")
@click.option("--config", type=click.Path(path_type=Path), default=None,
              help="Configuration TOML (the layout of config.toml; this command reads "
                   "[pipeline], [background.*] and [legs.*]).")
def detect(recording: Path, out: Path, detector: str | None, scanners_toml: Path | None,
           background: str | None, learn: Path | None, no_first_pass: bool,
           config: Path | None) -> None:
    """Detect feet (or clusters) in every frame; write detections.csv."""
    from crowdscan.app.detection import detect as run_detect
    from crowdscan.cli.base import load_config, progress_bar
    from crowdscan.errors import InputError

    cfg = load_config(config, detector=detector, background=background,
                      first_pass=False if no_first_pass else None)
    if learn is not None and cfg.pipeline.background != "reference":
        raise InputError(f"{learn}: --learn is for --background reference only")
    with progress_bar() as progress:
        s = run_detect(cfg, recording, out, scanners_toml=scanners_toml, learn=learn,
                       progress=progress)
    click.echo(f"{s.out_dir / 'detections.csv'}: {s.frames} frames, {s.detections} detections "
               f"({s.new} new) by {s.detector}")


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
    from crowdscan.app.evaluation import evaluate_detection as run_evaluate
    from crowdscan.evaluation.detection import DetectionEvalParams, format_report

    kwargs: dict[str, Any] = {k: v for k, v in (("radius", radius), ("every", every),
                                                ("start", start), ("margin", margin))
                              if v is not None}
    report = run_evaluate(detections, gt, DetectionEvalParams(**kwargs),
                          scanners_toml=scanners_toml)
    if as_json:
        click.echo(json.dumps(report.as_dict(), indent=2))
    else:
        click.echo(format_report(report))
