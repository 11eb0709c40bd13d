"""``crowdscan live``: scans as they come → tracks and counts as they are made."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import click

from crowdscan.cli.base import handle_errors, main

if TYPE_CHECKING:
    from crowdscan.app.live import LiveStatus, LiveSummary, Sink, Source
    from crowdscan.app.live_ros import ZenohNode


@contextlib.contextmanager
def _status_line(quiet: bool) -> Iterator[tuple[Callable[[LiveStatus], None],
                                               Callable[[str], None]]]:
    """A rich status line on stderr (a terminal only) and the events printed above it."""
    from rich.console import Console
    from rich.live import Live
    from rich.text import Text

    console = Console(stderr=True)
    shown = console.is_terminal and not quiet
    with Live(Text(""), console=console, transient=True, auto_refresh=False,
              redirect_stdout=False, redirect_stderr=False) if shown \
            else contextlib.nullcontext() as line:

        def status(s: LiveStatus) -> None:
            if line is None:
                return
            silent = f"  silent: {', '.join(s.silent)}" if s.silent else ""
            lag = f"{s.lag_ms:.0f} ms" if math.isfinite(s.lag_ms) else "—"
            line.update(Text(f"live {s.elapsed_s:7.1f} s  {s.frames} frames  "
                             f"{s.rate_hz:5.1f} Hz  lag {lag}  people {s.people}  "
                             f"dropped {s.dropped}  scanners {s.sending}/{s.scanners}{silent}"),
                        refresh=True)

        def event(text: str) -> None:
            console.print(f"crowdscan: {text}", markup=False, highlight=False)

        yield status, event


def _summary_line(s: LiveSummary) -> str:
    med, p99 = s.frame_latency_ms
    lat = (f", latency {med:.1f} ms median / {p99:.1f} ms p99 (newest scan → published)"
           if math.isfinite(med) else "")
    out = f" → {s.out_dir}" if s.out_dir is not None else ""
    silent = (", silent: " + ", ".join(f"{n} ×{k}" for n, k in s.silences.items())
              if s.silences else "")
    return (f"{s.frames} frames ({s.dropped} dropped behind), {s.scans} scans, "
            f"{s.track_ids} tracks{lat}{silent}; stopped: {s.stopped}{out}")


@main.command()
@handle_errors
@click.option("--replay", "replay", type=click.Path(path_type=Path), default=None,
              help="Play this recording at its own pace (x --speed) as if it came live.")
@click.option("--speed", type=float, default=1.0, show_default=True,
              help="Replay speed factor; 0 = as fast as the pipeline takes the frames "
                   "(none dropped).")
@click.option("--zenoh", "endpoint", default=None,
              help="Connect to this zenoh endpoint (e.g. tcp/localhost:7447, rmw_zenohd): "
                   "subscribe to the --topic LaserScans (without --replay) and --publish.")
@click.option("--topic", "topics", multiple=True,
              help="A ROS 2 LaserScan topic to subscribe to (repeatable; default /scan).")
@click.option("--domain", type=click.IntRange(0, 232), envvar="ROS_DOMAIN_ID", default=0,
              show_default=True, help="ROS_DOMAIN_ID of the zenoh keys.")
@click.option("--publish", is_flag=True,
              help="Publish tracks (MarkerArray), people (PoseArray) and counts (String, "
                   "Int32) on the zenoh session.")
@click.option("--wait", "wait_s", type=click.FloatRange(0), default=10.0, show_default=True,
              help="Seconds to wait for every topic's first LaserScan.")
@click.option("--zenoh-timeout", type=click.FloatRange(0.1), default=5.0, show_default=True,
              help="Seconds to wait for the zenoh endpoint to answer.")
@click.option("--scanners", "scanners_toml", type=click.Path(path_type=Path), default=None,
              help="Scanner poses TOML (default: the recording's /tf_static, or identity "
                   "for one scanner).")
@click.option("--mode", type=click.Choice(["legs", "bodies"]), default=None,
              help="legs or bodies (default: [pipeline] mode of --config, else legs).")
@click.option("--config", type=click.Path(path_type=Path), default=None,
              help="Configuration TOML (run causally: first_pass and the offline stage off).")
@click.option("--out", "out", type=click.Path(path_type=Path), default=None,
              help="Append tracks.csv and counts.csv here (flushed every second, rotated).")
@click.option("--duration", type=float, default=0.0, show_default=True,
              help="Stop after this many seconds (0 = at the end of the stream / on a "
                   "signal).")
@click.option("--silent", "silent_s", type=float, default=1.0, show_default=True,
              help="Seconds without a scan (while the others go on) before a scanner is "
                   "reported silent.")
@click.option("--queue", "queue_frames", type=click.IntRange(1), default=4, show_default=True,
              help="Frames waiting for the pipeline before the oldest is dropped.")
@click.option("--rotate-mb", type=click.FloatRange(0), default=64.0, show_default=True,
              help="Rotate tracks.csv / counts.csv past this size (0 = never).")
@click.option("--rotate-hourly", is_flag=True, help="Also rotate them every hour.")
@click.option("--foxglove", "foxglove_port", type=click.IntRange(0, 65535), default=None,
              help="Serve the scans, tracks and counts to Foxglove on ws://HOST:PORT "
                   "(0 = any free port).")
@click.option("--foxglove-host", default="127.0.0.1", show_default=True,
              help="Address the Foxglove server listens on (0.0.0.0: every interface).")
@click.option("--quiet", is_flag=True, help="No status line.")
def live(replay: Path | None, speed: float, endpoint: str | None, topics: tuple[str, ...],
         domain: int, publish: bool, wait_s: float, zenoh_timeout: float,
         scanners_toml: Path | None, mode: str | None, config: Path | None, out: Path | None,
         duration: float, silent_s: float, queue_frames: int, rotate_mb: float,
         rotate_hourly: bool, foxglove_port: int | None, foxglove_host: str,
         quiet: bool) -> None:
    """Track people as the scans come: a replayed recording or ROS 2 topics over zenoh."""
    from crowdscan.app.live import Replay
    from crowdscan.app.live import live as run_live
    from crowdscan.cli.base import fail, load_config
    from crowdscan.io.rosbag import open_recording

    if replay is None and endpoint is None:
        fail("give --replay RECORDING or --zenoh ENDPOINT (see 'crowdscan live --help')")
    if publish and endpoint is None:
        fail("--publish needs --zenoh ENDPOINT (the session to publish on)")
    if topics and replay is not None:
        fail("--topic chooses the zenoh LaserScan topics: not with --replay")
    cfg = load_config(config, mode=mode)
    with contextlib.ExitStack() as stack:
        status, event = stack.enter_context(_status_line(quiet))
        node = None
        if endpoint is not None:
            from crowdscan.app.live_ros import ZenohNode

            node = stack.enter_context(ZenohNode(endpoint, domain, zenoh_timeout))
        source: Source
        if replay is not None:
            rec = stack.enter_context(open_recording(replay, scanners_toml=scanners_toml))
            source, fixed = Replay(rec, speed), rec.fixed_frame
        else:
            from crowdscan.app.live_ros import ZenohSource

            assert node is not None
            zsource = ZenohSource(node, topics or ("/scan",), scanners_toml=scanners_toml,
                                  wait_s=wait_s)
            source, fixed = zsource, zsource.fixed_frame
        sinks = _sinks(source, node if publish else None, fixed, foxglove_port,
                       foxglove_host, event)
        s = run_live(cfg, source, out=out, sinks=sinks, duration=duration, silent_s=silent_s,
                     queue_frames=queue_frames, rotate_bytes=round(rotate_mb * 2**20),
                     hourly=rotate_hourly, status=status, event=event)
    click.echo(_summary_line(s), err=True)


def _sinks(source: Source, node: ZenohNode | None, fixed: str, foxglove_port: int | None,
           foxglove_host: str, event: Callable[[str], None]) -> list[Sink]:
    """The Foxglove server and the zenoh publishers asked for."""
    sinks: list[Sink] = []
    if foxglove_port is not None:
        from crowdscan.app.live_foxglove import FoxgloveSink

        fox = FoxgloveSink(source.scanners, foxglove_port, foxglove_host)
        sinks.append(fox)
        event(f"Foxglove: open connection {fox.url}")
    if node is not None:
        from crowdscan.app.live_ros import ZenohPublisher

        sinks.append(ZenohPublisher(node, fixed))
        event(f"publishing on zenoh {node.endpoint}, domain {node.domain} (node "
              f"{node.name}, session {node.zid})")
    return sinks
