"""``crowdscan live --replay``: the causal file path byte for byte, drops, silence, signals."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from itertools import pairwise
from pathlib import Path

import pytest
from click.testing import CliRunner

from crowdscan.app.live import LiveInput, LiveStep, Replay, live
from crowdscan.cli import main
from crowdscan.config import Config
from crowdscan.io.frames import FrameAssembler
from crowdscan.io.livefiles import LiveCsv
from crowdscan.io.rosbag import open_recording
from crowdscan.legs.accumulation import _PERIOD_FRAMES

ROOT = Path(__file__).resolve().parents[2]


def _cli(*args: str) -> None:
    res = CliRunner().invoke(main, list(args))
    assert res.exit_code == 0, res.output


@pytest.mark.parametrize("mode", ["legs", "bodies"])
def test_replay_writes_what_track_causal_writes(recording, tmp_path, mode) -> None:
    _cli("track", str(recording), "--out", str(tmp_path / "file"), "--causal",
         "--no-first-pass", "--mode", mode)
    _cli("live", "--replay", str(recording), "--speed", "0", "--out", str(tmp_path / "live"),
         "--mode", mode, "--quiet")
    for name in ("tracks.csv", "counts.csv"):
        want = (tmp_path / "file" / name).read_bytes()
        assert want.count(b"\n") > 100  # tracks after the 1 s bootstrap
        assert (tmp_path / "live" / name).read_bytes() == want, name


def test_frames_close_early_as_rule_two_would(recording) -> None:
    with open_recording(recording) as rec:
        want = [[(s.scanner.name, s.stamp_ns) for s in f.scans] for f in rec.frames()]
        asm = FrameAssembler(rec.scanners)
        asm.expected = frozenset(s.name for s in rec.scanners)
        got, early = [], 0
        for scan in rec.scans():
            frames = asm.push(scan)
            # rule 5: the scan that completes a frame emits it (rule 2 waits for the next)
            early += sum(any(x is scan for x in f.scans) for f in frames)
            got += [[(s.scanner.name, s.stamp_ns) for s in f.scans] for f in frames]
        got += [[(s.scanner.name, s.stamp_ns) for s in f.scans] for f in asm.flush()]
    assert got == want
    # all but the period's warm-up (20 scans a scanner, emitted at once) and the last
    assert early >= len(want) - 20


class _Slow:
    """A sink that takes 100 ms a step after the first 1.5 s of stream (a pipeline that
    cannot keep up, even with the replay thread starved on a loaded machine)."""

    def __init__(self) -> None:
        self.frames: list[int] = []
        self.start: float | None = None

    def publish(self, step: LiveStep) -> None:
        self.frames.append(step.result.frame.index)
        t = step.result.frame.time
        self.start = t if self.start is None else self.start
        if t - self.start > 1.5:
            time.sleep(0.1)

    def tick(self) -> None:
        pass

    def close(self) -> None:
        pass


def test_frames_are_dropped_not_queued_when_behind(recording) -> None:
    with open_recording(recording) as rec:
        total = sum(1 for _ in rec.frames())
        slow = _Slow()
        s = live(Config(), Replay(rec, speed=1.0), sinks=[slow], queue_frames=2)
    assert s.stopped == "end of stream"
    assert s.dropped > 0
    assert s.frames + s.dropped == total
    assert s.frames == len(slow.frames)
    assert slow.frames == sorted(slow.frames)   # the oldest waiting frame is the one dropped
    # none before the detector measured its period (a gap there would be taken for it);
    # later ones, even among the warm-up's burst, depend on how loaded the machine is
    first_gap = next(k for k, (a, b) in enumerate(pairwise(slow.frames)) if b != a + 1)
    assert first_gap >= _PERIOD_FRAMES


def test_a_silent_scanner_is_reported_and_taken_again(silent_recording, tmp_path) -> None:
    events: list[str] = []
    seen: list[set[str]] = []

    class Seen(_Slow):
        def publish(self, step: LiveStep) -> None:
            seen.append({s.scanner.name for s in step.result.frame.scans})

    with open_recording(silent_recording) as rec:
        gone = rec.scanners[1].name
        s = live(Config(), Replay(rec, speed=0), sinks=[Seen()], out=tmp_path / "live",
                 event=events.append)
    assert s.silences == {gone: 1}
    assert [e for e in events if gone in e and "no scan for" in e] == [events[0]]
    assert any("sending again" in e and gone in e for e in events[1:])
    assert len(events) == 2
    # the others went on without it, and it is in the frames again after it came back
    missing = [k for k, names in enumerate(seen) if gone not in names]
    assert 25 <= len(missing) <= 31          # 1 s at 30 Hz
    assert all(len(seen[k]) == 3 for k in missing)
    assert gone in seen[-1]
    # and the result is still what the file path writes
    _cli("track", str(silent_recording), "--out", str(tmp_path / "file"), "--causal",
         "--no-first-pass")
    assert (tmp_path / "live" / "tracks.csv").read_bytes() == \
        (tmp_path / "file" / "tracks.csv").read_bytes()


def test_sigterm_ends_the_run_with_the_files_closed(recording, tmp_path) -> None:
    out = tmp_path / "live"
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    proc = subprocess.Popen([sys.executable, "-c", "from crowdscan.cli import main; main()",
                             "live", "--replay",
                             str(recording), "--speed", "1", "--out", str(out)],
                            stderr=subprocess.PIPE, text=True, env=env)
    try:
        deadline = time.monotonic() + 30
        counts = out / "counts.csv"
        # counts.csv is flushed every second: rows appear while the run goes on
        while time.monotonic() < deadline and proc.poll() is None:
            if counts.exists() and counts.read_text().count("\n") > 5:
                break
            time.sleep(0.05)
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert "stopped: SIGTERM" in err.strip().splitlines()[-1]
    for name, fields in (("tracks.csv", 7), ("counts.csv", 3)):
        text = (out / name).read_text()
        assert text.endswith("\n")
        assert {len(line.split(",")) for line in text.splitlines()} == {fields}


def test_live_csv_rotates_by_size_and_keeps_every_row(tmp_path) -> None:
    path = tmp_path / "tracks.csv"
    path.write_text("an earlier run\n")
    rows = [f"{k},{k}" for k in range(500)]
    with LiveCsv(path, ("a", "b"), rotate_bytes=1000, flush_s=0.0) as f:
        for k in range(0, 500, 10):
            f.add(rows[k:k + 10])
    assert (tmp_path / "tracks.1.csv").read_text() == "an earlier run\n"
    files = [path.with_name(f"tracks.{n}.csv") for n in range(2, 2 + f.rotations)] + [path]
    assert f.rotations >= 3
    got = []
    for p in files:
        lines = p.read_text().splitlines()
        assert lines[0] == "a,b"
        assert p.stat().st_size <= 1000 + 10 * 8 or p == path
        got += lines[1:]
    assert got == rows


def test_a_full_queue_drops_its_oldest_frame(recording) -> None:
    with open_recording(recording) as rec:
        inp = LiveInput(rec.scanners, capacity=3)
        for scan in rec.scans():
            inp.push(scan)
        inp.finish()
        frames = []
        while (item := inp.get(0.01)) is not None:
            frames.append(item[0].index)
        total = sum(1 for _ in rec.frames())
    # the warm-up's frames come at once and are all kept; then 3 of the newest
    assert inp.dropped == total - len(frames)
    assert frames[-3:] == [total - 3, total - 2, total - 1]
    assert len(frames) <= 20 + 3


def test_no_scan_from_any_scanner_is_reported_once(recording) -> None:
    with open_recording(recording) as rec:
        scans = rec.scans()
        inp = LiveInput(rec.scanners, silent_s=1.0)
        inp.check_idle(100.0)                  # nothing before the first scan
        inp.push(next(scans), arrival=10.0)
        inp.check_idle(10.5)
        inp.check_idle(11.5)
        inp.check_idle(12.5)
        inp.push(next(scans), arrival=13.0)
    assert list(inp.events) == ["no scan from any scanner for 1.5 s",
                                "scans again after 3.0 s"]


def test_falling_behind_from_the_start_does_not_break_the_detector(recording) -> None:
    # dropping frames before the accumulator measured the frame period made its period the
    # gap (~1 s) and the run a ConfigError ("window shorter than one frame period")
    class Behind(_Slow):
        def publish(self, step: LiveStep) -> None:
            self.frames.append(step.result.frame.index)
            time.sleep(0.03)

    with open_recording(recording) as rec:
        s = live(Config(), Replay(rec, speed=10.0), sinks=[Behind()], queue_frames=2)
    assert s.stopped == "end of stream" and s.frames > 0
