"""`crowdscan analyze`: its files, the library call behind it, bad input (exit 2, one line)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from crowdscan import app
from crowdscan.analytics.presets import preset_zones
from crowdscan.app.analyze import analyze
from crowdscan.cli import main
from crowdscan.config import Config
from crowdscan.io.tables import have_parquet, read_csv_table
from crowdscan.tomlio import dumps_toml

TABLES = ("crossings", "crossing_events", "flow", "occupancy", "occupancy_bins", "dwell",
          "density")


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 12 s corridor, tracked (background learnt from the empty scene), and its zones."""
    root = tmp_path_factory.mktemp("analyze")
    app.simulate("corridor", root / "rec", duration=12.0, seed=4)
    app.track(Config(), root / "rec" / "recording.mcap", root / "res",
              learn=root / "rec" / "background.mcap")
    zs = preset_zones("corridor", (-10.0, 10.0, -1.5, 1.5))
    (root / "zones.toml").write_text(dumps_toml(zs.to_dict()))
    return root


def cli(*args: object) -> tuple[int, str, str]:
    r = CliRunner().invoke(main, [str(a) for a in args])
    return r.exit_code, r.stdout, r.stderr


def test_cli_writes_every_table_figure_and_the_report(run: Path, tmp_path: Path) -> None:
    code, out, _ = cli("analyze", run / "res", "--zones", run / "zones.toml", "--out",
                       tmp_path / "an", "--gt", run / "rec" / "gt.csv", "--bin", "5",
                       "--scanners", run / "rec" / "scanners.toml")
    assert code == 0, out
    d = tmp_path / "an"
    header = (d / "crossings.csv").read_text().splitlines()[0]
    assert header == "line,bin_start,bin_end,forward,backward"
    for stem in TABLES:
        assert (d / f"{stem}.csv").is_file() and (d / "gt" / f"{stem}.csv").is_file()
        assert (d / f"{stem}.parquet").is_file() == have_parquet()
    for name in ("density", "crossings", "occupancy", "dwell"):
        assert (d / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    html = (d / "report.html").read_text()
    assert 'id="sec-analytics"' in html and 'id="fig-analytics-density"' in html
    summary = json.loads((d / "summary.json").read_text())
    cross = read_csv_table(d / "crossings.csv")
    for name, t in summary["tracks"]["lines"].items():
        rows = [k for k, n in enumerate(cross["line"]) if n == name]
        assert t["forward"] == sum(int(cross["forward"][k]) for k in rows)
        assert t["backward"] == sum(int(cross["backward"][k]) for k in rows)
        assert f"line {name}: forward {t['forward']}, backward {t['backward']}" in out
        e = summary["errors"]["lines"][name]["forward"]
        assert e["error"] == e["tracked"] - e["truth"] and e["tracked"] == t["forward"]
    starts = sorted({float(v) for v in cross["bin_start"]})
    assert len(starts) == 3 and starts[1] == 5.0          # 12 s in 5 s bins, aligned to 0
    assert summary["truth"]["people"] > 0 and summary["warnings"] == []


@pytest.mark.skipif(not have_parquet(), reason="pyarrow not installed")
def test_parquet_holds_the_csv_values(run: Path, tmp_path: Path) -> None:
    import pyarrow.parquet as pq

    analyze(run / "res", run / "zones.toml", tmp_path, figures=False)
    for stem in TABLES:
        csv_cols = read_csv_table(tmp_path / f"{stem}.csv")
        table = pq.read_table(tmp_path / f"{stem}.parquet").to_pydict()
        assert list(table) == list(csv_cols)
        for name, values in table.items():
            text = csv_cols[name]
            if values and isinstance(values[0], float):
                np.testing.assert_allclose(np.array(values, float),
                                           np.array(text, float), atol=1e-9)
            elif values and isinstance(values[0], bool):
                assert [str(int(v)) for v in values] == text
            else:
                assert [str(v) for v in values] == text


def test_analysis_toml_repeats_the_analysis(run: Path, tmp_path: Path) -> None:
    first = analyze(run / "res", run / "zones.toml", tmp_path / "a", bin=7.0, figures=False)
    assert first.tracked.zoneset.params.bin == 7.0
    analyze(run / "res", tmp_path / "a" / "analysis.toml", tmp_path / "b", figures=False)
    for stem in TABLES:
        assert (tmp_path / "a" / f"{stem}.csv").read_bytes() == \
            (tmp_path / "b" / f"{stem}.csv").read_bytes()


def test_start_skips_the_first_seconds(run: Path, tmp_path: Path) -> None:
    s = analyze(run / "res", run / "zones.toml", tmp_path, start=4.0, figures=False,
                gt=run / "rec" / "gt.csv")
    occ = read_csv_table(tmp_path / "gt" / "occupancy.csv")
    first = min(float(t) for t in occ["time"])
    assert first >= s.tracked.timeline.start and s.tracked.timeline.start >= 4.0
    assert abs(s.totals["seconds"] - (12.0 - 4.0)) < 0.2


def test_results_without_tracks(run: Path, tmp_path: Path) -> None:
    res = tmp_path / "res"
    res.mkdir()
    shutil.copy(run / "res" / "counts.csv", res)
    code, _, err = cli("analyze", res, "--zones", run / "zones.toml", "--out", tmp_path / "o")
    assert code == 2
    assert err.strip() == (f"crowdscan: error: {res}: no tracks.csv: not a results folder of "
                           "crowdscan track (it holds: counts.csv)")
    code, _, err = cli("analyze", tmp_path / "none", "--zones", run / "zones.toml", "--out",
                       tmp_path / "o")
    assert code == 2 and "results folder does not exist" in err
    assert not (tmp_path / "o").exists()


def test_no_tracks_but_frames_counts_nothing(run: Path, tmp_path: Path) -> None:
    res = tmp_path / "res"
    res.mkdir()
    shutil.copy(run / "res" / "counts.csv", res)
    (res / "tracks.csv").write_text("time,track_id,x,y,vx,vy,existence\n")
    s = analyze(res, run / "zones.toml", tmp_path / "o")
    assert all(t["forward"] == t["backward"] == 0 for t in s.totals["lines"].values())
    assert all(z["max"] == 0 for z in s.totals["zones"].values())
    (res / "counts.csv").unlink()
    code, _, err = cli("analyze", res, "--zones", run / "zones.toml", "--out", tmp_path / "p")
    assert code == 2 and "no frames" in err and len(err.strip().splitlines()) == 1


def test_corrupt_tracks_name_the_line(run: Path, tmp_path: Path) -> None:
    res = tmp_path / "res"
    res.mkdir()
    lines = (run / "res" / "tracks.csv").read_text().splitlines()
    lines[3] = lines[3].replace(",", ",x", 1)
    (res / "tracks.csv").write_text("\n".join(lines) + "\n")
    code, _, err = cli("analyze", res, "--zones", run / "zones.toml", "--out", tmp_path / "o")
    assert code == 2 and "tracks.csv: line 4:" in err and len(err.strip().splitlines()) == 1


def test_zone_outside_the_floor_is_an_error(run: Path, tmp_path: Path) -> None:
    z = tmp_path / "z.toml"
    z.write_text('[floor]\npoints = [[-10, -1.5], [10, -1.5], [10, 1.5], [-10, 1.5]]\n'
                 '[[zone]]\nname = "car park"\npoints = [[20, 0], [25, 0], [25, 5]]\n')
    code, _, err = cli("analyze", run / "res", "--zones", z, "--out", tmp_path / "o")
    assert code == 2
    assert err.strip() == (f"crowdscan: error: {z}: [[zone]] 0 (car park): vertex 0 "
                           "[20.0, 0.0] is outside the [floor]")


def test_zone_outside_the_tracked_area_is_a_warning(run: Path, tmp_path: Path) -> None:
    z = tmp_path / "z.toml"
    z.write_text('[[zone]]\nname = "car park"\npoints = [[20, 0], [25, 0], [25, 5]]\n'
                 '[[line]]\nname = "m"\na = [0, 1.5]\nb = [0, -1.5]\n')
    code, out, err = cli("analyze", run / "res", "--zones", z, "--out", tmp_path / "o",
                         "--no-figures")
    assert code == 0, err
    assert "crowdscan: warning: zone 'car park' lies outside the tracked area" in err
    assert "zone car park: mean 0.00, max 0 people" in out
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["warnings"][0].startswith("zone 'car park' lies outside")
    assert not (tmp_path / "o" / "report.html").exists()


def test_ground_truth_of_another_recording(run: Path, tmp_path: Path) -> None:
    gt = tmp_path / "gt.csv"
    lines = (run / "rec" / "gt.csv").read_text().splitlines()
    shifted = [lines[0]] + [f"{float(r.split(',')[0]) + 1000:.9f}," + r.split(",", 1)[1]
                            for r in lines[1:]]
    gt.write_text("\n".join(shifted) + "\n")
    code, _, err = cli("analyze", run / "res", "--zones", run / "zones.toml", "--out",
                       tmp_path / "o", "--gt", gt)
    assert code == 2 and "does not overlap the results" in err
