"""Every number of the README's results table, measured again as ``docs/results.md`` makes it.

One entry per row of README's "Results at a glance": ``readme`` (the row as
the README states it) and ``measured`` (what this run gives), each made by
the commands of the results page (the CLI in-process, in a temp folder):

- ``detection``: ``hall`` 60 s seed 1, ``detect --learn`` an empty hall (12 s,
  seed 2), ``evaluate-detection --start 1`` (results.md §2.1);
- ``tracking_hall`` / ``success_hall``: ``track --learn background.mcap`` and
  ``evaluate`` on the same recording (§4.1);
- ``first_frame``: ``track`` without and with ``--learn`` on ``hall``,
  ``corridor``, ``crowd``, ``lab`` (bodies), 60 s, seeds 1–3, ``evaluate
  --start 0``: the range over the seeds (README; §4.1's runs from the first frame);
- ``count_lab``: [R] Table 1 on ``lab`` 130 s seed 12 (§1.1,
  ``bench_segmentation.table``): /scan_0 var(Δn) of fuzzy and of the best threshold;
- ``registration``: 12 seeds (§3.2, ``bench_background.registration_quality``);
- ``pipeline_cost``: ``hall`` 30 s (§6.1, ``bench_rbmcdaf.pipeline_hall``,
  wall ms best of 3 — on a loaded machine this is higher than on a quiet one);
- ``stonesoup``: only where Stone Soup is installed (§4.4 uses a venv of its
  own: ``benchmarks/peer_stonesoup.py``); otherwise the reason;
- ``moving_robot``: ``track`` (defaults) on ``person_following_outdoor_1.bag`` from
  ``../shared/data/real/`` and ``evaluate --protocol leg_tracker`` (§4.5), with the
  track call's CPU time;
- ``line_counts``: ``corridor`` 120 s seeds 2–6, ``track --learn``, ``analyze
  --start 2`` in the preset's zones (§8.2): per seed and direction, tracked
  against true crossings over the 3 lines.

``python benchmarks/bench_claims.py [ROW ...]`` runs some rows only.  The
whole takes ≈ 10 CPU minutes.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import tempfile
import time
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from click.testing import CliRunner

from crowdscan.analytics.presets import preset_zones
from crowdscan.app.analyze import analyze
from crowdscan.app.legtracker import evaluate_leg_tracker
from crowdscan.cli import main
from crowdscan.simulation import simulate, write_simulation

HERE = Path(__file__).resolve().parent
README = {
    "detection": "stance-foot detection ratio, hall, situation I / II: 98.7 % / 99.1 %",
    "tracking_hall": "tracking hall, 60 s: MOTA / IDF1 / ID switches (RBMC-DAF, with "
                     "--learn): 0.989 / 0.959 / 9",
    "success_hall": "[C] success ratio, hall (60 s): 91.9 % (113 of 123)",
    "first_frame": "MOTA from the first frame without --learn (60 s, seeds 1–3): hall / "
                   "corridor / crowd / lab 0.955–0.958 / 0.946–0.962 / 0.935–0.953 / "
                   "0.966–0.982 (with --learn: 0.986–0.989 / the same / 0.941–0.951 / the same)",
    "count_lab": "people count var(Δn), lab, one scanner: fuzzy vs best threshold 0.209 vs "
                 "0.443 (seed 12)",
    "registration": "registration of 4 scanners from 0.2–0.3 m / 3–5° off (12 seeds): "
                    "≤ 1.28 cm, ≤ 0.037°",
    "pipeline_cost": "legs pipeline cost per frame (hall, RBMC-DAF / independent): "
                     "1.70–1.83 / 1.14–1.25 ms",
    "stonesoup": "tracker on the same detections vs Stone Soup GNN / JPDA: 23.9× / 46.6× "
                 "faster, MOTA 0.872 vs 0.651 / 0.637",
    "moving_robot": "moving robot, leg_tracker's person_following_outdoor_1 (valid / ID "
                    "switches / misses / MOTP): 6,163 / 2 / 14 / 0.068 m (≈ 49× real time, CPU)",
    "line_counts": "line counts from the tracks vs the truth, corridor 120 s, 5 seeds, 3 lines "
                   "pooled, per direction: within 5.0 % (0–6 off, of 101–121)",
}


def _bench(name: str) -> Any:
    """Another benchmark module of this folder."""
    spec = importlib.util.spec_from_file_location(name, HERE / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def cli(*args: object) -> str:
    """One crowdscan command in-process; its stdout (a failure raises)."""
    res = CliRunner().invoke(main, [str(a) for a in args])
    if res.exit_code != 0:
        raise RuntimeError(f"crowdscan {' '.join(map(str, args))}: {res.output.strip()}")
    return res.output


def _evaluate(tracks: Path, gt: Path, start: float) -> dict[str, Any]:
    d: dict[str, Any] = json.loads(cli("evaluate", tracks, gt, "--json", "--start", start))
    return d


def hall_rows(tmp: Path) -> dict[str, Any]:
    """Detection ratio, tracking metrics and [C] success on ``hall`` 60 s seed 1."""
    hall = tmp / "hall1"
    cli("simulate", "hall", "--duration", 60, "--seed", 1, "--out", hall, "--quiet")
    empty = tmp / "empty.toml"
    empty.write_text((hall / "scene.toml").read_text().replace(
        'source = "replay"', 'source = "crowd"', 1))
    write_simulation(simulate("hall", duration=12.0, seed=2, scene=empty), tmp / "hall_empty")
    cli("detect", hall / "recording.mcap", "--scanners", hall / "scanners.toml", "--learn",
        tmp / "hall_empty" / "recording.mcap", "--out", tmp / "acc")
    det = json.loads(cli("evaluate-detection", tmp / "acc" / "detections.csv", hall / "gt.csv",
                         "--start", 1, "--json"))["situation"]
    cli("track", hall / "recording.mcap", "--scanners", hall / "scanners.toml", "--learn",
        hall / "background.mcap", "--out", tmp / "rb")
    m = _evaluate(tmp / "rb" / "tracks.csv", hall / "gt.csv", 0.0)
    return {
        "detection": {"ratio_I_pct": round(100 * det["I"]["ratio_mean"], 2),
                      "ratio_II_pct": round(100 * det["II"]["ratio_mean"], 2)},
        "tracking_hall": {"mota": round(m["mota"], 3), "idf1": round(m["idf1"], 3),
                          "id_switches": m["id_switches"]},
        "success_hall": {"success_pct": round(100 * m["success_ratio"], 1),
                         "successful": m["successful"], "trajectories": m["trajectories"]},
    }


def first_frame(tmp: Path) -> dict[str, Any]:
    """MOTA from the first frame, without and with ``--learn``, 4 presets × seeds 1–3."""
    out: dict[str, Any] = {}
    for preset in ("hall", "corridor", "crowd", "lab"):
        mode = ["--mode", "bodies"] if preset == "lab" else []
        got: dict[str, list[float]] = {"without_learn": [], "with_learn": []}
        for seed in (1, 2, 3):
            sim = tmp / f"{preset}{seed}"
            cli("simulate", preset, "--duration", 60, "--seed", seed, "--out", sim, "--quiet")
            for key, learn in (("without_learn", []),
                               ("with_learn", ["--learn", sim / "background.mcap"])):
                res = tmp / f"{preset}{seed}_{key}"
                cli("track", sim / "recording.mcap", "--out", res, *mode, *learn)
                got[key].append(round(_evaluate(res / "tracks.csv", sim / "gt.csv", 0.0)["mota"],
                                      3))
        out[preset] = {k: {"seeds": v, "range": [min(v), max(v)]} for k, v in got.items()}
    return out


def count_lab() -> dict[str, Any]:
    """[R] Table 1 on ``lab`` seed 12: /scan_0 var(Δn), fuzzy and the best threshold."""
    res = _bench("bench_segmentation").table([12])["12"]
    var = {name: m["/scan_0"]["var"] for name, m in res["table"].items()}
    fuzzy = var.pop("fuzzy")
    best = min(var, key=var.__getitem__)
    return {"fuzzy_var": round(fuzzy, 3), "best_threshold": best,
            "best_threshold_var": round(var[best], 3)}


def registration() -> dict[str, Any]:
    r: dict[str, Any] = _bench("bench_background").registration_quality(range(1, 13))
    return {"worst_cm": r["worst_cm"], "worst_deg": r["worst_deg"], "seeds": len(r["runs"])}


def pipeline_cost() -> dict[str, Any]:
    r = _bench("bench_rbmcdaf").pipeline_hall()
    return {a: {"ms_per_frame": r[a]["ms_per_frame"], "runs": r[a]["ms_per_frame_runs"]}
            for a in ("rbmcdaf", "independent")} | {"timing": "wall, best of 3, machine shared"}


def stonesoup() -> dict[str, Any]:
    if importlib.util.find_spec("stonesoup") is None:
        return {"skipped": "stonesoup is not installed here; §4.4 runs "
                           "benchmarks/peer_stonesoup.py in a venv of its own"}
    done = subprocess.run([sys.executable, str(HERE / "peer_stonesoup.py"), "--source",
                           "pipeline", "--seconds", "60", "--seed", "1"], capture_output=True,
                          text=True, check=True)
    parsed: dict[str, Any] = json.loads(done.stdout)
    return parsed


def line_counts(tmp: Path) -> dict[str, Any]:
    """``corridor`` 120 s seeds 2–6: tracked vs true crossings over the 3 lines, per direction."""
    rows = []
    for seed in (2, 3, 4, 5, 6):
        sim = tmp / f"c{seed}"
        cli("simulate", "corridor", "--duration", 120, "--seed", seed, "--out", sim, "--quiet")
        cli("track", sim / "recording.mcap", "--out", sim / "res", "--learn",
            sim / "background.mcap")
        zones = preset_zones("corridor", (-10.0, 10.0, -1.5, 1.5))
        a = analyze(sim / "res", zones, sim / "an", gt=sim / "gt.csv", start=2.0, figures=False)
        assert a.errors is not None
        for direction in ("forward", "backward"):
            tracked = sum(v[direction]["tracked"] for v in a.errors["lines"].values())
            truth = sum(v[direction]["truth"] for v in a.errors["lines"].values())
            rows.append({"seed": seed, "direction": direction, "tracked": tracked,
                         "truth": truth, "off": abs(tracked - truth),
                         "relative_pct": round(100 * abs(tracked - truth) / truth, 1)})
    return {"rows": rows, "worst_pct": max(r["relative_pct"] for r in rows),
            "off": [min(r["off"] for r in rows), max(r["off"] for r in rows)],
            "truth": [min(r["truth"] for r in rows), max(r["truth"] for r in rows)]}


def moving_robot(tmp: Path) -> dict[str, Any]:
    """``person_following_outdoor_1``: ``track`` with defaults, scored by leg_tracker's
    protocol (results.md §4.5); CPU seconds of the track call."""
    zipped = HERE.parent.parent / "shared" / "data" / "real" / "person_following_outdoor_1.bag.zip"
    if not zipped.is_file():
        return {"skipped": f"{zipped} is not there"}
    with zipfile.ZipFile(zipped) as z:
        z.extractall(tmp)
    bag = next(tmp.rglob("person_following_outdoor_1.bag"))
    cpu = time.process_time()
    cli("track", bag, "--out", tmp / "pf")
    cpu = time.process_time() - cpu
    m = evaluate_leg_tracker(bag, tmp / "pf" / "tracks.csv")
    return {"metrics": m.as_dict(),
            "track_cpu_s": round(cpu, 1)}


def measure(wanted: set[str] | None = None) -> dict[str, Any]:
    """The rows (``wanted``: some of them), each ``{"readme": …, "measured": …}``."""
    parts: dict[str, Callable[[Path], dict[str, Any]]] = {
        "hall": hall_rows,
        "first_frame": lambda t: {"first_frame": first_frame(t)},
        "count_lab": lambda t: {"count_lab": count_lab()},
        "registration": lambda t: {"registration": registration()},
        "pipeline_cost": lambda t: {"pipeline_cost": pipeline_cost()},
        "stonesoup": lambda t: {"stonesoup": stonesoup()},
        "moving_robot": lambda t: {"moving_robot": moving_robot(t)},
        "line_counts": lambda t: {"line_counts": line_counts(t)},
    }
    measured: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="crowdscan-claims-") as tmp:
        for name, part in parts.items():
            rows = ("detection", "tracking_hall", "success_hall") if name == "hall" else (name,)
            if wanted and not wanted & {name, *rows}:
                continue
            print(f"  claims: {name} …", file=sys.stderr, flush=True)
            folder = Path(tmp) / name
            folder.mkdir()
            try:
                measured |= part(folder)
            except Exception as err:  # report and go on: one broken row must not hide the rest
                measured |= {row: {"error": f"{type(err).__name__}: {err}"} for row in rows}
    return {row: {"readme": README[row], "measured": measured[row]}
            for row in README if row in measured}


def run() -> dict[str, object]:
    """``make bench``: every row."""
    return measure()


if __name__ == "__main__":
    print(json.dumps(measure(set(sys.argv[1:]) or None), indent=2))
