"""`crowdscan.app`: each command's library call writes what the CLI writes; one Config for all."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from crowdscan import app
from crowdscan.app.tracking import track
from crowdscan.cli import main
from crowdscan.config import Config
from crowdscan.errors import ConfigError
from crowdscan.io.results import read_counts_csv, read_tracks_csv
from crowdscan.pipeline import Pipeline


@pytest.fixture(scope="module")
def recs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Short seeded simulations: a legs ``hall`` and a bodies ``lab``, each with background.mcap."""
    root = tmp_path_factory.mktemp("app")
    app.simulate("hall", root / "hall", duration=4.0, seed=3)
    app.simulate("lab", root / "lab", duration=5.0, seed=2)
    return {"hall": root / "hall", "lab": root / "lab"}


def cli(*args: object) -> tuple[int, str]:
    r = CliRunner().invoke(main, [str(a) for a in args])
    return r.exit_code, r.output


def same_folder(a: Path, b: Path) -> None:
    names = sorted(p.name for p in a.iterdir())
    assert names == sorted(p.name for p in b.iterdir())
    for name in names:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


# (command, recording, CLI options, the Config they make)
CASES = [
    ("track", "hall", [], Config()),
    ("track", "lab", ["--mode", "bodies", "--association", "independent"],
     Config().with_pipeline(mode="bodies", association="independent")),
    ("count", "lab", [], Config()),
    ("count", "lab", ["--method", "threshold", "--d-max", "0.3"],
     Config().with_pipeline(segmentation="threshold").with_section("threshold", d_max=0.3)),
    ("detect", "hall", [], Config()),
    ("detect", "hall", ["--detector", "clustering"], Config().with_pipeline(detector="clustering")),
    ("foreground", "lab", [], Config()),
]


@pytest.mark.parametrize(("command", "rec", "options", "config"), CASES,
                         ids=[f"{c[0]}-{c[1]}-{len(c[2])}" for c in CASES])
def test_library_call_writes_the_cli_results_folder(recs: dict[str, Path], tmp_path: Path,
                                                    command: str, rec: str, options: list[str],
                                                    config: Config) -> None:
    folder = recs[rec]
    recording, empty = folder / "recording.mcap", folder / "background.mcap"
    code, out = cli(command, recording, "--out", tmp_path / "cli", "--learn", empty, *options)
    assert code == 0, out
    getattr(app, command)(config, recording, tmp_path / "lib", learn=empty)
    same_folder(tmp_path / "cli", tmp_path / "lib")
    # config.toml is the effective configuration, in Config's one schema
    assert Config.load(tmp_path / "lib" / "config.toml") == config


def test_config_toml_reads_back_for_every_command(recs: dict[str, Path], tmp_path: Path) -> None:
    lab = recs["lab"] / "recording.mcap"
    cfg = tmp_path / "cfg.toml"
    cfg.write_text("[pipeline]\nsegmentation = \"threshold\"\nbackground = \"occupancy\"\n"
                   "[background.occupancy]\nlearn_time = 2.0\ntime_to_static = 2.0\n"
                   "[segmentation.threshold]\n"
                   "d_max = 0.35\n[legs.accumulation]\nwindow = 0.3\n")
    want = Config.load(cfg)
    for command in ("count", "detect", "foreground", "track"):
        code, out = cli(command, lab, "--out", tmp_path / command, "--config", cfg)
        assert code == 0, (command, out)
        assert Config.load(tmp_path / command / "config.toml") == want, command
        # and it repeats the run
        code, out = cli(command, lab, "--out", tmp_path / f"{command}2", "--config",
                        tmp_path / command / "config.toml")
        assert code == 0, (command, out)
        same_folder(tmp_path / command, tmp_path / f"{command}2")
    # flags win over the file
    code, out = cli("count", lab, "--out", tmp_path / "fz", "--config", cfg, "--method", "fuzzy")
    assert code == 0 and Config.load(tmp_path / "fz" / "config.toml").pipeline.segmentation \
        == "fuzzy"


def command_args(recs: dict[str, Path], tmp_path: Path) -> dict[str, list[object]]:
    hall = recs["hall"]
    res = tmp_path / "res"
    if not (res / "tracks.csv").exists():
        code, out = cli("track", hall / "recording.mcap", "--out", res, "--learn",
                        hall / "background.mcap")
        assert code == 0, out
    rec = hall / "recording.mcap"
    return {
        "track": [rec, "--out", tmp_path / "o"],
        "count": [rec, "--out", tmp_path / "o"],
        "detect": [rec, "--out", tmp_path / "o"],
        "foreground": [rec, "--out", tmp_path / "o"],
        "register": [rec, "--initial", hall / "scanners.toml", "--out", tmp_path / "o" / "r.toml"],
        "evaluate": [res / "tracks.csv", hall / "gt.csv"],
    }


@pytest.mark.parametrize("bad", [
    ("[trackr]\nq = 1.0\n", "unknown table 'trackr'"),
    ("[segmentation.treshold]\nd_max = 0.3\n", "unknown [segmentation] key 'treshold'"),
    ("[pipeline]\ndetecter = \"clustering\"\n", "[pipeline] unknown key 'detecter'"),
    ("[registration]\niterations = 0\n", "iterations = 0"),
])
def test_every_command_rejects_a_bad_config(recs: dict[str, Path], tmp_path: Path,
                                            bad: tuple[str, str]) -> None:
    text, needle = bad
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=needle.replace("[", r"\[").replace("]", r"\]")):
        Config.load(path)
    for command, args in command_args(recs, tmp_path).items():
        code, out = cli(command, *args, "--config", path)
        assert code == 2, (command, out)
        assert out.startswith("crowdscan: error: ") and out.count("\n") == 1, (command, out)
        assert needle in out and str(path) in out, (command, out)
        assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir()), command


def test_observers_see_every_step_and_options_add_files(recs: dict[str, Path],
                                                        tmp_path: Path) -> None:
    lab = recs["lab"]
    seen: list[tuple[int, float | None]] = []

    def observe(pipe: Pipeline, res: object) -> None:
        seen.append((res.frame.stamp_ns, pipe.fused_count))  # type: ignore[attr-defined]

    stages: set[str] = set()
    s = track(Config().with_pipeline(mode="bodies"), lab / "recording.mcap", tmp_path / "t",
              learn=lab / "background.mcap", detections=True, fused_count="fusion",
              timings=True, observers=[observe],
              progress=lambda stage, done, total: stages.add(stage))
    assert stages == {"track", "offline"} and s.frames == len(seen) > 0 and s.mode == "bodies"
    assert {p.name for p in (tmp_path / "t").iterdir()} == {
        "tracks.csv", "counts.csv", "config.toml", "detections.csv", "timings.json"}
    assert set(json.loads((tmp_path / "t" / "timings.json").read_text())) >= {
        "background", "segment", "fuse", "track", "total"}
    counts = read_counts_csv(tmp_path / "t" / "counts.csv")
    fused = np.array([n == "fused" for n in counts.scanner])
    # "fusion": each frame's scans first, then [R]'s fused count, as the observer saw it
    np.testing.assert_array_equal(counts.count[fused], [c for _, c in seen])
    assert counts.scanner[-1] == "fused" and counts.scanner[0] != "fused"
    assert s.track_ids == len(np.unique(read_tracks_csv(tmp_path / "t" / "tracks.csv").track_id))


def test_pipeline_runs_the_baseline_detectors(recs: dict[str, Path], tmp_path: Path) -> None:
    """[pipeline] detector / segmentation choose the detector of `track` too."""
    for rec, cfg in (("hall", Config().with_pipeline(detector="clustering")),
                     ("lab", Config().with_pipeline(mode="bodies", segmentation="threshold"))):
        folder = recs[rec]
        s = track(cfg, folder / "recording.mcap", tmp_path / rec,
                  learn=folder / "background.mcap")
        assert s.frames > 0 and s.track_ids > 0, rec
