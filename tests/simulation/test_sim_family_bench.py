"""benchmarks/bench_family.py on two short tuning seeds: what it measures adds up."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

from crowdscan import app
from crowdscan.config import Config

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_family.py"


def _load() -> ModuleType:
    # as `python benchmarks/bench_family.py` runs it: its sibling modules importable
    if str(_PATH.parent) not in sys.path:
        sys.path.append(str(_PATH.parent))
    spec = importlib.util.spec_from_file_location("bench_family", _PATH)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["bench_family"] = module
    spec.loader.exec_module(module)
    return module


bench = _load()


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("family")
    return dict(bench.measure([7], ("legs", "bodies"), duration=3.0, out=out), out=out)


def test_every_run_is_measured_and_the_classes_add_up(report: dict[str, Any]) -> None:
    assert [s["mode"] for s in report["per_seed"]] == ["legs", "bodies"]
    assert not report["held_out"]
    for s in report["per_seed"]:
        assert s["drawn"]["seed"] == 7 and s["people_at_start"] >= 1
        (run,) = s["runs"]
        assert run["association"] == "rbmcdaf" and run["frames"] > 0
        b = run["breakdown"]
        assert b["misses"]["total"] == run["misses"]
        assert b["false_positives"]["total"] == run["false_positives"]
        assert sum(v for k, v in b["false_positives"].items() if k != "total") == \
            run["false_positives"]
        assert b["id_switches"]["total"] == run["id_switches"]
        for axis in ("by_returns", "by_motion", "by_time"):
            assert sum(c["misses"] for c in b["misses"][axis].values()) == run["misses"]
            assert sum(c["rows"] for c in b["misses"][axis].values()) == run["gt_rows"]
        assert run["realtime_factor"] > 0 and run["ms_per_frame_pipeline"] > 0
    legs, bodies = (s["runs"][0] for s in report["per_seed"])
    assert legs["det_ratio_I"] is not None and "count_var" not in legs
    assert bodies["count_per_scanner"] and bodies["count_var_worst"] >= bodies["count_var"]


def test_the_runs_are_what_crowdscan_track_and_evaluate_give(report: dict[str, Any]) -> None:
    s = report["per_seed"][0]
    rec = report["out"] / "random-legs-7"
    cfg = Config().with_pipeline(mode="legs")
    again = app.track(cfg, rec / "recording.mcap", rec / "again")
    m = app.evaluate(cfg, rec / "again" / "tracks.csv", rec / "gt.csv")
    assert again.frames == s["runs"][0]["frames"]
    assert (m.mota, m.misses, m.false_positives) == pytest.approx(
        (s["runs"][0]["mota"], s["runs"][0]["misses"], s["runs"][0]["false_positives"]))
    assert (rec / "track-rbmcdaf" / "detections.csv").is_file()


def test_summary_medians_worst_deciles_and_table(report: dict[str, Any]) -> None:
    summary = report["summary"]
    assert set(summary) == {"legs/rbmcdaf", "bodies/rbmcdaf"}
    legs = summary["legs/rbmcdaf"]
    assert legs["seeds"] == [7] and legs["targets"]["mota"].startswith("median >= 0.90")
    assert legs["metrics"]["mota"]["median"] == pytest.approx(report["per_seed"][0]["runs"][0]
                                                              ["mota"])
    text = bench.table(report)
    assert "== legs/rbmcdaf" in text and "worst decile" in text and "miss rate by_returns" in text
    json.dumps({k: v for k, v in report.items() if k != "out"})


def test_worst_decile_is_the_bad_end() -> None:
    values = [float(v) for v in range(1, 11)]
    assert bench._stat(values, "mota") == {"median": 5.5, "worst_decile": pytest.approx(1.9),
                                           "n": 10}
    assert bench._stat(values, "misses")["worst_decile"] == pytest.approx(9.1)
    assert bench._stat([None, float("nan")], "idf1")["median"] is None
    assert np.isclose(bench._stat([0.5], "idf1")["worst_decile"], 0.5)


def test_stages_charge_every_miss_to_one_stage(tmp_path: Path) -> None:
    report = bench.measure([7], ("legs",), duration=3.0, out=tmp_path, stages=True)
    (run,) = report["per_seed"][0]["runs"]
    stages = run["stages"]
    assert sum(c["rows"] for c in stages.values()) == run["gt_rows"]
    assert sum(c["misses"] for c in stages.values()) == run["misses"]
    names = importlib.import_module("family_stages").STAGES
    for cell in stages.values():
        assert sum(cell[k] for k in names) == cell["misses"]
        assert 0 <= cell["maximum_now"] <= cell["rows"]
    # the people present from the first frame: most rows have a maximum and a track near
    busy = max(stages.values(), key=lambda c: c["rows"])
    assert busy["maximum_now"] > busy["rows"] / 2 and busy["confirmed_near"] > busy["rows"] / 2
    pooled = report["summary"]["legs/rbmcdaf"]["stages"]
    assert pooled == stages
    assert "stages, returns" in bench.table(report)
