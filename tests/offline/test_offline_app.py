"""``crowdscan track`` with the offline stage (the default) and ``--causal``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from crowdscan import app
from crowdscan.cli import main
from crowdscan.config import Config
from crowdscan.io.groundtruth import read_gt_csv
from crowdscan.io.results import FUSED, read_counts_csv, read_tracks_csv


@pytest.fixture(scope="module")
def recs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("offline")
    app.simulate("hall", root / "hall", duration=8.0, seed=3)
    app.simulate("lab", root / "lab", duration=8.0, seed=2)
    return {"hall": root / "hall", "lab": root / "lab"}


def cli(*args: object) -> tuple[int, str]:
    r = CliRunner().invoke(main, [str(a) for a in args])
    return r.exit_code, r.output


@pytest.mark.parametrize("rec", ["hall", "lab"])
def test_causal_is_the_causal_tracker_and_the_default_is_offline(recs: dict[str, Path],
                                                                  tmp_path: Path,
                                                                  rec: str) -> None:
    folder = recs[rec]
    mode = "legs" if rec == "hall" else "bodies"
    recording, empty = folder / "recording.mcap", folder / "background.mcap"
    code, out = cli("track", recording, "--out", tmp_path / "c", "--learn", empty, "--mode",
                    mode, "--causal")
    assert code == 0, out
    code, out = cli("track", recording, "--out", tmp_path / "o", "--learn", empty, "--mode",
                    mode, "--keep-causal")
    assert code == 0, out
    c, o = tmp_path / "c", tmp_path / "o"
    assert {p.name for p in c.iterdir()} == {"tracks.csv", "counts.csv", "config.toml"}
    assert {p.name for p in o.iterdir()} == {"tracks.csv", "tracks_causal.csv", "counts.csv",
                                             "config.toml"}
    # the causal rows, byte for byte, whichever way they were written
    assert (c / "tracks.csv").read_bytes() == (o / "tracks_causal.csv").read_bytes()
    assert (c / "tracks.csv").read_text().splitlines()[0] == "time,track_id,x,y,vx,vy,existence"
    assert not Config.load(c / "config.toml").offline.enabled
    assert Config.load(o / "config.toml").offline.enabled
    offline = read_tracks_csv(o / "tracks.csv")
    assert offline.interpolated is not None and len(offline) > 0
    # counts.csv: the fused rows count the offline rows of each frame; the scans' rows
    # are the causal run's
    before, after = read_counts_csv(c / "counts.csv"), read_counts_csv(o / "counts.csv")
    assert before.scanner == after.scanner
    np.testing.assert_array_equal(before.stamp_ns, after.stamp_ns)
    fused = np.array([n == FUSED for n in after.scanner])
    stamps = after.stamp_ns[fused]
    per_frame = np.searchsorted(stamps, offline.stamp_ns)
    np.testing.assert_array_equal(after.count[fused],
                                  np.bincount(per_frame, minlength=stamps.size))
    np.testing.assert_array_equal(before.count[~fused], after.count[~fused])
    assert "people from" in out


def test_library_summary_and_fusion_counts(recs: dict[str, Path], tmp_path: Path) -> None:
    # bodies mode with [R]'s fused count in counts.csv: the offline stage leaves it alone
    lab = recs["lab"]
    cfg = Config().with_pipeline(mode="bodies")
    s = app.track(cfg, lab / "recording.mcap", tmp_path / "o", learn=lab / "background.mcap",
                  fused_count="fusion")
    c = app.track(cfg.with_section("offline", enabled=False), lab / "recording.mcap",
                  tmp_path / "c", learn=lab / "background.mcap", fused_count="fusion")
    assert (tmp_path / "o" / "counts.csv").read_bytes() == (
        tmp_path / "c" / "counts.csv").read_bytes()
    assert s.offline is not None and c.offline is None
    assert s.causal_ids == c.track_ids == c.causal_ids
    assert s.track_ids == s.offline.people == np.unique(
        read_tracks_csv(tmp_path / "o" / "tracks.csv").track_id).size


def test_a_recording_without_people(recs: dict[str, Path], tmp_path: Path) -> None:
    # the empty scene tracked: no tracks, an offline tracks.csv of its header alone, and a
    # zero count for every frame
    empty = recs["hall"] / "background.mcap"
    code, out = cli("track", empty, "--out", tmp_path / "e", "--learn", empty)
    assert code == 0, out
    assert (tmp_path / "e" / "tracks.csv").read_text() == (
        "time,track_id,x,y,vx,vy,existence,interpolated\n")
    counts = read_counts_csv(tmp_path / "e" / "counts.csv")
    assert len(counts) > 0 and not counts.count.any()
    assert "0 people from 0 causal tracks" in out
    # that results folder judged against a recording with people: every person missed,
    # nothing false, and no error
    m = app.evaluate(Config(), tmp_path / "e" / "tracks.csv", recs["hall"] / "gt.csv",
                     counts=None)
    gt_rows = len(read_gt_csv(recs["hall"] / "gt.csv"))
    assert (m.misses, m.false_positives, m.id_switches) == (gt_rows, 0, 0)
    assert m.mota == 0.0 and m.idf1 == 0.0 and m.success_ratio == 0.0
    # a results folder without tracks.csv at all: exit 2, the file named
    code, out = cli("evaluate", tmp_path / "none" / "tracks.csv", recs["hall"] / "gt.csv")
    assert code == 2 and "none/tracks.csv: no such file" in out
