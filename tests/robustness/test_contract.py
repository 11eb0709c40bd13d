"""The README's contract, case by case: one line on stderr naming what and where, exit 2,
outputs written completely or not at all — for every command, as a hostile user tries it.

Each case builds its bad input in ``tmp_path`` from small seeded simulations (no
``../shared`` needed) and runs the CLI in-process.  ``docs/reliability.md`` lists the
cases with the outcome each must have.
"""

from __future__ import annotations

import errno
import os
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from crowdscan import app
from crowdscan.cli import main
from crowdscan.io.results import read_tracks_csv

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "io"))
from io_helpers import write_raw_ros2

S = 10**9


@dataclass(frozen=True)
class World:
    """The good inputs the bad ones are made from (module scope, seeded)."""

    hall: Path      # simulate hall, 6 s: recording.mcap, background.mcap, gt.csv, scanners.toml
    hallres: Path   # track --learn: tracks.csv, counts.csv, config.toml
    halldet: Path   # detect --learn: detections.csv
    lab: Path       # simulate lab, 6 s
    labres: Path    # count: counts.csv


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> World:
    root = tmp_path_factory.mktemp("contract")
    w = World(root / "hall", root / "hallres", root / "halldet", root / "lab", root / "labres")
    app.simulate("hall", w.hall, duration=6.0, seed=1)
    app.simulate("lab", w.lab, duration=6.0, seed=1)
    runner = CliRunner()
    for args in (["track", w.hall / "recording.mcap", "--out", w.hallres, "--learn",
                  w.hall / "background.mcap"],
                 ["detect", w.hall / "recording.mcap", "--out", w.halldet, "--learn",
                  w.hall / "background.mcap"],
                 ["count", w.lab / "recording.mcap", "--out", w.labres, "--learn",
                  w.lab / "background.mcap"]):
        res = runner.invoke(main, [str(a) for a in args])
        assert res.exit_code == 0, res.output
    return w


def raw(tmp: Path, n: int = 30, name: str = "bag", **over: object) -> Path:
    """A ROS2 bag of ``n`` 10-beam scans at 10 Hz with the given LaserScan fields."""
    return write_raw_ros2(tmp / name, [("/scan_0", S + i * S // 10, dict(over))
                                       for i in range(n)])


def text(tmp: Path, name: str, content: str) -> Path:
    p = tmp / name
    p.write_text(content)
    return p


def shifted(src: Path, dst: Path, seconds: float, column: int = 0) -> Path:
    """A copy of a CSV with its time column moved by ``seconds`` (another recording's clock)."""
    lines = src.read_text().splitlines()
    out = [lines[0]]
    for line in lines[1:]:
        f = line.split(",")
        f[column] = f"{float(f[column]) + seconds:.9f}"
        out.append(",".join(f))
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_text("\n".join(out) + "\n")
    return dst


# a case: (tmp, world) → (argv, regex the one stderr line must match, paths that must not exist)
Made = tuple[list[object], str, list[Path]]
Case = Callable[[Path, World], Made]
CASES: dict[str, Case] = {}


def case(name: str) -> Callable[[Case], Case]:
    def register(fn: Case) -> Case:
        CASES[name] = fn
        return fn
    return register


def rec(w: World) -> Path:
    return w.hall / "recording.mcap"


# ----------------------------------------------------------------- recordings
@case("recording missing (and no empty --out left)")
def _c1(t: Path, w: World) -> Made:
    return ["track", t / "nope.mcap", "--out", t / "o"], r"nope\.mcap: no such file", [t / "o"]


@case("recording is a folder without metadata.yaml")
def _c2(t: Path, w: World) -> Made:
    (t / "folder").mkdir()
    return (["track", t / "folder", "--out", t / "o"],
            r"folder: not a ROS bag: folder without metadata\.yaml", [t / "o"])


@case("recording is a FIFO (no read that blocks)")
def _c3(t: Path, w: World) -> Made:
    os.mkfifo(t / "pipe.mcap")
    return (["info", t / "pipe.mcap"], r"pipe\.mcap: not a ROS bag: not a regular file", [])


@case("recording is a text file")
def _c4(t: Path, w: World) -> Made:
    return (["count", text(t, "notes.bag", "hello\n"), "--out", t / "o"],
            r"notes\.bag: not a ROS bag", [t / "o"])


@case("recording truncated")
def _c5(t: Path, w: World) -> Made:
    data = rec(w).read_bytes()
    (t / "half.mcap").write_bytes(data[: len(data) // 3])
    return (["track", t / "half.mcap", "--out", t / "o"],
            r"half\.mcap: cannot read recording \(truncated or damaged\?\)", [t / "o"])


@case("recording without a LaserScan topic")
def _c6(t: Path, w: World) -> Made:
    return (["detect", write_raw_ros2(t / "bag", [], other_topics=True), "--out", t / "o"],
            r"bag: no sensor_msgs/LaserScan topic \(topics: /chatter\)", [t / "o"])


@case("--topic not in the recording")
def _c7(t: Path, w: World) -> Made:
    return (["info", rec(w), "--topic", "/front"],
            r"recording\.mcap: topic /front: not in the recording", [])


@case("beam count changes mid-recording (no stray line before the error)")
def _c8(t: Path, w: World) -> Made:
    msgs = [("/scan_0", S + i * S // 10, {}) for i in range(60)]
    msgs.append(("/scan_0", 7 * S, {"ranges": np.ones(11)}))
    return (["track", write_raw_ros2(t / "bag", msgs), "--out", t / "o"],
            r"bag: topic /scan_0: scan 60: beam count changed from 10 to 11", [t / "o"])


@case("angle_increment = 0")
def _c9(t: Path, w: World) -> Made:
    return (["info", raw(t, angle_increment=0.0)], r"topic /scan_0: scan 0: angle_increment is 0",
            [])


@case("NaN angle_min")
def _c10(t: Path, w: World) -> Made:
    return (["info", raw(t, angle_min=float("nan"))], r"topic /scan_0: scan 0: angle_min is nan",
            [])


@case("field of view 2,928° (increment 0.1 rad × 512 beams)")
def _c11(t: Path, w: World) -> Made:
    return (["track", raw(t, angle_increment=0.1, ranges=np.full(512, 2.0)), "--out", t / "o"],
            r"bag: topic /scan_0: scan 0: field of view 2927\.8° \(angle_increment 0\.1 rad × "
            r"511 steps\) exceeds 360°", [t / "o"])


@case("range_max = NaN")
def _c12(t: Path, w: World) -> Made:
    return (["info", raw(t, range_max=float("nan"))], r"topic /scan_0: scan 0: range_max is nan",
            [])


@case("range_min negative")
def _c13(t: Path, w: World) -> Made:
    return (["info", raw(t, range_min=-1.0)],
            r"topic /scan_0: scan 0: range_min is -1\.0, must be finite and >= 0", [])


@case("scan_time of a 5 kHz scanner")
def _c14(t: Path, w: World) -> Made:
    return (["info", raw(t, scan_time=0.0002)],
            r"topic /scan_0: scan 0: scan_time 0\.0002 s is a rate outside 0\.1–1000 Hz", [])


@case("stamps 0.2 ms apart (a 5 kHz rate)")
def _c15(t: Path, w: World) -> Made:
    msgs = [("/scan_0", S + i * 200_000, {}) for i in range(30)]
    return (["info", write_raw_ros2(t / "bag", msgs)],
            r"topic /scan_0: scan 9: its first 10 stamps are 0\.0002 s apart: a rate of 5000 Hz",
            [])


@case("stamps 20 s apart (a 0.05 Hz rate)")
def _c16(t: Path, w: World) -> Made:
    msgs = [("/scan_0", S + i * 20 * S, {}) for i in range(12)]
    return (["info", write_raw_ros2(t / "bag", msgs)],
            r"topic /scan_0: scan 9: .* a rate of 0\.05 Hz, outside", [])


@case("a stamp 2 s back in time (beyond the 0.5 s reorder window)")
def _c17(t: Path, w: World) -> Made:
    stamps = [10 * S + i * S // 10 for i in range(40)] + [12 * S - S // 10]
    msgs = [("/scan_0", s, {}) for s in stamps]
    return (["track", write_raw_ros2(t / "bag", msgs), "--out", t / "o"],
            r"topic /scan_0: scan 40: stamp 11\.900000 s goes back 2\.000000 s behind", [t / "o"])


@case("two scanners without poses")
def _c18(t: Path, w: World) -> Made:
    msgs = [(f"/scan_{k}", S + i * S // 10 + k, {}) for i in range(20) for k in (0, 1)]
    return (["track", write_raw_ros2(t / "bag", msgs), "--out", t / "o"],
            r"bag: topic /scan_0: no pose for frame 'scan_0_link': 2 scanners", [t / "o"])


@case("--scanners with an unknown key")
def _c19(t: Path, w: World) -> Made:
    bad = text(t, "poses.toml", (w.hall / "scanners.toml").read_text() + "z = 1.0\n")
    return (["track", rec(w), "--scanners", bad, "--out", t / "o"],
            r"poses\.toml: \[\[scanner\]\] 3: unknown key 'z'", [t / "o"])


@case("--scanners file missing")
def _c20(t: Path, w: World) -> Made:
    return (["count", rec(w), "--scanners", t / "no.toml", "--out", t / "o"],
            r"no\.toml: no such file", [t / "o"])


@case("--learn recording missing")
def _c21(t: Path, w: World) -> Made:
    return (["track", rec(w), "--learn", t / "empty.mcap", "--out", t / "o"],
            r"empty\.mcap: no such file", [t / "o"])


@case("--learn recording of other scanners")
def _c22(t: Path, w: World) -> Made:
    return (["track", rec(w), "--learn", w.lab / "background.mcap", "--out", t / "o"],
            r"lab/background\.mcap: scanners \['/scan_0', '/scan_1'\] differ", [t / "o"])


@case("--learn recording of only invalid returns (named, not the tracked one)")
def _c23(t: Path, w: World) -> Made:
    one = raw(t, 40, ranges=np.full(10, np.nan))
    good = raw(t, 200, name="good")
    return (["track", good, "--learn", one, "--out", t / "o"],
            rf"{re.escape(str(one))}: topic /scan_0: all 400 returns of the learning "
            "window are invalid", [t / "o"])


@case("recording whose learning window is all invalid (named)")
def _c24(t: Path, w: World) -> Made:
    bad = raw(t, 150, ranges=np.full(10, np.nan))
    return (["detect", bad, "--out", t / "o"],
            rf"{re.escape(str(bad))}: topic /scan_0: all \d+ returns of the learning window are "
            r"invalid", [t / "o"])


@case("--learn with --background occupancy")
def _c25(t: Path, w: World) -> Made:
    return (["detect", rec(w), "--background", "occupancy", "--learn",
             w.hall / "background.mcap", "--out", t / "o"],
            r"background\.mcap: --learn is for --background reference only", [t / "o"])


# ----------------------------------------------------------------- configuration
@case("--config missing")
def _c26(t: Path, w: World) -> Made:
    return (["track", rec(w), "--config", t / "none.toml", "--out", t / "o"],
            r"none\.toml: no such file", [t / "o"])


@case("--config not TOML")
def _c27(t: Path, w: World) -> Made:
    return (["track", rec(w), "--config", text(t, "c.toml", "[pipeline\n"), "--out", t / "o"],
            r"c\.toml: not valid TOML", [t / "o"])


@case("--config unknown table")
def _c28(t: Path, w: World) -> Made:
    return (["count", rec(w), "--config", text(t, "c.toml", "[nope]\nx = 1\n"),
             "--out", t / "o"],
            r"c\.toml: unknown table 'nope' \(known: background, evaluation", [t / "o"])


@case("--config unknown key")
def _c29(t: Path, w: World) -> Made:
    return (["track", rec(w), "--config", text(t, "c.toml", "[pipeline]\nspeed = 1\n"),
             "--out", t / "o"], r"c\.toml: \[pipeline\] unknown key 'speed'", [t / "o"])


@case("--config wrong type")
def _c30(t: Path, w: World) -> Made:
    return (["track", rec(w), "--config", text(t, "c.toml", '[pipeline]\nseed = "one"\n'),
             "--out", t / "o"], r"c\.toml: \[pipeline\] seed = 'one': expected int", [t / "o"])


@case("[pipeline] seed = -1")
def _c31(t: Path, w: World) -> Made:
    return (["track", rec(w), "--config", text(t, "c.toml", "[pipeline]\nseed = -1\n"),
             "--out", t / "o"], r"c\.toml: \[pipeline\] seed = -1 must be >= 0", [t / "o"])


@case("[tracker.motion] q = 1e308")
def _c32(t: Path, w: World) -> Made:
    return (["track", rec(w), "--config", text(t, "c.toml", "[tracker.motion]\nq = 1e308\n"),
             "--out", t / "o"],
            r"c\.toml: \[tracker\.motion\] q = 1e\+308 must be in \(0, 100\] m² s⁻³", [t / "o"])


@case("[tracker.detection] sigma_along = 1e100")
def _c33(t: Path, w: World) -> Made:
    return (["track", rec(w), "--config",
             text(t, "c.toml", "[tracker.detection]\nsigma_along = 1e100\n"), "--out", t / "o"],
            r"\[tracker\.detection\] sigma_along = 1e\+100 must be in \(0, 10\] m", [t / "o"])


@case("[tracker] q (the key moved to [tracker.motion])")
def _c34(t: Path, w: World) -> Made:
    return (["track", rec(w), "--config", text(t, "c.toml", "[tracker]\nq = 0.2\n"),
             "--out", t / "o"], r"\[tracker\] q has moved: set it in \[tracker\.motion\]",
            [t / "o"])


# ----------------------------------------------------------------- outputs
@case("--out is a file")
def _c35(t: Path, w: World) -> Made:
    f = text(t, "taken", "x\n")
    return (["track", rec(w), "--out", f],
            r"taken: cannot create output folder: a file of that name exists", [])


@case("--out below a file")
def _c36(t: Path, w: World) -> Made:
    f = text(t, "taken", "x\n")
    return (["detect", rec(w), "--out", f / "sub"], r"taken/sub: cannot create output folder",
            [])


# ----------------------------------------------------------------- evaluate
@case("evaluate: tracks missing")
def _c37(t: Path, w: World) -> Made:
    return (["evaluate", t / "tracks.csv", w.hall / "gt.csv"], r"tracks\.csv: no such file", [])


@case("evaluate: ground truth without x")
def _c38(t: Path, w: World) -> Made:
    return (["evaluate", w.hallres / "tracks.csv", text(t, "gt.csv", "time,person_id,y\n")],
            r"gt\.csv: missing column 'x'", [])


@case("evaluate: ground truth with a word for a number")
def _c39(t: Path, w: World) -> Made:
    g = text(t, "gt.csv", "time,person_id,x,y\n0.1,1,two,3\n")
    return (["evaluate", w.hallres / "tracks.csv", g], r"gt\.csv: line 2: not a number", [])


@case("evaluate: tracks with x = nan (file and line named)")
def _c40(t: Path, w: World) -> Made:
    lines = (w.hallres / "tracks.csv").read_text().splitlines()
    f = lines[5].split(",")
    f[2] = "nan"
    lines[5] = ",".join(f)
    bad = text(t, "tracks.csv", "\n".join(lines) + "\n")
    return (["evaluate", bad, w.hall / "gt.csv"], r"tracks\.csv: line 6: x is nan", [])


@case("evaluate: ground truth of another recording")
def _c41(t: Path, w: World) -> Made:
    return (["evaluate", w.hallres / "tracks.csv", w.lab / "gt.csv"],
            r"hallres/counts\.csv: does not match .*lab/gt\.csv: only 0 % of its times .* "
            r"frame times", [])


@case("evaluate: ground truth of a span that does not overlap")
def _c42(t: Path, w: World) -> Made:
    g = shifted(w.hall / "gt.csv", t / "gt.csv", 1000.0)
    return (["evaluate", w.hallres / "tracks.csv", g],
            r"does not match .*gt\.csv: its times span .* \(overlap 0 % of the shorter, need "
            r"50 %\): not the same recording", [])


@case("evaluate: --counts of another run")
def _c43(t: Path, w: World) -> Made:
    return (["evaluate", w.hallres / "tracks.csv", w.hall / "gt.csv", "--counts",
             w.labres / "counts.csv"],
            r"tracks\.csv: does not match .*labres/counts\.csv: .* the counts's frame times", [])


@case("evaluate: --start after the ground truth")
def _c44(t: Path, w: World) -> Made:
    return (["evaluate", w.hallres / "tracks.csv", w.hall / "gt.csv", "--start", "100"],
            r"gt\.csv: no rows from 100\.0 s after its first time on", [])


@case("evaluate-count: counts of another recording (overlapping span)")
def _c45(t: Path, w: World) -> Made:
    return (["evaluate-count", w.hallres / "counts.csv", w.lab / "gt.csv"],
            r"hallres/counts\.csv: does not match .*lab/gt\.csv: only 0 %", [])


@case("evaluate-count: fewer hits columns than scanners")
def _c46(t: Path, w: World) -> Made:
    g = text(t, "gt.csv", "".join(
        line.rsplit(",", 1)[0] + "\n" if i else "time,person_id,x,y,vx,vy,hits,hits_0\n"
        for i, line in enumerate((w.lab / "gt.csv").read_text().splitlines())))
    return (["evaluate-count", w.labres / "counts.csv", g],
            r"gt\.csv: 1 hits_<k> columns for 2 scanners \(/scan_0, /scan_1\)", [])


@case("evaluate-detection: --start past the end")
def _c47(t: Path, w: World) -> Made:
    return (["evaluate-detection", w.halldet / "detections.csv", w.hall / "gt.csv", "--start",
             "100"], r"detections\.csv: start = 100\.000 s is after the ground truth's last "
                     "frame", [])


@case("evaluate-detection: detections of another recording")
def _c48(t: Path, w: World) -> Made:
    return (["evaluate-detection", w.halldet / "detections.csv", w.lab / "gt.csv"],
            r"detections\.csv: does not match .*lab/gt\.csv", [])


@case("evaluate-detection: tracks.csv given as detections")
def _c49(t: Path, w: World) -> Made:
    return (["evaluate-detection", w.hallres / "tracks.csv", w.hall / "gt.csv"],
            r"tracks\.csv: line 1: expected header 'time,x,y,intensity,new'", [])


# ----------------------------------------------------------------- plot, export
@case("plot tracks-count: ground truth of another recording")
def _c50(t: Path, w: World) -> Made:
    return (["plot", "tracks-count", w.hallres, "--gt", w.lab / "gt.csv", "--out", t / "f.png"],
            r"tracks\.csv: does not match .*lab/gt\.csv", [t / "f.png"])


@case("plot count-error: ground truth of another recording")
def _c51(t: Path, w: World) -> Made:
    return (["plot", "count-error", w.labres, "--gt", w.hall / "gt.csv", "--out", t / "f.png"],
            r"counts\.csv: does not match .*hall/gt\.csv", [t / "f.png"])


@case("plot: a needed file missing")
def _c52(t: Path, w: World) -> Made:
    return (["plot", "timings", w.hallres, "--out", t / "f.png"],
            r"figure 'timings' needs timings\.json, .* \(it holds: config\.toml, counts\.csv, "
            r"tracks\.csv\)", [t / "f.png"])


@case("plot: --time outside the recording")
def _c53(t: Path, w: World) -> Made:
    return (["plot", "static-dynamic", w.hallres, "--recording", rec(w), "--time", "99",
             "--out", t / "f.png"], r"--time 99\.000 s is outside the recording", [t / "f.png"])


@case("plot scene: results of another recording")
def _c54(t: Path, w: World) -> Made:
    return (["plot", "scene", w.hallres, "--recording", w.lab / "recording.mcap",
             "--out", t / "f.png"], r"tracks\.csv: does not match .*lab/recording\.mcap",
            [t / "f.png"])


@case("export: results folder without tracks.csv")
def _c55(t: Path, w: World) -> Made:
    return (["export", w.halldet, rec(w), "--mcap", t / "v" / "v.mcap"],
            r"halldet: results folder has no tracks\.csv \(it holds: config\.toml, "
            r"detections\.csv\)", [t / "v"])


@case("export: a recording that does not match")
def _c56(t: Path, w: World) -> Made:
    return (["export", w.hallres, w.lab / "recording.mcap", "--mcap", t / "v" / "v.mcap"],
            r"tracks\.csv: does not match .*lab/recording\.mcap", [t / "v"])


@case("export: --mcap is a folder")
def _c57(t: Path, w: World) -> Made:
    (t / "v").mkdir()
    return (["export", w.hallres, rec(w), "--mcap", t / "v"],
            r"v: is a folder, expected an \.mcap file path", [])


# ----------------------------------------------------------------- simulate, register
@case("simulate: unknown preset")
def _c58(t: Path, w: World) -> Made:
    return (["simulate", "mall", "--out", t / "s"], r"unknown preset 'mall'", [t / "s"])


@case("simulate: --duration 0")
def _c59(t: Path, w: World) -> Made:
    return (["simulate", "hall", "--duration", "0", "--out", t / "s"],
            r"--duration 0\.0: must be > 0", [t / "s"])


@case("simulate crowd --people 0")
def _c60(t: Path, w: World) -> Made:
    return (["simulate", "crowd", "--people", "0", "--out", t / "s"],
            r"--people 0: the crowd preset takes 1–500 people", [t / "s"])


@case("simulate crowd --people 501")
def _c61(t: Path, w: World) -> Made:
    return (["simulate", "crowd", "--people", "501", "--out", t / "s"],
            r"--people 501: the crowd preset takes 1–500 people", [t / "s"])


@case("simulate: a bad scene file")
def _c62(t: Path, w: World) -> Made:
    return (["simulate", "x", "--scene", text(t, "scene.toml", "[floor]\nsize = 3\n"),
             "--out", t / "s"], r"scene\.toml", [t / "s"])


@case("register: the initial poses name other scanners")
def _c63(t: Path, w: World) -> Made:
    return (["register", rec(w), "--initial", w.lab / "scanners.toml", "--out",
              t / "r" / "reg.toml"],
            r"lab/scanners\.toml: no \[\[scanner\]\] with topic '/scan_2', a scanner of "
            r".*hall/recording\.mcap: its pose is missing",
            [t / "r"])


# ----------------------------------------------------------------- usage
@case("usage: a missing argument")
def _c64(t: Path, w: World) -> Made:
    return ["track"], r"Missing argument 'RECORDING'\. \(see 'crowdscan track --help'\)", []


@case("usage: a bad choice")
def _c65(t: Path, w: World) -> Made:
    return (["track", rec(w), "--out", t / "o", "--mode", "feet"],
            r"Invalid value for '--mode': 'feet' is not one of 'legs', 'bodies'", [t / "o"])


@case("usage: an unknown command")
def _c66(t: Path, w: World) -> Made:
    return (["trak"], r"No such command 'trak'\. Did you mean 'track'\? \(see 'crowdscan "
            r"--help'\)", [])


@case("usage: an unknown option")
def _c67(t: Path, w: World) -> Made:
    return (["evaluate", "a", "b", "--maxdist", "1"],
            r"No such option '--maxdist'\. Did you mean '--max-dist'\? \(see 'crowdscan "
            r"evaluate --help'\)", [])


@case("usage: not a number")
def _c68(t: Path, w: World) -> Made:
    return (["evaluate", "a", "b", "--start", "soon"],
            r"Invalid value for '--start': 'soon' is not a valid float", [])


def one_line_error(args: list[object], pattern: str, absent: list[Path], tmp: Path) -> None:
    res = CliRunner().invoke(main, [str(a) for a in args])
    assert "Traceback" not in res.output and not isinstance(res.exception, AssertionError)
    assert res.exit_code == 2, (res.exit_code, res.output, res.exc_info)
    lines = res.stderr.splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("crowdscan: error: ")
    assert re.search(pattern, lines[0]), lines[0]
    assert not re.search(r"(\S+): \1: ", lines[0]), f"a name said twice: {lines[0]}"
    assert res.stdout == ""
    for p in absent:
        assert not p.exists(), f"{p} left behind"
    assert not [p for p in tmp.rglob("*.tmp")], "temp files left behind"


@pytest.mark.parametrize("name", list(CASES))
def test_one_line_exit_2_nothing_written(name: str, world: World, tmp_path: Path) -> None:
    args, pattern, absent = CASES[name](tmp_path, world)
    one_line_error(args, pattern, absent, tmp_path)


def test_a_full_disk_during_track_is_one_line(world: World, tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """ENOSPC when the results are flushed: one line naming the file, nothing left."""
    import crowdscan.io.atomic as atomic

    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(atomic.os, "fsync", full)
    one_line_error(["track", rec(world), "--out", tmp_path / "o"],
                   r"o/(tracks\.csv|counts\.csv|config\.toml): cannot write: No space left "
                   "on device", [tmp_path / "o"], tmp_path)


@pytest.mark.skipif(sys.platform != "linux", reason="needs mount(8) and tmpfs")
def test_a_really_full_disk(world: World, tmp_path: Path) -> None:
    """A 64 kB tmpfs (when this user may mount one): the kernel's own ENOSPC."""
    import subprocess
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)],
                      capture_output=True, check=False).returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    try:
        one_line_error(["track", rec(world), "--out", mnt / "o", "--learn",
                        world.hall / "background.mcap"],
                       r"o/(tracks|counts)\.csv: cannot write: No space left on device",
                       [mnt / "o"], mnt)
        assert list(mnt.iterdir()) == []
    finally:
        subprocess.run(["umount", str(mnt)], check=False)


def test_a_file_size_limit_in_a_subprocess(world: World, tmp_path: Path) -> None:
    """RLIMIT_FSIZE makes the kernel refuse the write (EFBIG): one line, exit 2, no temps."""
    import resource
    import signal
    import subprocess

    from kill_helpers import CROWDSCAN
    if not Path(CROWDSCAN).exists():
        pytest.skip("console script not installed")

    def limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))

    out = tmp_path / "o"
    done = subprocess.run([CROWDSCAN, "track", str(rec(world)), "--out", str(out), "--learn",
                           str(world.hall / "background.mcap")], capture_output=True,
                          text=True, preexec_fn=limit, check=False)
    assert done.returncode == 2, done.stderr
    assert re.fullmatch(r"crowdscan: error: .*o/(tracks|counts)\.csv: cannot write: File too "
                        r"large\n",
                        done.stderr), done.stderr
    assert not out.exists()


def test_results_of_one_recording_pass_every_pairing_check(world: World,
                                                           tmp_path: Path) -> None:
    """The checks refuse only wrong pairings: the right ones still run."""
    runner = CliRunner()
    for args in (["evaluate", world.hallres / "tracks.csv", world.hall / "gt.csv"],
                 ["evaluate-count", world.labres / "counts.csv", world.lab / "gt.csv"],
                 ["evaluate-detection", world.halldet / "detections.csv",
                  world.hall / "gt.csv"],
                 ["plot", "tracks-count", world.hallres, "--gt", world.hall / "gt.csv",
                  "--out", tmp_path / "a.png"],
                 ["export", world.hallres, rec(world), "--mcap", tmp_path / "v.mcap"]):
        res = runner.invoke(main, [str(a) for a in args])
        assert res.exit_code == 0, (args, res.output)
    assert len(read_tracks_csv(world.hallres / "tracks.csv")) > 100


def test_docs_reliability_lists_every_case() -> None:
    """docs/reliability.md's table has a row for every case here, by its name."""
    doc = (Path(__file__).resolve().parents[2] / "docs" / "reliability.md").read_text()
    rows = {line.split(" | ")[0].removeprefix("| ").replace("\\|", "|")
            for line in doc.splitlines() if line.startswith("| ")}
    missing = [name for name in CASES if name not in rows]
    assert not missing, f"docs/reliability.md has no row for: {missing}"
