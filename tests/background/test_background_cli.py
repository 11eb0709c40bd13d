"""``crowdscan foreground`` end to end, its file format, and the real demo bag."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from crowdscan import app
from crowdscan.cli import main
from crowdscan.errors import InputError
from crowdscan.io.bagwrite import write_recording
from crowdscan.simulation import simulate
from crowdscan.worldpoints import read_foreground

REAL = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "real" / \
    "demo_stationary_simple_environment.bag"


@pytest.fixture(scope="module")
def lab_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    sim = simulate("lab", duration=16.0, seed=2)
    path = tmp_path_factory.mktemp("lab") / "lab.mcap"
    write_recording(path, sim.scanners, sim.scans)
    return path, sim


@pytest.mark.parametrize("method", ["reference", "occupancy"])
def test_foreground_command_writes_points(lab_bag, method, tmp_path) -> None:  # type: ignore[no-untyped-def]
    path, sim = lab_bag
    out = tmp_path / "fg"
    res = CliRunner().invoke(main, ["foreground", str(path), "--method", method,
                                    "--out", str(out)])
    assert res.exit_code == 0, res.output
    f = read_foreground(out / "foreground.npz")
    assert f.scanners == ("/scan_0", "/scan_1")
    assert len(f.frames) == f.frame_stamp_ns.shape[0] > 150
    assert np.all(np.diff(f.frame_stamp_ns) > 0)
    # the first pass over the whole recording: every frame is judged, from the first on
    assert f.ready.all()
    ready = np.flatnonzero(f.ready)
    n = np.array([len(f.frames[k]) for k in ready])
    assert n.mean() > 5                                  # people are seen ...
    # ... and they are people: look every written point up in the simulator's truth
    truth = {(s.scanner.name, s.stamp_ns): h for s, h in zip(sim.scans, sim.hit_id, strict=True)}
    on_person = np.array([
        truth[(f.scanners[int(sc)], int(st))][int(b)] >= 0
        for k in ready
        for sc, b, st in zip(f.frames[k].scanner_index, f.frames[k].beam, f.scan_stamp_ns[k],
                             strict=True)], dtype=bool)
    # (a short run: the full numbers are in test_background_simulated)
    assert on_person.size == n.sum() and on_person.mean() >= 0.98
    assert (out / "foreground.toml").read_text().count(method) >= 1


@pytest.mark.parametrize("method", ["reference", "occupancy"])
def test_foreground_command_as_a_stream(lab_bag, method, tmp_path) -> None:  # type: ignore[no-untyped-def]
    # --no-first-pass: the file judged as live scanners are, blind for the first
    # bootstrap_time = 1 s (reference) or learn_time = 15 s (occupancy)
    path, _ = lab_bag
    out = tmp_path / "fg"
    res = CliRunner().invoke(main, ["foreground", str(path), "--method", method,
                                    "--no-first-pass", "--out", str(out)])
    assert res.exit_code == 0, res.output
    f = read_foreground(out / "foreground.npz")
    t = (f.frame_stamp_ns - f.frame_stamp_ns[0]) / 1e9
    blind = 1.0 if method == "reference" else 15.0
    assert not f.ready[t < blind - 0.1].any() and f.ready[t >= blind + 0.1].all()
    assert all(len(f.frames[k]) == 0 for k in np.flatnonzero(~f.ready))


def test_foreground_command_errors(lab_bag, tmp_path) -> None:  # type: ignore[no-untyped-def]
    path, sim = lab_bag
    short = tmp_path / "short.mcap"
    write_recording(short, sim.scanners, [s for s in sim.scans if s.time < 0.5])
    res = CliRunner().invoke(main, ["foreground", str(short), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert f"{short}: topic /scan_0: too few scans to learn a background: 7 < min_scans = 10" \
        in res.output
    assert not (tmp_path / "o" / "foreground.npz").exists()
    res = CliRunner().invoke(main, ["foreground", str(path), "--method", "occupancy",
                                    "--learn", str(path), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "--learn is for --method reference only" in res.output
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(InputError, match="not a crowdscan foreground file"):
        read_foreground(bad)


def test_foreground_learn_from_separate_recording(lab_bag, tmp_path) -> None:  # type: ignore[no-untyped-def]
    path, _ = lab_bag
    res = CliRunner().invoke(main, ["foreground", str(path), "--learn", str(path),
                                    "--out", str(tmp_path / "fg")])
    assert res.exit_code == 0, res.output
    f = read_foreground(tmp_path / "fg" / "foreground.npz")
    assert f.ready.all()                                  # learnt before the first frame


@pytest.mark.skipif(not REAL.exists(), reason="shared demo bag not available")
@pytest.mark.parametrize("method", ["reference", "occupancy"])
def test_real_bag_walls_removed_legs_kept(method: str, tmp_path: Path) -> None:
    out = tmp_path / "fg"
    res = CliRunner().invoke(main, ["foreground", str(REAL), "--method", method,
                                    "--out", str(out)])
    assert res.exit_code == 0, res.output
    f = read_foreground(out / "foreground.npz")
    ready = np.flatnonzero(f.ready)
    n = np.array([len(f.frames[k]) for k in ready])
    # 2–3 people walking at leg height, ~175 valid returns per scan: legs ≈ 10–30 % of them
    assert 20 <= np.median(n) <= 50, np.median(n)
    assert np.percentile(n, 5) >= 5                        # legs almost always seen
    beams = np.concatenate([f.frames[k].beam for k in ready])
    per_beam = np.bincount(beams, minlength=512) / ready.size
    # walls are gone: apart from a few range-limit beams, no beam is foreground most of the time
    assert (per_beam > 0.5).sum() <= 8, np.flatnonzero(per_beam > 0.5)


def test_occupancy_background_through_track_count_detect(tmp_path: Path) -> None:
    """``--background occupancy`` ([R] §3) behind every command that uses a background:
    the results are written, say so in config.toml, and measure up (seeded; measured:
    lab count fused mean|Δn| 0.515, lab bodies MOTA 0.929, hall legs MOTA 0.797,
    hall detection ratio 0.844 / 0.837 in situation I / II)."""
    app.simulate("lab", tmp_path / "lab", duration=12.0, seed=2)
    app.simulate("hall", tmp_path / "hall", duration=8.0, seed=2)
    runner = CliRunner()

    def run(*args: object) -> str:
        res = runner.invoke(main, [str(a) for a in args])
        assert res.exit_code == 0, res.output
        return res.output

    occ = ("--background", "occupancy")
    run("count", tmp_path / "lab" / "recording.mcap", "--out", tmp_path / "c", *occ)
    rep = json.loads(run("evaluate-count", tmp_path / "c" / "counts.csv",
                         tmp_path / "lab" / "gt.csv", "--json", "--start", "2"))
    assert rep["scanners"]["fused"]["mean_abs"] < 0.55, rep
    run("track", tmp_path / "lab" / "recording.mcap", "--out", tmp_path / "tl", "--mode",
        "bodies", *occ)
    assert json.loads(run("evaluate", tmp_path / "tl" / "tracks.csv", tmp_path / "lab" / "gt.csv",
                          "--json", "--start", "2"))["mota"] > 0.9
    run("track", tmp_path / "hall" / "recording.mcap", "--out", tmp_path / "th", *occ)
    assert json.loads(run("evaluate", tmp_path / "th" / "tracks.csv",
                          tmp_path / "hall" / "gt.csv", "--json", "--start", "2"))["mota"] > 0.77
    run("detect", tmp_path / "hall" / "recording.mcap", "--out", tmp_path / "d", *occ)
    det = json.loads(run("evaluate-detection", tmp_path / "d" / "detections.csv",
                         tmp_path / "hall" / "gt.csv", "--json", "--start", "2"))
    ratio = {k: v["ratio_mean"] for k, v in det["situation"].items()}
    assert ratio["I"] > 0.82 and ratio["II"] > 0.81, ratio
    for out in ("c", "tl", "th", "d"):
        assert 'background = "occupancy"' in (tmp_path / out / "config.toml").read_text(), out
