"""Simulate → track → evaluate, through the library and the CLI, with metric floors."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from crowdscan.cli import main
from crowdscan.config import Config
from crowdscan.evaluation.tracking import Hypotheses, evaluate_tracking
from crowdscan.pipeline import Pipeline, frames_of
from crowdscan.simulation import simulate

LEARN = 2.0  # a short reference-background window keeps the test short


def _config(mode: str) -> Config:
    cfg = Config().with_pipeline(mode=mode)
    return cfg.replace(reference=dataclasses.replace(cfg.reference, learn_time=LEARN))


def _track(sim, cfg):
    pipe = Pipeline.from_config(cfg, sim.scanners)
    rows, times = [], []
    for res in pipe.run(frames_of(sim.scans, sim.frames)):
        t = res.frame.stamp_ns / 1e9
        times.append(t)
        rows += [(t, e.id, e.state[0], e.state[1]) for e in res.tracks]
        assert set(res.timings) >= {"background", "points", "detect", "track"}
    a = np.array(rows, dtype=float).reshape(-1, 4)
    return Hypotheses(a[:, 0], a[:, 1].astype(np.int64), a[:, 2], a[:, 3]), np.array(times)


def _after(gt, start):
    return gt.select(np.flatnonzero(gt.time >= gt.time.min() + start))


@pytest.fixture(scope="module")
def hall():
    return simulate("hall", duration=14.0, seed=3)


def test_hall_legs_mode_mota_floor(hall) -> None:
    assert np.unique(hall.gt.time, return_counts=True)[1].max() >= 40
    hyp, times = _track(hall, _config("legs"))
    m = evaluate_tracking(hyp, _after(hall.gt, LEARN + 2.0), frame_times=times)
    # measured: MOTA 0.813, MOTP 0.080 m, IDF1 0.892, 2 ID switches (the first
    # seconds after the short learning window hold most of the misses)
    assert m.mota > 0.75, m
    assert m.motp < 0.12
    assert m.idf1 > 0.8


def test_seeded_pipeline_runs_are_identical(hall) -> None:
    cfg = _config("legs")
    a, _ = _track(hall, cfg)
    b, _ = _track(hall, cfg)
    for name in ("time", "track_id", "x", "y"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_lab_bodies_mode_mota_floor() -> None:
    sim = simulate("lab", duration=12.0, seed=2)
    hyp, times = _track(sim, _config("bodies"))
    m = evaluate_tracking(hyp, _after(sim.gt, LEARN + 1.0), frame_times=times)
    assert m.mota > 0.6, m


def test_cli_simulate_track_evaluate(tmp_path: Path) -> None:
    runner = CliRunner()
    sim_dir, out = tmp_path / "sim", tmp_path / "out"
    r = runner.invoke(main, ["simulate", "hall", "--out", str(sim_dir), "--duration", "8",
                             "--seed", "1", "--quiet"])
    assert r.exit_code == 0, r.output
    cfg = tmp_path / "cfg.toml"
    cfg.write_text(f"[background.reference]\nlearn_time = {LEARN}\n")
    r = runner.invoke(main, ["track", str(sim_dir / "recording.mcap"), "--scanners",
                             str(sim_dir / "scanners.toml"), "--out", str(out), "--config",
                             str(cfg)])
    assert r.exit_code == 0, r.output
    for name in ("tracks.csv", "counts.csv", "config.toml"):
        assert (out / name).exists()
    # the effective configuration reads back and says what ran
    eff = Config.load(out / "config.toml")
    assert eff.reference.learn_time == LEARN and eff.pipeline.mode == "legs"
    r = runner.invoke(main, ["evaluate", str(out / "tracks.csv"), str(sim_dir / "gt.csv"),
                             "--json", "--start", str(LEARN + 2.0)])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    # measured (seed 1): MOTA 0.804, IDF1 0.887, [C] success 0.808 (9 missed, 1 swapped)
    assert d["mota"] > 0.78 and d["idf1"] > 0.86, d
    assert d["success_ratio"] > 0.78 and d["failures"]["missed"] <= 10, d
    r = runner.invoke(main, ["evaluate", str(out / "tracks.csv"), str(sim_dir / "gt.csv")])
    assert r.exit_code == 0 and "MOTA" in r.output and "success ratio" in r.output


def test_cli_errors_are_one_line(tmp_path: Path) -> None:
    from crowdscan.io.bagwrite import write_recording

    runner = CliRunner()
    lab = simulate("lab", duration=0.5, seed=1, scanners=1)
    write_recording(tmp_path / "empty.mcap", lab.scanners, [])
    r = runner.invoke(main, ["track", str(tmp_path / "empty.mcap"), "--out", str(tmp_path / "e")])
    assert r.exit_code == 2 and "no messages" in r.output and r.output.count("\n") == 1
    write_recording(tmp_path / "one.mcap", lab.scanners, lab.scans[:1])
    r = runner.invoke(main, ["track", str(tmp_path / "one.mcap"), "--out", str(tmp_path / "o1"),
                             "--mode", "bodies"])
    # too short for the first pass to learn a background from
    assert r.exit_code == 2 and "too few scans to learn a background: 1 < min_scans" in r.output
    assert not (tmp_path / "o1" / "tracks.csv").exists()
    # as a stream it is processed: nothing learned, nothing tracked
    r = runner.invoke(main, ["track", str(tmp_path / "one.mcap"), "--out", str(tmp_path / "o1"),
                             "--mode", "bodies", "--no-first-pass"])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "o1" / "tracks.csv").read_text().count("\n") == 1  # header only
    tracks = tmp_path / "tracks.csv"
    tracks.write_text("time,track_id,x,y,vx,vy,existence\n0.000000000,1,0.0,0.0,0.0,0.0,1.0\n")
    bad_gt = tmp_path / "gt.csv"
    bad_gt.write_text("time,id,x,y\n0.0,1,0.0,0.0\n")
    r = runner.invoke(main, ["evaluate", str(tracks), str(bad_gt)])
    assert r.exit_code == 2
    assert "missing column 'person_id'" in r.output and r.output.count("\n") == 1
    r = runner.invoke(main, ["track", str(tmp_path / "nope.bag"), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and "nope.bag" in r.output
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[tracker.motion]\nq = -1.0\n")
    r = runner.invoke(main, ["track", str(tmp_path / "nope.bag"), "--out", str(tmp_path / "o"),
                             "--config", str(cfg)])
    assert r.exit_code == 2 and "q = -1.0" in r.output
    # a key of the old flat [tracker] table names its new table
    cfg.write_text("[tracker]\nq = 0.1\n")
    r = runner.invoke(main, ["track", str(tmp_path / "nope.bag"), "--out", str(tmp_path / "o"),
                             "--config", str(cfg)])
    assert r.exit_code == 2 and "q has moved: set it in [tracker.motion]" in r.output
