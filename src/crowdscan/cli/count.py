"""``crowdscan count`` and ``crowdscan evaluate-count`` ("bodies" mode, [R])."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import click

from crowdscan.cli.base import handle_errors, main

SEGMENTS_HEADER = ("time,scanner,segment,parent,first_beam,last_beam,returns,x,y,width,"
                   "strength,p_ped,probability")
OBJECTS_HEADER = "time,object,x,y,semi_major,semi_minor,angle,probability,segments"


def _configs(config: Path | None, background: str, d_max: float | None
             ) -> tuple[Any, Any, Any, Any]:
    """(background params, FuzzyParams, ThresholdParams, FusionParams) from a TOML file."""
    import dataclasses

    from crowdscan.background import background_params
    from crowdscan.fusion import FusionParams
    from crowdscan.params import params_from_dict
    from crowdscan.segmentation import FuzzyParams, ThresholdParams
    from crowdscan.tomlio import load_toml

    table = load_toml(config) if config is not None else {}
    bg = background_params(background, table)
    seg = table.get("segmentation", {})
    fuzzy = params_from_dict(FuzzyParams, seg.get("fuzzy", {}), "segmentation.fuzzy")
    thr = params_from_dict(ThresholdParams, seg.get("threshold", {}), "segmentation.threshold")
    if d_max is not None:
        try:
            thr = dataclasses.replace(thr, d_max=d_max)
        except ValueError as err:
            raise click.BadParameter(str(err), param_hint="--d-max") from err
    fusion = params_from_dict(FusionParams, table.get("fusion", {}), "fusion")
    return bg, fuzzy, thr, fusion


@main.command()
@handle_errors
@click.argument("recording", type=click.Path(path_type=Path))
@click.option("--out", "out", type=click.Path(path_type=Path), required=True,
              help="Output folder: counts.csv, segments.csv, objects.csv, config.toml.")
@click.option("--method", type=click.Choice(["fuzzy", "threshold"]), default="fuzzy",
              show_default=True,
              help="Reuter's fuzzy segmentation ([R] §5) or the threshold baseline (§4).")
@click.option("--d-max", "d_max", type=float, default=None,
              help="Threshold baseline: largest gap inside a segment, metres [default: 0.25].")
@click.option("--config", type=click.Path(path_type=Path), default=None,
              help="TOML with [segmentation.fuzzy], [segmentation.threshold], [fusion], "
                   "[background.<method>] (other tables are ignored).")
@click.option("--scanners", "scanners_toml", type=click.Path(path_type=Path), default=None,
              help="Scanner poses TOML (default: the recording's /tf_static).")
@click.option("--background", type=click.Choice(["reference", "occupancy"]),
              default="reference", show_default=True, help="Static/dynamic separation.")
@click.option("--learn", "learn", type=click.Path(path_type=Path), default=None,
              help="Learn the reference background from this (empty) recording of the same "
                   "scanners instead of the first learn_time seconds.")
def count(recording: Path, out: Path, method: str, d_max: float | None, config: Path | None,
          scanners_toml: Path | None, background: str, learn: Path | None) -> None:
    """Count people in every scan and every fused frame; write counts, segments, objects."""
    from rich.console import Console
    from rich.progress import Progress

    from crowdscan.background import learn_from_recording, make_background
    from crowdscan.fusion import FusionResult, fuse
    from crowdscan.io.atomic import atomic_open, ensure_dir
    from crowdscan.io.frames import FrameAssembler
    from crowdscan.io.results import CountsWriter, format_time, write_config_toml
    from crowdscan.io.rosbag import open_recording
    from crowdscan.params import params_to_dict
    from crowdscan.segmentation import ScanSegmentation, segment_scan, segment_scan_threshold
    from crowdscan.types import Frame, Scan

    bg_params, fuzzy, thr, fusion = _configs(config, background, d_max)
    ensure_dir(out)
    n_scans = n_frames = 0
    fused_sum = 0.0
    with open_recording(recording, scanners_toml=scanners_toml) as rec, \
            CountsWriter(out / "counts.csv") as counts, \
            atomic_open(out / "segments.csv") as seg_file, \
            atomic_open(out / "objects.csv") as obj_file:
        seg_file.write(SEGMENTS_HEADER + "\n")
        obj_file.write(OBJECTS_HEADER + "\n")
        scanners = rec.scanners
        index = {s.name: i for i, s in enumerate(scanners)}
        model = make_background(background, scanners, bg_params)  # type: ignore[arg-type]
        if learn is not None:
            learn_from_recording(model, learn, scanners)
        assembler = FrameAssembler(scanners)
        pending: dict[int, tuple[Scan, ScanSegmentation]] = {}

        def on_frame(frame: Frame) -> None:
            nonlocal n_frames, fused_sum
            segs = [pending.pop(id(s))[1] for s in frame.scans if id(s) in pending]
            result: FusionResult = fuse(segs, scanners, fusion)
            stamp = format_time(frame.stamp_ns)
            counts.write_count(frame.stamp_ns, "fused", result.count)
            lines = []
            for i, (c, ax, ang, pr, mem) in enumerate(zip(
                    result.centers.tolist(), result.axes.tolist(), result.angles.tolist(),
                    result.probability.tolist(), result.members, strict=True)):
                members = ";".join(f"{scanners[k].name}:{n}" for k, n in mem)
                lines.append(f"{stamp},{i},{c[0]:.4f},{c[1]:.4f},{ax[0]:.4f},{ax[1]:.4f},"
                             f"{ang:.4f},{pr:.6g},{members}\n")
            obj_file.write("".join(lines))
            n_frames += 1
            fused_sum += result.count
            # scans the assembler dropped (two in one window) never reach a frame
            for key in [k for k, (s, _) in pending.items()
                        if s.stamp_ns < frame.stamp_ns - 5_000_000_000]:
                del pending[key]

        with Progress(transient=True, console=Console(stderr=True)) as progress:
            task = progress.add_task("count", total=sum(rec.counts.values()) or None)
            for scan in rec.scans():
                k = index[scan.scanner.name]
                mask = model.foreground(scan)
                seg = (segment_scan(scan, fuzzy, mask, k) if method == "fuzzy"
                       else segment_scan_threshold(scan, thr, mask, k))
                counts.write_count(scan.stamp_ns, scan.scanner.name, seg.count)
                _write_segments(seg_file, seg, scan, format_time(scan.stamp_ns))
                pending[id(scan)] = (scan, seg)
                n_scans += 1
                for frame in assembler.push(scan):
                    on_frame(frame)
                progress.update(task, advance=1)
            for frame in assembler.flush():
                on_frame(frame)
        effective: dict[str, Any] = {
            "recording": str(recording), "method": method, "scans": n_scans, "frames": n_frames,
            "background": {background: params_to_dict(bg_params)},
            "segmentation": {"fuzzy": params_to_dict(fuzzy), "threshold": params_to_dict(thr)},
            "fusion": params_to_dict(fusion),
        }
        write_config_toml(out, effective)
    mean = fused_sum / n_frames if n_frames else 0.0
    click.echo(f"{out / 'counts.csv'}: {n_scans} scans, {n_frames} frames by {method}; "
               f"mean fused count {mean:.3f}")


def _write_segments(handle: Any, seg: Any, scan: Any, stamp: str) -> None:
    """Append one scan's segments (every tree node) to segments.csv."""
    if not len(seg):
        return
    import numpy as np

    xy = seg.world_xy(scan.scanner)
    csum = np.concatenate((np.zeros((1, 2)), np.cumsum(xy, axis=0)))
    a, b = seg.start, seg.stop
    mean = (csum[b] - csum[a]) / (b - a)[:, None]
    name = scan.scanner.name
    rows = [f"{stamp},{name},{i},{p},{fb},{lb},{n},{x:.4f},{y:.4f},{w:.4f},{s:.6g},{pp:.6g},"
            f"{pr:.6g}\n"
            for i, (p, fb, lb, n, x, y, w, s, pp, pr) in enumerate(zip(
                seg.parent.tolist(), seg.beams[a].tolist(), seg.beams[b - 1].tolist(),
                (b - a).tolist(), mean[:, 0].tolist(), mean[:, 1].tolist(), seg.width.tolist(),
                seg.strength.tolist(), seg.p_ped.tolist(), seg.probability.tolist(),
                strict=True))]
    handle.write("".join(rows))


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
    import dataclasses

    from crowdscan.errors import InputError
    from crowdscan.evaluation.counting import (
        FUSED,
        CountEvalParams,
        evaluate_counts,
        format_count_report,
    )
    from crowdscan.io.groundtruth import read_gt_csv
    from crowdscan.io.results import read_counts_csv
    from crowdscan.io.scanners import load_scanners_toml

    kwargs: dict[str, Any] = {k: v for k, v in (("min_hits", min_hits), ("start", start))
                              if v is not None}
    params = CountEvalParams(**kwargs)
    table = read_counts_csv(counts)
    truth = read_gt_csv(gt)
    if scanners_toml is None and (gt.parent / "scanners.toml").is_file():
        scanners_toml = gt.parent / "scanners.toml"
    if scanners_toml is not None:
        topics = list(load_scanners_toml(scanners_toml)[1])
    else:
        topics = [s for s in dict.fromkeys(table.scanner) if s != FUSED]
    n_cols = truth.hits_per_scanner.shape[1]
    if n_cols and len(topics) != n_cols:
        raise InputError(f"{gt}: {n_cols} hits_<k> columns for {len(topics)} scanners "
                         f"({', '.join(topics)})")
    if n_cols:
        truth = dataclasses.replace(truth, scanner_names=tuple(topics))
    resolutions = None
    if recording is not None:
        from crowdscan.io.rosbag import open_recording

        with open_recording(recording, scanners_toml=scanners_toml) as rec:
            resolutions = {sc.name: sc.resolution for sc in rec.scanners}
        if not n_cols:
            resolutions = None
    report = evaluate_counts(table, truth, params, source=str(counts), resolutions=resolutions)
    if as_json:
        click.echo(json.dumps(report.as_dict(), indent=2))
    else:
        click.echo(format_count_report(report))
