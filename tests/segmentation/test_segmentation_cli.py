"""``crowdscan count`` / ``evaluate-count`` end to end on a seeded ``lab`` simulation."""

from __future__ import annotations

import csv
import json
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from crowdscan.cli import main
from crowdscan.config import Config
from crowdscan.errors import InputError
from crowdscan.evaluation.counting import CountEvalParams, count_stats, evaluate_counts
from crowdscan.io.groundtruth import GroundTruthTable
from crowdscan.io.results import CountTable


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from crowdscan.simulation import simulate, write_simulation

    root = tmp_path_factory.mktemp("lab")
    write_simulation(simulate("lab", duration=25.0, seed=3), root / "sim")
    (root / "cfg.toml").write_text("[background.reference]\nlearn_time = 3.0\n")
    return root


def run(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(main, [str(a) for a in args])
    return result.exit_code, result.stdout, result.stderr


@pytest.fixture(scope="module")
def counted(lab: Path) -> dict[str, dict]:
    out: dict[str, dict] = {"printed": {}}
    for method, extra in (("fuzzy", ()), ("threshold", ("--d-max", "0.35"))):
        code, stdout, stderr = run("count", lab / "sim" / "recording.mcap", "--out",
                                   lab / method, "--method", method, "--config",
                                   lab / "cfg.toml", *extra)
        assert code == 0, stderr
        out["printed"][method] = stdout
        code, stdout, stderr = run("evaluate-count", lab / method / "counts.csv",
                                   lab / "sim" / "gt.csv", "--start", "4", "--json")
        assert code == 0, stderr
        out[method] = json.loads(stdout)["scanners"]
    return out


def test_count_outputs(lab: Path, counted: dict) -> None:
    d = lab / "fuzzy"
    with open(d / "counts.csv") as f:
        rows = list(csv.DictReader(f))
    scans = [r for r in rows if r["scanner"] != "fused"]
    fused = [r for r in rows if r["scanner"] == "fused"]
    cfg = tomllib.loads((d / "config.toml").read_text())
    # the run's facts are printed; config.toml is the effective configuration only
    facts = re.search(r": (\d+) scans, (\d+) frames by fuzzy;", counted["printed"]["fuzzy"])
    assert facts is not None, counted["printed"]["fuzzy"]
    assert len(scans) == int(facts.group(1)) == 625 and len(fused) == int(facts.group(2))
    assert {r["scanner"] for r in scans} == {"/scan_0", "/scan_1"}
    assert cfg["background"]["reference"]["learn_time"] == 3.0
    assert cfg["segmentation"]["fuzzy"]["c"] == 0.3
    assert cfg["pipeline"]["segmentation"] == "fuzzy"
    assert Config.load(d / "config.toml") == Config.from_dict(
        {"background": {"reference": {"learn_time": 3.0}}})
    thr = Config.load(lab / "threshold" / "config.toml")
    assert thr.pipeline.segmentation == "threshold" and thr.threshold.d_max == 0.35
    # the first pass over the whole recording: people are counted from the first scan
    first = [float(r["count"]) for r in scans if float(r["time"]) < 2.9]
    assert len(first) > 50 and np.mean(first) > 1.0
    with open(d / "segments.csv") as f:
        segs = list(csv.DictReader(f))
    # Σ P(p_i) over a scan's segments is that scan's count ([R] eq. 20)
    first = scans[-1]
    mine = [s for s in segs if s["time"] == first["time"] and s["scanner"] == first["scanner"]]
    assert sum(float(s["probability"]) for s in mine) == pytest.approx(
        float(first["count"]), abs=1e-4)
    assert all(int(s["parent"]) < int(s["segment"]) for s in mine)
    with open(d / "objects.csv") as f:
        objs = list(csv.DictReader(f))
    last = fused[-1]
    here = [o for o in objs if o["time"] == last["time"]]
    assert sum(float(o["probability"]) for o in here) == pytest.approx(float(last["count"]),
                                                                      abs=1e-3)
    assert all(o["segments"].startswith("/scan_") for o in here)


def test_count_error_floor(counted: dict) -> None:
    fz, th = counted["fuzzy"], counted["threshold"]
    for name in ("/scan_0", "/scan_1"):
        assert fz[name]["rows"] >= 250
        assert fz[name]["mean_abs"] < 0.6  # measured 0.31 and 0.40
        assert fz[name]["mean_abs"] < th[name]["mean_abs"]
        assert fz[name]["var"] < th[name]["var"]
    assert fz["fused"]["mean_abs"] < 0.9  # measured 0.54


def test_evaluate_count_table(lab: Path, counted: dict) -> None:
    code, stdout, _ = run("evaluate-count", lab / "fuzzy" / "counts.csv", lab / "sim" / "gt.csv",
                          "--min-hits", "3")
    assert code == 0
    assert "fused" in stdout and "/scan_1" in stdout and "min_hits 3" in stdout


def test_bad_input(lab: Path, tmp_path: Path) -> None:
    code, _, err = run("count", tmp_path / "nope.mcap", "--out", tmp_path / "o")
    assert code == 2 and err.startswith("crowdscan: error:") and "nope.mcap" in err
    bad = tmp_path / "bad.toml"
    bad.write_text("[segmentation.fuzzy]\nc = 1.5\n")
    code, _, err = run("count", lab / "sim" / "recording.mcap", "--out", tmp_path / "o",
                       "--config", bad)
    assert code == 2 and "c = 1.5" in err and len(err.strip().splitlines()) == 1
    bad.write_text("[fusion]\nfoo = 1\n")
    code, _, err = run("count", lab / "sim" / "recording.mcap", "--out", tmp_path / "o",
                       "--config", bad)
    assert code == 2 and "foo" in err
    code, _, err = run("count", lab / "sim" / "recording.mcap", "--out", tmp_path / "o",
                       "--method", "threshold", "--d-max", "-1")
    assert code == 2 and "d_max" in err
    gt = tmp_path / "gt.csv"
    gt.write_text("time,person_id,x\n0.1,1,2.0\n")
    code, _, err = run("evaluate-count", lab / "fuzzy" / "counts.csv", gt)
    assert code == 2 and "'y'" in err


def gt_table(times, ids, hits) -> GroundTruthTable:
    n = len(times)
    hits = np.asarray(hits).reshape(n, -1)
    z = np.zeros(n)
    return GroundTruthTable(np.asarray(times, float), np.asarray(ids), z, z, z, z,
                            hits.sum(axis=1), hits, ("/a", "/b"))


def test_evaluate_counts_exact() -> None:
    # frame 1.0 s: person 1 seen 6× by /a, 1× by /b; person 2 seen 2× by /a, 4× by /b
    gt = gt_table([1.0, 1.0, 2.0], [1, 2, 1], [[6, 1], [2, 4], [5, 5]])
    ns = 1_000_000_000
    counts = CountTable(np.array([1.01, 1.02, 1.03, 2.0, 1.99, 5.0]) * ns,
                        ("/a", "/b", "fused", "/a", "fused", "/a"),
                        np.array([1.0, 0.5, 2.0, 0.0, 1.25, 1.0]))
    rep = evaluate_counts(counts, gt, CountEvalParams(min_hits=5))
    # truth: /a at 1.01 → 1, /b at 1.02 → 0, fused 1.03 → 2 (7 and 6 hits), /a 2.0 → 1,
    # fused 1.99 → 1, /a at 5.0 → no frame within 0.25 s → 0
    assert np.allclose(rep.errors["/a"], [0.0, -1.0, 1.0])
    assert np.allclose(rep.errors["/b"], [0.5])
    assert np.allclose(rep.errors["fused"], [0.0, 0.25])
    assert list(rep.stats) == ["/a", "/b", "fused"]
    s = rep.stats["/a"]
    assert s.mean_abs == pytest.approx(2 / 3) and s.var == pytest.approx(2 / 3)
    assert s.share_ok == pytest.approx(1 / 3) and s.bias == pytest.approx(0.0)
    with pytest.raises(InputError, match="/c"):
        evaluate_counts(CountTable(np.array([ns]), ("/c",), np.array([1.0])), gt)
    with pytest.raises(InputError, match="not the same recording"):
        evaluate_counts(CountTable(np.array([100 * ns]), ("/a",), np.array([1.0])), gt)
    assert count_stats([]).rows == 0


def test_table1_shape_on_short_lab() -> None:
    """[R] Table 1 in miniature: fuzzy has the lowest var(Δn) per scanner and fused."""
    from segbench import compare_on_simulation

    from crowdscan.fusion import FusionParams
    from crowdscan.segmentation import FuzzyParams
    from crowdscan.simulation import simulate

    res = compare_on_simulation(simulate("lab", duration=30.0, seed=4), fuzzy=FuzzyParams(),
                                fusion=FusionParams())
    table = res["table"]
    assert res["scans"] == 750
    for scanner in ("/scan_0", "/scan_1", "fused"):
        fuzzy = table["fuzzy"][scanner]
        others = [row[scanner] for name, row in table.items() if name != "fuzzy"]
        assert fuzzy["var"] < min(o["var"] for o in others)  # measured 0.30 / 0.40 / 0.44
        assert fuzzy["mean_abs"] < 0.7  # measured 0.45 / 0.44 / 0.54
    cp = res["close_pairs"]
    assert cp["frames_with_close_pair"] >= cp["not_separated_by_any_scanner"] \
        >= cp["resolved_by_fusion"] >= 1


def test_evaluate_count_recording_resolutions(lab: Path, counted: dict) -> None:
    """--recording reads the 0.25° scanners' resolutions: 5 returns each, same numbers."""
    code, stdout, stderr = run("evaluate-count", lab / "fuzzy" / "counts.csv",
                               lab / "sim" / "gt.csv", "--start", "4", "--json",
                               "--recording", lab / "sim" / "recording.mcap")
    assert code == 0, stderr
    rep = json.loads(stdout)
    assert rep["params"]["min_hits_per_scanner"] == {"/scan_0": 5, "/scan_1": 5}
    assert rep["scanners"] == counted["fuzzy"]
