"""``crowdscan batch`` on a real LocalCluster (worker processes): outputs, index, resuming."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

pytest.importorskip("distributed", reason="crowdscan[batch] is not installed")
from click.testing import CliRunner

from crowdscan.analytics.presets import preset_zones
from crowdscan.app.batch import batch, result_name
from crowdscan.app.tracking import track
from crowdscan.cli import main
from crowdscan.config import Config
from crowdscan.io.tables import have_parquet, read_csv_table
from crowdscan.tomlio import dumps_toml

TRACK_FILES = ("tracks.csv", "counts.csv", "config.toml")


@pytest.fixture(scope="module")
def zones(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("zones") / "zones.toml"
    path.write_text(dumps_toml(preset_zones("corridor", (-10.0, 10.0, -1.5, 1.5)).to_dict()))
    return path


@pytest.fixture(scope="module")
def bad(tmp_path_factory: pytest.TempPathFactory, recordings: list[Path]) -> dict[str, Path]:
    """A corrupt recording (half of a real one) and a missing one."""
    root = tmp_path_factory.mktemp("bad")
    data = recordings[0].read_bytes()
    (root / "half.mcap").write_bytes(data[: len(data) // 2])
    return {"corrupt": root / "half.mcap", "missing": root / "gone.mcap"}


@pytest.fixture(scope="module")
def first_run(tmp_path_factory: pytest.TempPathFactory, recordings: list[Path],
              bad: dict[str, Path], config: Config, zones: Path) -> tuple[Path, object]:
    out = tmp_path_factory.mktemp("batch") / "out"
    recs = [recordings[0], bad["missing"], recordings[1], bad["corrupt"], recordings[2]]
    summary = batch(config, recs, out, zones=zones, workers=2)
    return out, summary


def test_every_recording_gets_a_row_and_failures_do_not_stop_the_others(
        first_run: tuple[Path, object], recordings: list[Path], bad: dict[str, Path]) -> None:
    out, s = first_run
    assert s.workers == 2                                            # type: ignore[attr-defined]
    index = read_csv_table(out / "index.csv")
    assert index["status"] == ["ok", "failed", "ok", "failed", "ok"]
    assert index["recording"][1] == str(bad["missing"])
    assert index["error"][1] == f"{bad['missing']}: cannot read: no such file"
    assert str(bad["corrupt"]) in index["error"][3] or "mcap" in index["error"][3].lower()
    assert "\n" not in index["error"][3] and index["error"][3]
    assert (out / "index.parquet").is_file() == have_parquet()
    for k in (0, 2, 4):
        folder = out / index["name"][k]
        assert folder.name == result_name(recordings[k // 2])
        assert int(index["frames"][k]) > 300 and int(index["scanners"][k]) == 2
        assert float(index["duration_s"][k]) == pytest.approx(8.0, abs=0.1)
        assert (folder / "batch.json").is_file() and (folder / "analytics" /
                                                       "crossings.csv").is_file()
    assert not [p for p in out.iterdir() if p.name.startswith(".")]
    assert not (out / index["name"][3]).exists()


def test_outputs_are_those_of_track_run_alone(first_run: tuple[Path, object],
                                              recordings: list[Path], config: Config,
                                              tmp_path: Path) -> None:
    out, _ = first_run
    for rec in recordings:
        alone = tmp_path / rec.parent.name
        track(config, rec, alone)
        for name in TRACK_FILES:
            assert (out / result_name(rec) / name).read_bytes() == (alone / name).read_bytes()


def test_aggregates_sum_the_recordings(first_run: tuple[Path, object]) -> None:
    out, _ = first_run
    index = read_csv_table(out / "index.csv")
    hourly = read_csv_table(out / "crossings_per_hour.csv")
    assert sum(int(v) for v in hourly["forward"]) == sum(
        int(v) for v in index["crossings_forward"])
    assert sum(int(v) for v in hourly["backward"]) == sum(
        int(v) for v in index["crossings_backward"])
    zones = read_csv_table(out / "zones.csv")
    ps = [float(v) for v in zones["person_seconds"]]
    assert ps == sorted(ps, reverse=True) and set(zones["recordings"]) == {"3"}
    html = (out / "report.html").read_text()
    assert 'id="sec-recordings"' in html and 'id="sec-zones"' in html


def test_a_second_run_skips_what_is_done_and_retries_failures(
        first_run: tuple[Path, object], recordings: list[Path], bad: dict[str, Path],
        config: Config, zones: Path, tmp_path: Path) -> None:
    out0, _ = first_run
    out = tmp_path / "out"
    shutil.copytree(out0, out)
    before = {p: p.stat().st_mtime_ns for p in out.rglob("tracks.csv")}
    recs = [recordings[0], bad["missing"], recordings[1], bad["corrupt"], recordings[2]]
    s = batch(config, recs, out, zones=zones, workers=1)
    assert [r["status"] for r in s.rows] == ["skipped", "failed", "skipped", "failed", "skipped"]
    assert {p: p.stat().st_mtime_ns for p in out.rglob("tracks.csv")} == before
    # another configuration: nothing is done for it
    other = config.with_pipeline(association="independent")
    s = batch(other, recordings[:1], out, zones=zones, workers=1)
    assert [r["status"] for r in s.rows] == ["ok"]
    assert Config.load(out / result_name(recordings[0]) / "config.toml") == other
    # an input that changed (its mtime): done again
    st = recordings[1].stat()
    os.utime(recordings[1], ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))
    try:
        s = batch(config, recordings[1:], out, zones=zones, workers=1)
    finally:
        os.utime(recordings[1], ns=(st.st_atime_ns, st.st_mtime_ns))
    assert [r["status"] for r in s.rows] == ["ok", "skipped"]


def test_a_results_folder_missing_a_file_is_not_done(first_run: tuple[Path, object],
                                                     recordings: list[Path], config: Config,
                                                     zones: Path, tmp_path: Path) -> None:
    out0, _ = first_run
    out = tmp_path / "out"
    shutil.copytree(out0, out)
    (out / result_name(recordings[2]) / "analytics" / "dwell.csv").unlink()
    s = batch(config, recordings, out, zones=zones, workers=1)
    assert [r["status"] for r in s.rows] == ["skipped", "skipped", "ok"]


def test_cli_exit_codes_and_duplicates(recordings: list[Path], config_file: Path,
                                       bad: dict[str, Path], tmp_path: Path) -> None:
    runner = CliRunner()
    r = runner.invoke(main, ["batch", str(recordings[0]), str(bad["missing"]), "--out",
                             str(tmp_path / "o"), "--config", str(config_file),
                             "--workers", "1"])
    assert r.exit_code == 1, r.output
    assert "1 processed, 0 skipped (done before), 1 failed" in r.stdout
    assert f"failed: {bad['missing']}: cannot read: no such file" in r.stderr
    twice = recordings[0].parent / ".." / recordings[0].parent.name / recordings[0].name
    r = runner.invoke(main, ["batch", str(recordings[0]), str(recordings[1]), str(twice),
                             "--out", str(tmp_path / "dup")])
    assert r.exit_code == 2
    assert r.stderr.strip() == (f"crowdscan: error: batch: recording 3 ({twice}) is recording "
                                f"1 ({recordings[0]}) given twice")
    assert not (tmp_path / "dup").exists()
    r = runner.invoke(main, ["batch", str(recordings[0]), "--out", str(tmp_path / "x"),
                             "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"])
    assert r.exit_code == 2 and "--workers sets the local cluster's size" in r.stderr
