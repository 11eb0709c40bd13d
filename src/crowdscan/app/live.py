"""``crowdscan live`` as a library function: scans as they come → the pipeline → results as made.

:func:`live` runs one causal :class:`~crowdscan.pipeline.Pipeline` on a
stream of scans — a recording played at its own pace (:class:`Replay`) or
ROS 2 ``LaserScan`` topics over zenoh (:mod:`crowdscan.app.live_ros`) — and
hands every step to its *sinks*: ``--out`` files (:mod:`crowdscan.io.livefiles`),
a Foxglove server (:mod:`crowdscan.app.live_foxglove`), zenoh publishers.

Live is causal: the background learns from the stream (``[pipeline]
first_pass = false``, output from ``bootstrap_time`` = 1 s on) and there is no
offline stage (``[tracking.offline] enabled = false``), so a replay writes
exactly what ``crowdscan track --causal --no-first-pass`` writes.

Threads: the source pushes scans into a :class:`LiveInput` (any thread:
zenoh calls back on its own), which assembles frames — closing one as soon
as it holds a scan of every scanner that is sending
(:class:`~crowdscan.io.frames.FrameAssembler` rule 5) — into a bounded
queue; the calling thread steps the pipeline and publishes.  When it falls
behind, the *oldest* waiting frame is dropped (counted, reported), so memory
and lag stay bounded; ``Replay(speed=0)`` instead plays as fast as the
pipeline takes frames and drops none.  Nothing is dropped either before the
legs detector has measured the frame period (the median of its first frame
intervals after the background's first second: a gap there would be taken
for the period and refused as longer than the accumulation window), nor
the period warm-up's frames, which come at once.  A scanner whose scans stop for
``silent_s`` of stream time (the other scanners' stamps go on) is reported
and frames close without it; its next scan takes it again.  SIGINT and
SIGTERM (a ``KeyboardInterrupt`` in the calling thread) end the run
cleanly: the source stops, the files are flushed and closed, the summary
says what stopped it.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Generic, Protocol, TypeVar

import numpy as np

from crowdscan.app.tracking import scan_counts
from crowdscan.config import Config
from crowdscan.errors import ConfigError
from crowdscan.io.atomic import ensure_dir
from crowdscan.io.frames import FrameAssembler
from crowdscan.io.livefiles import LiveResults
from crowdscan.io.results import FUSED, CountTable, TrackTable, write_config_toml
from crowdscan.io.rosbag import Recording
from crowdscan.pipeline import Pipeline
from crowdscan.types import NS_PER_S, Frame, Scan, Scanner, StepResult

#: frames waiting for the pipeline before the oldest is dropped
QUEUE_FRAMES = 4
#: latencies kept for the summary's percentiles (the newest)
LATENCY_SAMPLES = 100_000
#: stream seconds at the start whose frames the latency figures leave out
LATENCY_SKIP_S = 2.0

P = TypeVar("P")


def causal(config: Config) -> Config:
    """``config`` as live runs it: stream background, no offline stage."""
    return config.with_pipeline(first_pass=False).with_section("offline", enabled=False)


# ------------------------------------------------------------------ the input
@dataclass
class ScannerHealth:
    """Which scanners are sending, by stream time (the stamps), and what changed."""

    names: tuple[str, ...]
    silent_s: float
    last_ns: dict[str, int] = field(default_factory=dict)
    silent: set[str] = field(default_factory=set)
    silences: dict[str, int] = field(default_factory=dict)

    def saw(self, scan: Scan) -> list[str]:
        """A scan arrived: the events (a scanner back, others gone silent)."""
        name = scan.scanner.name
        self.last_ns[name] = max(self.last_ns.get(name, scan.stamp_ns), scan.stamp_ns)
        events = []
        if name in self.silent:
            self.silent.discard(name)
            events.append(f"scanner {name}: sending again (stamp {scan.time:.3f} s)")
        newest = max(self.last_ns.values())
        limit = round(self.silent_s * NS_PER_S)
        for other, last in self.last_ns.items():
            if other not in self.silent and newest - last > limit:
                self.silent.add(other)
                self.silences[other] = self.silences.get(other, 0) + 1
                events.append(f"scanner {other}: no scan for {(newest - last) / NS_PER_S:.1f} s "
                              f"(last stamp {last / NS_PER_S:.3f} s); going on without it")
        return events

    def sending(self) -> frozenset[str]:
        """The scanners not silent (all of them before any scan)."""
        return frozenset(n for n in self.names if n not in self.silent)


class LiveInput:
    """Scans in (any thread), frames out (one consumer), bounded; module docstring.

    Parameters
    ----------
    scanners : sequence of Scanner
    capacity : int
        Frames waiting at most; a new frame then drops the oldest.
    silent_s : float
        Stream seconds without a scan before a scanner counts as silent.
    block : bool
        Wait for room instead of dropping (a replay at ``speed = 0``).
    """

    def __init__(self, scanners: Sequence[Scanner], capacity: int = QUEUE_FRAMES,
                 silent_s: float = 1.0, block: bool = False) -> None:
        self.assembler = FrameAssembler(scanners)
        self.health = ScannerHealth(tuple(s.name for s in scanners), silent_s)
        self.assembler.expected = self.health.sending()
        self.capacity = max(1, capacity)
        self.block = block
        self.queue: deque[tuple[Frame, list[float]]] = deque()
        self.dropped = 0
        self.scans = 0
        self.events: deque[str] = deque(maxlen=1000)
        self.error: BaseException | None = None
        self.closed = False
        # no frame is dropped until the consumer says the detector measured the frame period
        # (legs mode: the accumulator's median of its first intervals; a gap there would
        # make the period seconds long — see :func:`live`)
        self.settled = True
        self.last_arrival = math.nan
        self._idle_told = False
        self._arrivals: dict[tuple[str, int], float] = {}
        self._cond = threading.Condition()

    def push(self, scan: Scan, arrival: float | None = None) -> None:
        """A scan arrived (``arrival``: its ``time.monotonic()``, default now)."""
        t = time.monotonic() if arrival is None else arrival
        with self._cond:
            if self.closed:
                return
            self.scans += 1
            if self._idle_told:
                self.events.append(f"scans again after {t - self.last_arrival:.1f} s")
                self._idle_told = False
            self.last_arrival = t
            self._arrivals[(scan.scanner.name, scan.stamp_ns)] = t
            events = self.health.saw(scan)
            frames = []
            if events:
                self.events.extend(events)
                self.assembler.expected = self.health.sending()
                frames += self.assembler.close_complete()
            warming = self.assembler.period_s is None
            frames += self.assembler.push(scan)
            # the frames of the period's warm-up come at once (20 scans a scanner): all queued
            burst = warming and self.assembler.period_s is not None
            for frame in frames:
                self._put(frame, burst)

    def _put(self, frame: Frame, burst: bool = False) -> None:
        arrivals = [self._arrivals.pop((s.scanner.name, s.stamp_ns), math.nan)
                    for s in frame.scans]
        if self.block:
            while len(self.queue) >= self.capacity and not self.closed:
                self._cond.wait(0.1)
        elif len(self.queue) >= self.capacity and not burst and self.settled:
            self.queue.popleft()
            self.dropped += 1
        self.queue.append((frame, arrivals))
        # scans the assembler replaced never reach a frame: forget them
        if len(self._arrivals) > 64 * len(self.health.names):
            self._arrivals.clear()
        self._cond.notify_all()

    def finish(self, error: BaseException | None = None) -> None:
        """The source ended (``error``: why, re-raised by :meth:`get`); flush the open frame."""
        with self._cond:
            if self.closed:
                return
            if error is None:
                for frame in self.assembler.flush():
                    self._put(frame)
            self.error = error
            self.closed = True
            self._cond.notify_all()

    def check_idle(self, now: float) -> None:
        """No scan from any scanner for ``silent_s`` (wall clock): one event, until one comes."""
        with self._cond:
            quiet = now - self.last_arrival
            if not self._idle_told and not self.closed and quiet > self.health.silent_s:
                self._idle_told = True
                self.events.append(f"no scan from any scanner for {quiet:.1f} s")

    def close(self) -> None:
        """The consumer stopped: a blocked :meth:`push` returns, later scans are ignored."""
        with self._cond:
            self.closed = True
            self._cond.notify_all()

    def get(self, timeout: float) -> tuple[Frame, list[float]] | None:
        """The oldest waiting frame and its scans' arrival times; None after ``timeout`` s."""
        with self._cond:
            if not self.queue and not self.closed:
                self._cond.wait(timeout)
            if self.error is not None:
                raise self.error
            if not self.queue:
                return None
            item = self.queue.popleft()
            self._cond.notify_all()
            return item

    @property
    def done(self) -> bool:
        """The source ended and every frame was taken."""
        with self._cond:
            return self.closed and not self.queue


# ------------------------------------------------------------------ sources
class Source(Protocol):
    """Where scans come from: :class:`Replay`, :class:`~crowdscan.app.live_ros.ZenohSource`."""

    scanners: tuple[Scanner, ...]
    name: str

    def start(self, into: LiveInput) -> None:
        """Begin pushing scans into ``into`` (returns at once; a thread or callbacks push)."""

    def stop(self) -> None:
        """Stop pushing (idempotent)."""


class Replay:
    """A recording played at its own pace × ``speed`` (0: as fast as the pipeline takes it)."""

    def __init__(self, rec: Recording, speed: float = 1.0) -> None:
        if not (speed >= 0.0 and math.isfinite(speed)):
            raise ConfigError(f"--speed {speed}: must be finite and >= 0 (0 = no pacing)")
        self.rec = rec
        self.speed = speed
        self.scanners = rec.scanners
        self.name = f"replay of {rec.path}" + (f" × {speed:g}" if speed else " (unpaced)")
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self, into: LiveInput) -> None:
        self._thread = threading.Thread(target=self._play, args=(into,), daemon=True,
                                        name="crowdscan-replay")
        self._thread.start()

    def _play(self, into: LiveInput) -> None:
        start: tuple[float, int] | None = None
        try:
            for scan in self.rec.scans():
                if self._stop.is_set():
                    break
                if self.speed > 0:
                    if start is None:
                        start = (time.monotonic(), scan.stamp_ns)
                    due = start[0] + (scan.stamp_ns - start[1]) / NS_PER_S / self.speed
                    if (wait := due - time.monotonic()) > 0 and self._stop.wait(wait):
                        break
                into.push(scan)
        except BaseException as err:  # the consumer re-raises it in its own thread
            into.finish(err)
            return
        into.finish()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)


# ------------------------------------------------------------------ sinks
@dataclass(frozen=True, eq=False)
class LiveStep:
    """One published step: the pipeline (its state is this step's), the result, the rows."""

    pipe: Pipeline
    result: StepResult
    tracks: TrackTable
    counts: CountTable


class Sink(Protocol):
    """Where steps go: files, Foxglove, zenoh publishers."""

    def publish(self, step: LiveStep) -> None:
        """One step's results."""

    def tick(self) -> None:
        """Called at least every second (flush files)."""

    def close(self) -> None:
        """The run ended (idempotent)."""


class FileSink:
    """``--out DIR``: ``tracks.csv`` / ``counts.csv`` appended (:mod:`crowdscan.io.livefiles`)."""

    def __init__(self, out_dir: Path, *, rotate_bytes: int = 0, hourly: bool = False) -> None:
        self.files = LiveResults(out_dir, rotate_bytes=rotate_bytes, hourly=hourly)
        self.files.__enter__()

    def publish(self, step: LiveStep) -> None:
        self.files.write(step.tracks, step.counts)

    def tick(self) -> None:
        self.files.flush()

    def close(self) -> None:
        self.files.__exit__(None, None, None)


class Trails(Generic[P]):
    """Each confirmed track's positions over the last ``seconds`` (what the live views draw).

    Parameters
    ----------
    point : callable
        ``point(x, y)`` → what a trail holds per position, made once when
        the position is added (a view's point object: a trail of 5 s at
        30 Hz has 150 of them, a frame adds one per track).
    seconds : float
    """

    def __init__(self, point: Callable[[float, float], P], seconds: float = 5.0) -> None:
        self.point = point
        self.seconds = seconds
        self.points: dict[int, deque[tuple[int, P]]] = {}

    def update(self, tracks: TrackTable) -> dict[int, deque[tuple[int, P]]]:
        """Add one frame's rows; each of its tracks' trail of (stamp, point), oldest first.

        Tracks not in ``tracks`` (ended) are forgotten.
        """
        oldest = (int(tracks.stamp_ns[0]) - round(self.seconds * NS_PER_S)) if len(tracks) else 0
        kept: dict[int, deque[tuple[int, P]]] = {}
        for stamp, tid, x, y in zip(tracks.stamp_ns.tolist(), tracks.track_id.tolist(),
                                    tracks.x.tolist(), tracks.y.tolist(), strict=True):
            trail = self.points.get(tid) or deque()
            trail.append((stamp, self.point(x, y)))
            while trail[0][0] < oldest:
                trail.popleft()
            kept[tid] = trail
        self.points = kept
        return kept


def step_rows(pipe: Pipeline, res: StepResult) -> tuple[TrackTable, CountTable]:
    """A step's ``tracks.csv`` and ``counts.csv`` rows, as ``crowdscan track --causal`` has them."""
    stamp = res.frame.stamp_ns
    rows = [(stamp, FUSED, float(len(res.tracks)))]
    if pipe.mode == "bodies":
        rows += scan_counts(pipe, res)
    counts = CountTable(np.array([r[0] for r in rows], np.int64), tuple(r[1] for r in rows),
                        np.array([r[2] for r in rows], np.float64))
    return TrackTable.from_estimates(stamp, res.tracks), counts


# ------------------------------------------------------------------ the run
@dataclass(frozen=True)
class LiveStatus:
    """What the status line shows (:func:`live` calls ``status`` with it ~4 times a second)."""

    elapsed_s: float
    frames: int
    rate_hz: float
    lag_ms: float
    people: int
    dropped: int
    sending: int
    scanners: int
    silent: tuple[str, ...]


@dataclass(frozen=True)
class LiveSummary:
    """What :func:`live` did.

    Parameters
    ----------
    source : str
    frames, scans, dropped : int
        Frames stepped, scans received, frames dropped behind.
    track_ids : int
        Distinct confirmed track ids.
    stopped : str
        ``end of stream``, ``duration``, ``SIGINT`` or ``SIGTERM``/``SIGHUP``.
    wall_s : float
    scan_latency_ms, frame_latency_ms : (median, p99)
        From each scan's (the frame's newest scan's) arrival to its step being
        published by every sink, milliseconds, over the frames after the
        first :data:`LATENCY_SKIP_S` seconds of stream time (NaN without).
    silences : dict of str to int
        Per scanner, how often it went silent.
    out_dir : Path or None
    step_cpu_ms : (median, p99)
        CPU time of the stepping thread per frame, pipeline and every sink,
        milliseconds (the same frames): what the latency is on an idle core.
    pipeline_cpu_ms : (median, p99)
        The same for :meth:`Pipeline.step` alone (the rest is the sinks').
    """

    source: str
    frames: int
    scans: int
    dropped: int
    track_ids: int
    stopped: str
    wall_s: float
    scan_latency_ms: tuple[float, float]
    frame_latency_ms: tuple[float, float]
    silences: dict[str, int]
    out_dir: Path | None
    step_cpu_ms: tuple[float, float] = (math.nan, math.nan)
    pipeline_cpu_ms: tuple[float, float] = (math.nan, math.nan)


class _Latency:
    """Arrival → published, per scan and per frame (the newest scan), the newest kept.

    The frames of the first ``skip_s`` seconds of stream time are not counted:
    the period's warm-up comes as one burst and the background bootstraps.
    """

    def __init__(self, skip_s: float = LATENCY_SKIP_S) -> None:
        self.scan: deque[float] = deque(maxlen=LATENCY_SAMPLES)
        self.frame: deque[float] = deque(maxlen=LATENCY_SAMPLES)
        self.cpu: deque[float] = deque(maxlen=LATENCY_SAMPLES)
        self.pipeline_cpu: deque[float] = deque(maxlen=LATENCY_SAMPLES)
        self.skip_ns = round(skip_s * NS_PER_S)
        self.first_ns: int | None = None

    def add(self, arrivals: list[float], published: float, stamp_ns: int, cpu: float,
            pipeline_cpu: float) -> float:
        got = [published - a for a in arrivals if math.isfinite(a)]
        if self.first_ns is None:
            self.first_ns = stamp_ns
        if got and stamp_ns - self.first_ns >= self.skip_ns:
            self.scan.extend(got)
            self.frame.append(min(got))
            self.cpu.append(cpu)
            self.pipeline_cpu.append(pipeline_cpu)
        return min(got) if got else math.nan

    @staticmethod
    def stats(values: deque[float]) -> tuple[float, float]:
        if not values:
            return (math.nan, math.nan)
        a = 1000.0 * np.array(values)
        return (float(np.median(a)), float(np.percentile(a, 99)))


def _stop_reason(err: KeyboardInterrupt) -> str:
    """``SIGINT``, or the stop signal the CLI turned into an interrupt (``signum``)."""
    signum = getattr(err, "signum", None)
    return signal.Signals(signum).name if isinstance(signum, int) else "SIGINT"


def live(config: Config, source: Source, *, out: str | PathLike[str] | None = None,
         sinks: Sequence[Sink] = (), duration: float = 0.0, silent_s: float = 1.0,
         queue_frames: int = QUEUE_FRAMES, rotate_bytes: int = 0, hourly: bool = False,
         status: Callable[[LiveStatus], None] | None = None,
         event: Callable[[str], None] | None = None) -> LiveSummary:
    """Run the causal pipeline on ``source`` until it ends, ``duration`` or a signal.

    Parameters
    ----------
    config : Config
        Run as :func:`causal` makes it (written as ``config.toml`` with ``out``).
    source : Source
        :class:`Replay` or :class:`~crowdscan.app.live_ros.ZenohSource`.
    out : path-like, optional
        Folder for ``tracks.csv``, ``counts.csv`` (appended, flushed each
        second, rotated: :mod:`crowdscan.io.livefiles`) and ``config.toml``.
    sinks : sequence of Sink
        Also given every step (Foxglove, zenoh publishers); closed at the end.
    duration : float
        Stop after this many wall-clock seconds (0 = at the end of the stream).
    silent_s : float
        Stream seconds without a scan before a scanner is reported silent.
    queue_frames : int
        Frames waiting at most before the oldest is dropped.
    rotate_bytes, hourly : int, bool
        File rotation (:class:`~crowdscan.io.livefiles.LiveCsv`).
    status : callable, optional
        ``status(LiveStatus)`` about 4 times a second.
    event : callable, optional
        ``event(line)`` for every scanner going silent or coming back.

    Returns
    -------
    LiveSummary
    """
    config = causal(config)
    all_sinks = list(sinks)
    try:
        out_dir = None
        if out is not None:
            out_dir = ensure_dir(out)
            write_config_toml(out_dir, config.to_dict())
            all_sinks.insert(0, FileSink(out_dir, rotate_bytes=rotate_bytes, hourly=hourly))
        pipe = Pipeline.from_config(config, source.scanners)
        inp = LiveInput(source.scanners, queue_frames, silent_s,
                        block=isinstance(source, Replay) and source.speed == 0)
        inp.settled = not (pipe.mode == "legs" and pipe.legs.method == "accumulation")
        run = _Run(pipe, inp, all_sinks, status, event)
        source.start(inp)
        try:
            stopped = run.loop(duration)
        except KeyboardInterrupt as err:
            stopped = _stop_reason(err)
        finally:
            inp.close()
            source.stop()
    finally:
        for sink in all_sinks:
            sink.close()
    return LiveSummary(source.name, run.frames, inp.scans, inp.dropped, len(run.ids), stopped,
                       time.monotonic() - run.t0, _Latency.stats(run.latency.scan),
                       _Latency.stats(run.latency.frame), dict(inp.health.silences), out_dir,
                       _Latency.stats(run.latency.cpu), _Latency.stats(run.latency.pipeline_cpu))


class _Run:
    """The consumer loop of :func:`live`."""

    def __init__(self, pipe: Pipeline, inp: LiveInput, sinks: Sequence[Sink],
                 status: Callable[[LiveStatus], None] | None,
                 event: Callable[[str], None] | None) -> None:
        self.pipe, self.inp, self.sinks = pipe, inp, sinks
        self.status, self.event = status, event
        self.t0 = time.monotonic()
        self.frames = 0
        self.ids: set[int] = set()
        self.latency = _Latency()
        self.lag = math.nan
        self.people = 0
        self._rate: deque[float] = deque(maxlen=64)

    def loop(self, duration: float) -> str:
        """Step frames until the stream ends (or ``duration``); why it stopped."""
        ticked = time.monotonic()
        while True:
            now = time.monotonic()
            if duration > 0 and now - self.t0 >= duration:
                return "duration"
            if now - ticked >= 0.25:
                ticked = now
                self._tick()
            item = self.inp.get(0.25)
            if item is None:
                if self.inp.done:
                    self._tick()
                    return "end of stream"
                continue
            self._step(*item)

    def _step(self, frame: Frame, arrivals: list[float]) -> None:
        cpu = time.thread_time()
        res = self.pipe.step(frame)
        pipeline_cpu = time.thread_time() - cpu
        if not self.inp.settled and self.pipe.accumulator.n_frames > 0:
            self.inp.settled = True     # the accumulator has its period: drops are harmless
        tracks, counts = step_rows(self.pipe, res)
        step = LiveStep(self.pipe, res, tracks, counts)
        for sink in self.sinks:
            sink.publish(step)
        published = time.monotonic()
        self.lag = self.latency.add(arrivals, published, frame.stamp_ns,
                                    time.thread_time() - cpu, pipeline_cpu)
        self.frames += 1
        self.people = len(res.tracks)
        self.ids.update(t.id for t in res.tracks)
        self._rate.append(published)

    def _tick(self) -> None:
        self.inp.check_idle(time.monotonic())
        while self.inp.events:
            line = self.inp.events.popleft()
            if self.event is not None:
                self.event(line)
        for sink in self.sinks:
            sink.tick()
        if self.status is not None:
            r = self._rate
            rate = (len(r) - 1) / (r[-1] - r[0]) if len(r) > 1 and r[-1] > r[0] else 0.0
            health = self.inp.health
            self.status(LiveStatus(time.monotonic() - self.t0, self.frames, rate,
                                   1000.0 * self.lag, self.people, self.inp.dropped,
                                   len(health.sending()), len(health.names),
                                   tuple(sorted(health.silent))))
