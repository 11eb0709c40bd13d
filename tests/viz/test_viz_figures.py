"""`crowdscan plot`: single figures from a results folder, and its one-line errors."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from crowdscan.errors import InputError
from crowdscan.io.bagwrite import write_recording
from crowdscan.io.results import CountTable, TrackTable, write_counts_csv, write_tracks_csv
from crowdscan.types import NS_PER_S, Scan, Scanner, ScannerPose
from crowdscan.viz.data import Trajectories, count_series
from crowdscan.viz.figures import draw_figure

T0 = 1_000 * NS_PER_S
N = 30  # frames, 10 Hz


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("figs")
    res = d / "results"
    stamps = T0 + np.arange(N) * NS_PER_S // 10
    # truth: persons 1, 2 walk along x; tracks follow them 5 cm off, person 2 only from frame 10
    t = np.repeat(stamps, 2) / NS_PER_S
    pid = np.tile([1, 2], N)
    x = np.tile(np.arange(N) * 0.1, 2).reshape(2, N).T.reshape(-1)
    y = np.where(pid == 1, 1.0, 3.0)
    lines = ["time,person_id,x,y,hits,left_x,left_y,right_x,right_y"]
    lines += [f"{a:.9f},{b},{c},{e},6,{c},{e - 0.1},{c},{e + 0.1}"
              for a, b, c, e in zip(t, pid, x, y, strict=True)]
    res.mkdir()
    (res / "gt.csv").write_text("\n".join(lines) + "\n")
    keep = (pid == 1) | (np.repeat(np.arange(N), 2) >= 10)
    write_tracks_csv(res / "tracks.csv",
                     TrackTable(np.repeat(stamps, 2)[keep], (pid * 10)[keep], x[keep] + 0.05,
                                y[keep], np.full(keep.sum(), 1.0), np.zeros(keep.sum()),
                                np.ones(keep.sum())))
    write_counts_csv(res / "counts.csv",
                     CountTable(stamps, ("fused",) * N, np.r_[np.full(15, 2.0), np.full(15, 1.5)]))
    (res / "timings.json").write_text(json.dumps({"background": 0.1, "tracker": 0.5}))
    det = ["time,x,y,intensity,new"] + [f"{s / NS_PER_S:.9f},{i * 0.1},0.9,1.0,1"
                                        for i, s in enumerate(stamps)]
    (res / "detections.csv").write_text("\n".join(det) + "\n")
    sc = Scanner("/scan", "laser", -math.pi / 2, math.radians(1.0), 181, 0.05, 20.0,
                 ScannerPose(0.0, -1.0, math.pi / 2), 0.1)
    rec = d / "rec.mcap"
    write_recording(rec, [sc], [Scan(sc, s, np.full(181, 5.0), i) for i, s in enumerate(stamps)])
    return res, rec


def _png_ok(fig: object) -> None:
    from crowdscan.viz.plots import figure_png

    img = Image.open(io.BytesIO(figure_png(fig, 50)))  # type: ignore[arg-type]
    arr = np.asarray(img.convert("RGB"))
    assert arr.shape[0] > 100 and len(np.unique(arr.reshape(-1, 3), axis=0)) > 10


def test_count_series_exact(folder: tuple[Path, Path]) -> None:
    from crowdscan.io.groundtruth import read_gt_csv
    from crowdscan.io.results import read_tracks_csv
    from crowdscan.viz.data import trajectories_from_tracks, trajectories_from_truth

    res, _ = folder
    tracks = trajectories_from_tracks(read_tracks_csv(res / "tracks.csv"))
    truth = trajectories_from_truth(read_gt_csv(res / "gt.csv"))
    frames, true, est, cor = count_series(tracks, truth, every=5, max_dist=0.5)
    assert frames.tolist() == [0, 5, 10, 15, 20, 25]
    assert true.tolist() == [2] * 6
    assert est.tolist() == [1, 1, 2, 2, 2, 2]
    assert cor.tolist() == [1, 1, 2, 2, 2, 2]
    # a tighter radius than the 5 cm offset: nobody is correct
    assert count_series(tracks, truth, every=5, max_dist=0.01)[3].sum() == 0
    # an empty estimate
    empty = count_series(Trajectories.empty(), truth, every=10)
    assert empty[2].tolist() == [0, 0, 0]


@pytest.mark.parametrize("figure", ["scene", "tracks-count", "detections-count",
                                    "count-error", "timings"])
def test_every_figure_draws(folder: tuple[Path, Path], figure: str) -> None:
    res, rec = folder
    fig = draw_figure(figure, res, recording=rec, every=5)
    _png_ok(fig)


def test_figure_titles_carry_the_numbers(folder: tuple[Path, Path]) -> None:
    res, rec = folder
    # detections: one maximum per frame on person 1's left foot → 1 of 2 detected
    det = draw_figure("detections-count", res, every=5)
    assert "ratio avg 50.0 %" in det.axes[0].get_title()
    err = draw_figure("count-error", res)
    legend = [t.get_text() for t in err.axes[0].get_legend().get_texts()]
    assert legend == ["fused: mean|Δn| 0.250, var 0.062"]
    scene = draw_figure("scene", res, recording=rec, time=1.0)
    assert scene.axes[0].get_title() == "Scene at t = 1.00 s — 2 trajectories"


def test_missing_files_and_mismatch(folder: tuple[Path, Path], tmp_path: Path) -> None:
    res, rec = folder
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "config.toml").write_text("")
    with pytest.raises(InputError, match=r"needs tracks\.csv.*holds: config\.toml"):
        draw_figure("tracks-count", tmp_path / "r")
    with pytest.raises(InputError, match="results folder does not exist"):
        draw_figure("scene", tmp_path / "none")
    with pytest.raises(InputError, match="unknown figure"):
        draw_figure("nope", res)
    # ground truth not found
    write_tracks_csv(tmp_path / "r" / "tracks.csv", TrackTable(
        [T0 + 500 * NS_PER_S], [1], [0.0], [0.0], [0.0], [0.0], [1.0]))
    with pytest.raises(InputError, match="needs ground truth"):
        draw_figure("tracks-count", tmp_path / "r")
    # a recording that does not match the tracks (500 s later)
    with pytest.raises(InputError, match=r"tracks\.csv: does not match .*rec\.mcap: its times "
                                         r"span 1500\.000–1500\.000 s, the recording's "
                                         r"1000\.000–1002\.900 s"):
        draw_figure("scene", tmp_path / "r", recording=rec)
    with pytest.raises(InputError, match=r"tracks\.csv: does not match .*gt\.csv: .* not the "
                                         "same recording"):
        draw_figure("tracks-count", tmp_path / "r", gt=res / "gt.csv")


def test_cli_plot(folder: tuple[Path, Path], tmp_path: Path) -> None:
    from crowdscan.cli import main

    res, rec = folder
    runner = CliRunner()
    out = tmp_path / "scene.png"
    ok = runner.invoke(main, ["plot", "scene", str(res), "--recording", str(rec),
                              "--out", str(out), "--dpi", "40"])
    assert ok.exit_code == 0, ok.output
    assert Image.open(out).format == "PNG"
    for args, needle in [
        (["plot", "tracks-count", str(tmp_path / "none"), "--out", str(out)],
         "results folder does not exist"),
        (["plot", "timings", str(res), "--out", str(res / "timings.json" / "x.png")],
         "cannot"),
    ]:
        bad = runner.invoke(main, args)
        assert bad.exit_code == 2, bad.output
        assert bad.output.startswith("crowdscan: error: ") and needle in bad.output
        assert bad.output.count("\n") == 1
