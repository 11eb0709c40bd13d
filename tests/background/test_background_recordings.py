"""The default background start on recording files, end to end: the edge cases of issue 17.

Each test states its expected outcome:

- a recording empty of people: no track, no count;
- one full of people from the first frame: tracks from the first frame, within
  the tracker's confirmation time;
- a box that appears at t = 20 s of 60 s: not there before (no foreground),
  foreground from 20 s for ``absorb_time`` (30 s) of scans, background after;
- a very short recording (5 s): tracked as a long one is;
- someone standing still throughout: background by default (nothing tells
  them from furniture), foreground with ``--learn EMPTY``.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from bgsynth import cast, make_scanner, scan_at
from click.testing import CliRunner

from crowdscan.cli import main
from crowdscan.io.bagwrite import write_recording
from crowdscan.simulation import simulate, write_simulation
from crowdscan.types import Scanner
from crowdscan.worldpoints import read_foreground

BOX = (2.0, 0.0, 0.3)
STANDER = (0.5, 2.5, 0.15)


def run(*args: object) -> str:
    res = CliRunner().invoke(main, [str(a) for a in args])
    assert res.exit_code == 0, res.output
    return res.output


def rows(path: Path) -> list[dict[str, str]]:
    with open(path) as f:
        return list(csv.DictReader(f))


def _walker(t: float) -> tuple[float, float, float]:
    return (2.5 + 0.8 * np.cos(0.5 * t), -2.5 + 0.8 * np.sin(0.5 * t), 0.1)


def _room(path: Path, seconds: float, people, seed: int = 1) -> Scanner:  # type: ignore[no-untyped-def]
    """A synthetic 10 Hz recording of a round room of 5 m; ``people(t)`` → discs."""
    sc = make_scanner(rate=10.0)
    rng = np.random.default_rng(seed)
    scans = [scan_at(sc, k, cast(sc, 5.0, people(k / 10.0), rng)[0])
             for k in range(round(10 * seconds))]
    write_recording(path, [sc], scans)
    return sc


def _near(points: object, xy: tuple[float, float], r: float) -> int:
    p = np.asarray(points.xy)  # type: ignore[attr-defined]
    return int(np.count_nonzero(np.hypot(p[:, 0] - xy[0], p[:, 1] - xy[1]) < r)) if len(p) else 0


def test_empty_of_people_gives_no_track_and_no_count(tmp_path: Path) -> None:
    write_simulation(simulate("crowd", duration=10.0, seed=3, people=0), tmp_path / "c")
    run("track", tmp_path / "c" / "recording.mcap", "--out", tmp_path / "t")
    assert rows(tmp_path / "t" / "tracks.csv") == []
    assert all(float(r["count"]) == 0 for r in rows(tmp_path / "t" / "counts.csv"))
    write_simulation(simulate("lab", duration=10.0, seed=3, people=0), tmp_path / "l")
    run("count", tmp_path / "l" / "recording.mcap", "--out", tmp_path / "n")
    counts = [float(r["count"]) for r in rows(tmp_path / "n" / "counts.csv")]
    assert len(counts) > 300 and max(counts) < 0.5


def test_full_of_people_from_the_first_frame_is_tracked_from_the_start(tmp_path: Path) -> None:
    sim = simulate("crowd", duration=6.0, seed=4, people=40)
    write_simulation(sim, tmp_path / "c")
    run("track", tmp_path / "c" / "recording.mcap", "--out", tmp_path / "t")
    tracks = rows(tmp_path / "t" / "tracks.csv")
    t0 = sim.scans[0].time
    first = min(float(r["time"]) for r in tracks) - t0
    assert first < 1.0                   # the tracker's confirmation, not a learning window
    early = [r for r in tracks if float(r["time"]) - t0 < 1.0]
    assert len(early) / len({r["time"] for r in early}) > 15    # half of them in the 1st second
    # from 2 s on, nearly every one of the 40 is tracked in every frame (measured: 39.9)
    late = [r for r in tracks if float(r["time"]) - t0 >= 2.0]
    assert len(late) / len({r["time"] for r in late}) > 38
    # the stream start (live scanners) is blind for its first second only
    run("track", tmp_path / "c" / "recording.mcap", "--out", tmp_path / "s", "--no-first-pass",
        "--causal")
    stream = rows(tmp_path / "s" / "tracks.csv")
    assert stream and min(float(r["time"]) for r in stream) - t0 >= 1.0


def test_box_appearing_mid_way_is_absorbed_after_absorb_time(tmp_path: Path) -> None:
    _room(tmp_path / "r.mcap", 60.0, lambda t: ([BOX] if t >= 20 else []) + [_walker(t)])
    run("foreground", tmp_path / "r.mcap", "--out", tmp_path / "fg")
    f = read_foreground(tmp_path / "fg" / "foreground.npz")
    t = (f.frame_stamp_ns - f.frame_stamp_ns[0]) / 1e9
    on_box = np.array([_near(p, BOX[:2], 0.45) for p in f.frames])
    assert f.ready.all()
    assert not on_box[t < 20].any()                     # before: the box is not there
    assert np.all(on_box[(t >= 20) & (t < 49.8)] >= 5)   # then foreground for 30 s ...
    assert not on_box[t >= 50.0].any()                   # ... and background after
    walker = np.array([_near(p, _walker(tk)[:2], 0.3) for p, tk in zip(f.frames, t,
                                                                       strict=True)])
    assert np.all(walker > 0)                           # the walker throughout


def test_very_short_recording_is_tracked(tmp_path: Path) -> None:
    sim = simulate("crowd", duration=5.0, seed=5, people=200)
    write_simulation(sim, tmp_path / "c")
    run("track", tmp_path / "c" / "recording.mcap", "--out", tmp_path / "t")
    m = json.loads(run("evaluate", tmp_path / "t" / "tracks.csv", tmp_path / "c" / "gt.csv",
                       "--json"))
    # measured 0.683 / 0.787 (with --learn: 0.742 / 0.832)
    assert m["mota"] > 0.65 and m["idf1"] > 0.75, m


@pytest.mark.parametrize("learn", [False, True])
def test_someone_standing_throughout(tmp_path: Path, learn: bool) -> None:
    _room(tmp_path / "r.mcap", 20.0, lambda t: [STANDER, _walker(t)])
    _room(tmp_path / "empty.mcap", 2.0, lambda t: [], seed=2)
    extra = ("--learn", tmp_path / "empty.mcap") if learn else ()
    run("foreground", tmp_path / "r.mcap", "--out", tmp_path / "fg", *extra)
    f = read_foreground(tmp_path / "fg" / "foreground.npz")
    on = np.array([_near(p, STANDER[:2], 0.3) for p in f.frames])
    if learn:
        assert np.all(on >= 5)               # the empty scene says it is not furniture
    else:
        assert not on.any()                  # background, as furniture would be
    run("track", tmp_path / "r.mcap", "--out", tmp_path / "t", *extra)
    near = [r for r in rows(tmp_path / "t" / "tracks.csv")
            if np.hypot(float(r["x"]) - STANDER[0], float(r["y"]) - STANDER[1]) < 0.4]
    assert (len(near) > 150) == learn
