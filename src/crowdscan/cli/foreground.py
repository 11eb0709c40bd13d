"""``crowdscan foreground RECORDING --method reference|occupancy --out DIR``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from crowdscan.cli.base import handle_errors, main


def _params(method: str, config: Path | None) -> Any:
    from crowdscan.background import background_params
    from crowdscan.tomlio import load_toml

    return background_params(method, load_toml(config) if config is not None else {})


@main.command()
@handle_errors
@click.argument("recording", type=click.Path(path_type=Path))
@click.option("--method", type=click.Choice(["reference", "occupancy"]), default="reference",
              show_default=True, help="Static/dynamic separation (SPEC.md §2.1 / §2.2).")
@click.option("--out", "out", type=click.Path(path_type=Path), required=True,
              help="Output folder: foreground.npz and foreground.toml.")
@click.option("--scanners", "scanners_toml", type=click.Path(path_type=Path), default=None,
              help="Scanner poses TOML (default: the recording's /tf_static).")
@click.option("--learn", "learn", type=click.Path(path_type=Path), default=None,
              help="Learn the reference background from this (empty) recording instead of "
                   "the first learn_time seconds.")
@click.option("--config", type=click.Path(path_type=Path), default=None,
              help="TOML with a [background.reference] or [background.occupancy] table.")
def foreground(recording: Path, method: str, out: Path, scanners_toml: Path | None,
               learn: Path | None, config: Path | None) -> None:
    """Write the moving (foreground) returns of every frame, in the world frame."""
    import numpy as np
    from rich.console import Console
    from rich.progress import Progress

    from crowdscan.background import learn_from_recording, make_background
    from crowdscan.errors import InputError, where
    from crowdscan.io.atomic import atomic_write, ensure_dir
    from crowdscan.io.rosbag import open_recording
    from crowdscan.params import params_to_dict
    from crowdscan.tomlio import dumps_toml
    from crowdscan.worldpoints import world_points, write_foreground

    params = _params(method, config)
    if learn is not None and method != "reference":
        raise InputError(f"{learn}: --learn is for --method reference only")
    ensure_dir(out)
    with open_recording(recording, scanners_toml=scanners_toml) as rec:
        model = make_background(method, rec.scanners, params)  # type: ignore[arg-type]
        if learn is not None:
            learn_from_recording(model, learn, rec.scanners)
        index = {s.name: i for i, s in enumerate(rec.scanners)}
        stamps: list[int] = []
        ready: list[bool] = []
        frames = []
        scan_stamps = []
        seen = dict.fromkeys(index, 0)
        with Progress(transient=True, console=Console(stderr=True)) as progress:
            task = progress.add_task("foreground", total=sum(rec.counts.values()) or None)
            for frame in rec.frames():
                masks = [model.foreground(scan) for scan in frame.scans]
                for scan in frame.scans:
                    seen[scan.scanner.name] += 1
                points = world_points(frame, masks, index)
                frames.append(points)
                counts = [int(np.count_nonzero(m & np.isfinite(s.ranges)))
                          for m, s in zip(masks, frame.scans, strict=True)]
                scan_stamps.append(np.repeat(
                    np.array([s.stamp_ns for s in frame.scans], dtype=np.int64),
                    np.array(counts, dtype=np.int64)))
                stamps.append(frame.stamp_ns)
                ready.append(all(model.ready(s.scanner.name) for s in frame.scans)
                             and bool(frame.scans))
                progress.update(task, advance=len(frame.scans))
        for name, n in seen.items():
            if not model.ready(name):
                raise InputError(f"{where(recording, name)}too few scans to learn a background: "
                                 f"{n} scans end before the learning time "
                                 f"({params.learn_time} s) is over")
        npz = out / "foreground.npz"
        write_foreground(npz, [s.name for s in rec.scanners], stamps, ready, frames, scan_stamps)
        n_points = np.array([len(p) for p in frames])
        r = np.array(ready, dtype=bool)
        summary = {
            "recording": str(recording),
            "method": method,
            "frames": len(frames),
            "ready_frames": int(r.sum()),
            "points": int(n_points.sum()),
            "points_per_ready_frame": float(n_points[r].mean()) if r.any() else 0.0,
            "background": {method: params_to_dict(params)},
        }
        atomic_write(out / "foreground.toml", dumps_toml(summary))
    click.echo(f"{npz}: {summary['frames']} frames ({summary['ready_frames']} after learning), "
               f"{summary['points']} foreground points, "
               f"{summary['points_per_ready_frame']:.1f} per frame after learning")
