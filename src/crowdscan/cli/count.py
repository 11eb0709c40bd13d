"""``crowdscan count`` and ``crowdscan evaluate-count`` ("bodies" mode, [R])."""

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
              help="Output folder: counts.csv, segments.csv, objects.csv, config.toml.")
@click.option("--method", type=click.Choice(["fuzzy", "threshold"]), default=None,
              help="Reuter's fuzzy segmentation ([R] §5) or the threshold baseline (§4) "
                   "[default: [pipeline] segmentation of --config, else fuzzy].")
@click.option("--d-max", "d_max", type=float, default=None,
              help="Threshold baseline: largest gap inside a segment, metres "
                   "[default: [segmentation.threshold] d_max, else 0.25].")
@click.option("--config", type=click.Path(path_type=Path), default=None,
              help="Configuration TOML (the layout of config.toml; this command reads "
                   "[pipeline], [background.*], [segmentation.*] and [fusion]).")
@click.option("--scanners", "scanners_toml", type=click.Path(path_type=Path), default=None,
              help="Scanner poses TOML (default: the recording's /tf_static).")
@click.option("--background", type=click.Choice(["reference", "occupancy"]), default=None,
              help="Static/dynamic separation [default: [pipeline] background, else "
                   "reference].")
@click.option("--learn", "learn", type=click.Path(path_type=Path), default=None,
              help="Learn the reference background from this (empty) recording of the same "
                   "scanners instead of from the recording itself.")
@click.option("--no-first-pass", "no_first_pass", is_flag=True,
              help="Without --learn: process the file as a live stream (background learned "
                   "from its first second on) instead of learning it from the whole "
                   "recording first ([pipeline] first_pass = false).")
def count(recording: Path, out: Path, method: str | None, d_max: float | None,
          config: Path | None, scanners_toml: Path | None, background: str | None,
          learn: Path | None, no_first_pass: bool) -> None:
    """Count people in every scan and every fused frame; write counts, segments, objects."""
    from crowdscan.app.counting import count as run_count
    from crowdscan.cli.base import load_config, progress_bar

    cfg = load_config(config, segmentation=method, background=background,
                      first_pass=False if no_first_pass else None)
    if d_max is not None:
        cfg = cfg.with_section("threshold", d_max=d_max)
    with progress_bar() as progress:
        s = run_count(cfg, recording, out, scanners_toml=scanners_toml, learn=learn,
                      progress=progress)
    click.echo(f"{s.out_dir / 'counts.csv'}: {s.scans} scans, {s.frames} frames by {s.method}; "
               f"mean fused count {s.mean_fused:.3f}")


@main.command("evaluate-count")
@handle_errors
@click.argument("counts", type=click.Path(path_type=Path))
@click.argument("gt", type=click.Path(path_type=Path))
@click.option("--min-hits", "min_hits", type=int, default=None,
              help="A person is present for a scanner with this many of its returns "
                   "[default: 5].")
@click.option("--start", type=float, default=None,
              help="Skip the first seconds (background warm-up) [default: 0].")
@click.option("--scanners", "scanners_toml", type=click.Path(path_type=Path), default=None,
              help="Scanners TOML giving the order of gt.csv's hits_<k> columns (default: "
                   "scanners.toml beside GT, else the order of topics in COUNTS).")
@click.option("--recording", "recording", type=click.Path(path_type=Path), default=None,
              help="The counted recording: read each scanner's angular resolution from it, "
                   "so that --min-hits counts beams at 0.25° (3 returns at 0.5°, 2 at 1°).")
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
def evaluate_count(counts: Path, gt: Path, min_hits: int | None, start: float | None,
                   scanners_toml: Path | None, recording: Path | None, as_json: bool) -> None:
    """Count error per scanner and fused: mean |Δn|, var(Δn), share |Δn| < 0.5 ([R] Table 1)."""
    from crowdscan.app.evaluation import evaluate_count as run_evaluate
    from crowdscan.evaluation.counting import CountEvalParams, format_count_report

    kwargs: dict[str, Any] = {k: v for k, v in (("min_hits", min_hits), ("start", start))
                              if v is not None}
    report = run_evaluate(counts, gt, CountEvalParams(**kwargs), scanners_toml=scanners_toml,
                          recording=recording)
    if as_json:
        click.echo(json.dumps(report.as_dict(), indent=2))
    else:
        click.echo(format_count_report(report))
