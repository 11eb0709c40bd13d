"""`crowdscan demo` end to end on a very short run: files, report content, metric floors, errors."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from click.testing import CliRunner

from crowdscan.app.demo import DemoParams, DemoResult, run_demo
from crowdscan.errors import ConfigError, InputError


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> DemoResult:
    out = tmp_path_factory.mktemp("demo")
    stages: list[str] = []
    result = run_demo(out, DemoParams(duration=7.0, extra_duration=6.0, gif_frames=8),
                      progress=lambda stage, done, total: stages.append(stage))
    assert {"simulate hall", "track hall", "evaluate hall", "simulate lab", "track lab",
            "figures", "animation"} <= set(stages)
    return result


def test_files_of_every_run(demo: DemoResult) -> None:
    assert demo.report == demo.out_dir / "report.html" and demo.report.is_file()
    assert (demo.out_dir / "animation.gif").read_bytes()[:6] == b"GIF89a"
    for run, extra in (("hall", ["detections.csv"]), ("lab", [])):
        res = demo.out_dir / run / "results"
        for name in ["tracks.csv", "counts.csv", "config.toml", "timings.json", "metrics.json",
                     *extra]:
            assert (res / name).is_file(), f"{run}: {name}"
        for name in ("recording.mcap", "scanners.toml", "gt.csv"):
            assert (demo.out_dir / run / "recording" / name).is_file()
    metrics = json.loads((demo.out_dir / "hall" / "results" / "metrics.json").read_text())
    assert metrics["tracking"]["mota"] == demo.main.metrics["mota"]
    # the background is learnt from the whole recording: evaluation starts after the 1 s warm-up
    assert 1.0 - 1e-6 <= metrics["evaluated_from"] < 1.2
    assert (demo.out_dir / "hall" / "recording" / "background.mcap").is_file()


def test_metric_floors(demo: DemoResult) -> None:
    hall, lab = demo.runs
    assert (hall.mode, lab.mode) == ("legs", "bodies")
    assert hall.people >= 40 and hall.frames == 210 and lab.frames == 75
    # seeded runs: floors just under what they reach (measured: hall recall 0.767,
    # MOTA 0.767, IDF1 0.867; lab MOTA 1.0; situation I detection ratio 0.840)
    assert hall.metrics["recall"] > 0.74 and hall.metrics["mota"] > 0.74
    assert hall.metrics["idf1"] > 0.84
    assert lab.metrics["mota"] > 0.97
    assert hall.detection is not None
    assert hall.detection["situation"]["I"]["ratio_mean"] > 0.81
    # [R]: the fuzzy count beats the fixed threshold on every scanner (var 0.34 / 0.23
    # against 2.29 / 1.40)
    fuzzy, threshold = lab.counting["fuzzy"], lab.counting["threshold 0.25 m"]
    for topic in ("/scan_0", "/scan_1"):
        assert fuzzy[topic]["var"] < 0.5 * threshold[topic]["var"], topic
    # the real-time factor is recording time over the pipeline's time, whose cost per
    # frame holds every stage's
    stages = sum(v for k, v in hall.timings_ms.items() if k != "total")
    assert hall.timings_ms["total"] >= stages > 0
    pipeline_s = hall.timings_ms["total"] * hall.frames / 1000.0
    assert hall.realtime_factor == pytest.approx(hall.duration / pipeline_s, rel=1e-6)


def test_report_content(demo: DemoResult) -> None:
    text = demo.report.read_text(encoding="utf-8")
    ids = set(re.findall(r'id="([^"]+)"', text))
    for key in ("metrics", "timings", "config", "run", "fig-scene-hall", "fig-accumulation",
                "fig-static-hall", "fig-occupancy", "fig-segments", "fig-objects",
                "fig-count-error", "fig-detections-count", "fig-tracks-count-hall",
                "fig-tracks-count-lab", "fig-animation"):
        assert key in ids, key
    assert text.count('src="data:image/png;base64,') >= 14
    assert text.count('src="data:image/gif;base64,') == 1
    assert "<th>hall (legs)</th><th>lab (bodies)</th>" in text
    mota = f"{demo.main.metrics['mota']:.4g}"
    assert f'<td>MOTA</td><td class="num">{mota}</td>' in text


def test_analytics_section(demo: DemoResult) -> None:
    """Each run is analysed in its preset's zones; the report shows it beside the truth."""
    text = demo.report.read_text(encoding="utf-8")
    for run in demo.runs:
        a = run.analytics
        assert a is not None and a.truth is not None
        folder = demo.out_dir / run.preset
        assert (folder / "zones.toml").is_file()
        assert (folder / "analytics" / "crossings.csv").is_file()
        assert f'id="sec-analytics-{run.preset}"' in text
        for name in a.figures:
            assert f'id="fig-analytics-{run.preset}-{name}"' in text
        summary = json.loads((folder / "analytics" / "summary.json").read_text())
        # from the same start as the evaluation (ground truth and tracks alike)
        assert summary["truth"]["start"] == pytest.approx(
            json.loads((folder / "results" / "metrics.json").read_text())["evaluated_from"],
            abs=0.05)
    assert len(demo.runs[0].analytics.totals["lines"]) == 4  # type: ignore[union-attr]


def test_summary_lines(demo: DemoResult) -> None:
    lines = demo.summary_lines()
    assert lines[0].startswith("hall (legs, 7 s): ") and "MOTA" in lines[0]
    assert "IDF1" in lines[0] and "real-time factor" in lines[0]
    assert lines[-1] == f"report: {demo.report}"


def test_results_feed_plot_and_export(demo: DemoResult, tmp_path: Path) -> None:
    from crowdscan.cli import main

    res = demo.out_dir / "hall" / "results"
    rec = demo.out_dir / "hall" / "recording" / "recording.mcap"
    runner = CliRunner()
    for fig in ("scene", "tracks-count", "detections-count", "timings"):
        r = runner.invoke(main, ["plot", fig, str(res), "--recording", str(rec),
                                 "--out", str(tmp_path / f"{fig}.png"), "--dpi", "40"])
        assert r.exit_code == 0, (fig, r.output)
    lab = demo.out_dir / "lab" / "results"
    r = runner.invoke(main, ["plot", "count-error", str(lab), "--recording",
                             str(demo.out_dir / "lab" / "recording" / "recording.mcap"),
                             "--out", str(tmp_path / "ce.png")])
    assert r.exit_code == 0, r.output
    r = runner.invoke(main, ["export", str(res), str(rec), "--mcap", str(tmp_path / "v.mcap")])
    assert r.exit_code == 0, r.output
    assert "/crowdscan/tracks" in r.output and "   210 ×" in r.output


def test_results_are_crowdscan_track_s(demo: DemoResult, tmp_path: Path) -> None:
    """The demo runs `crowdscan track` (the library call): the CLI with its options repeats it."""
    from crowdscan.cli import main

    for run, extra in (("hall", ["--detections"]), ("lab", [])):
        res, rec = demo.out_dir / run / "results", demo.out_dir / run / "recording"
        out = tmp_path / run
        r = CliRunner().invoke(main, [
            "track", str(rec / "recording.mcap"), "--scanners", str(rec / "scanners.toml"),
            "--out", str(out), "--config", str(res / "config.toml"),
            "--fused-count", "fusion", *extra])
        assert r.exit_code == 0, r.output
        for name in ("tracks.csv", "counts.csv", "config.toml", *(
                ["detections.csv"] if extra else [])):
            assert (out / name).read_bytes() == (res / name).read_bytes(), (run, name)


def test_bad_input(tmp_path: Path) -> None:
    from crowdscan.cli import main

    with pytest.raises(InputError, match="too short"):
        run_demo(tmp_path / "d", DemoParams(duration=1.5))
    with pytest.raises(InputError, match="too short"):
        run_demo(tmp_path / "d", DemoParams(duration=2.0, learn_from_empty=True))
    with pytest.raises(ConfigError, match="duration"):
        DemoParams(duration=0.0)
    (tmp_path / "file").write_text("x")
    r = CliRunner().invoke(main, ["demo", "--out", str(tmp_path / "file" / "sub")])
    assert r.exit_code == 2 and r.output.startswith("crowdscan: error: ")
    assert r.output.count("\n") == 1 and "cannot create output folder" in r.output
    r = CliRunner().invoke(main, ["demo", "--out", str(tmp_path / "o"), "--duration", "2",
                                  "--learn-empty"])
    assert r.exit_code == 2 and "too short" in r.output and r.output.count("\n") == 1


def test_replayed_figures(demo: DemoResult, tmp_path: Path) -> None:
    from crowdscan.cli import main

    runner = CliRunner()
    for run, figures in (("hall", ["accumulation", "static-dynamic", "occupancy"]),
                         ("lab", ["segments", "objects", "static-dynamic"])):
        res = demo.out_dir / run / "results"
        rec = demo.out_dir / run / "recording" / "recording.mcap"
        for fig in figures:
            out = tmp_path / f"{run}-{fig}.png"
            r = runner.invoke(main, ["plot", fig, str(res), "--recording", str(rec),
                                     "--time", "5", "--out", str(out), "--dpi", "40"])
            assert r.exit_code == 0, (run, fig, r.output)
            assert out.read_bytes()[:4] == b"\x89PNG"
    hall = demo.out_dir / "hall" / "results"
    lab = demo.out_dir / "lab" / "results"
    rec = demo.out_dir / "hall" / "recording" / "recording.mcap"
    for args, needle in [
        (["accumulation", str(lab), "--recording", str(rec)], "needs a legs-mode result"),
        (["segments", str(hall), "--recording", str(rec)], "needs a bodies-mode result"),
        (["occupancy", str(hall)], "pass --recording"),
        (["static-dynamic", str(hall), "--recording", str(rec), "--time", "99"],
         "outside the recording"),
        (["static-dynamic", str(lab), "--recording", str(rec)], f"does not match {rec}"),
    ]:
        r = runner.invoke(main, ["plot", *args, "--out", str(tmp_path / "x.png")])
        assert r.exit_code == 2 and needle in r.output, (args, r.output)
        assert r.output.count("\n") == 1


CHROMIUM = next((p for p in ("/usr/bin/chromium", shutil.which("chromium") or "",
                             shutil.which("chromium-browser") or "") if p and Path(p).exists()),
                None)


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (Debian: "
                    "apt-get install -y chromium); the headless render check needs it")
def test_demo_report_renders_in_headless_chromium(demo: DemoResult, tmp_path: Path) -> None:
    assert CHROMIUM is not None
    # a copy that records, after load, what the browser decoded and laid out
    probe = tmp_path / "probe.html"
    probe.write_text(demo.report.read_text(encoding="utf-8").replace(
        "</body>", "<script>window.addEventListener('load', () => {"
        "const imgs = Array.from(document.images);"
        "document.body.setAttribute('data-images', imgs.length);"
        "document.body.setAttribute('data-decoded', imgs.filter(i => i.complete && "
        "i.naturalWidth > 0 && i.getBoundingClientRect().width > 100).length);"
        "document.body.setAttribute('data-rows', document.querySelectorAll("
        "'#metrics tbody tr').length);});</script></body>"), encoding="utf-8")
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
           "--no-first-run", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", "--disable-dev-shm-usage", f"--user-data-dir={tmp_path / 'p'}",
           "--window-size=1280,2000", "--virtual-time-budget=10000", "--dump-dom",
           probe.as_uri()]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    assert res.returncode == 0, res.stderr[-2000:]
    n_img = int(re.search(r'data-images="(\d+)"', res.stdout).group(1))  # type: ignore[union-attr]
    assert n_img >= 15
    assert f'data-decoded="{n_img}"' in res.stdout  # every figure and the GIF, drawn
    rows = int(re.search(r'data-rows="(\d+)"', res.stdout).group(1))  # type: ignore[union-attr]
    assert rows >= 30
