"""Quality of crowdscan on foreign recordings at several scan rates (not a test; run it).

``python tests/robustness/robust_measure.py [--out DIR] [--quick]`` prints JSON: for
each set-up (``robust_gen`` room, 5 walkers crossing, 20 s, default parameters, the
first 10.5 s — the reference background's learning — not evaluated) MOTA / IDF1 / ID
switches of ``crowdscan track`` with both associations, the detection ratio of both
legs detectors, and in bodies mode the count errors of ``crowdscan count``
(``--loops``: people walk smooth loops instead of about-faces).  Ground truth is
written at the reader's frames (gt.csv's definition).
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from robust_gen import Spec, World, generate, gt_at_frames, loop_people, standard_people

CROWDSCAN = str(Path(sys.executable).with_name("crowdscan"))
START = "10.5"


def _run(*args: str) -> str:
    res = subprocess.run([CROWDSCAN, *args], capture_output=True, text=True, check=False)
    if res.returncode:
        raise RuntimeError(f"crowdscan {' '.join(args)}: {res.stderr.strip()}")
    return res.stdout


def setups(quick: bool) -> dict[str, tuple[str, list[Spec]]]:
    """name → (mode, scanners)."""
    out: dict[str, tuple[str, list[Spec]]] = {}
    rates = (10.0, 40.0) if quick else (10.0, 15.0, 30.0, 40.0)
    for rate in rates:
        # two corner scanners, rates 3 % apart (unsynchronised), SICK-style second one
        out[f"legs_2x1081_{rate:g}Hz"] = ("legs", [
            Spec("/front/scan", "/laser_front", 1081, 270.0, rate, (0.3, 0.3, math.pi / 4),
                 phase_s=0.004),
            Spec("/rear/scan", "/laser_rear", 811, 270.0, rate * 0.97,
                 (11.7, 9.7, -3 * math.pi / 4), phase_s=0.021, no_return=0.0, negative=True)])
        out[f"legs_1x361_{rate:g}Hz"] = ("legs", [
            Spec("/scan", "laser", 361, 180.0, rate, (0.3, 0.3, math.pi / 4), phase_s=0.004)])
    for rate in (rates if not quick else (12.5,)):
        out[f"bodies_441+541_{rate:g}Hz"] = ("bodies", [
            Spec("/lidar_a/scan", "lidar_a", 441, 110.0, rate, (0.2, 0.2, math.radians(38)),
                 phase_s=0.01, range_max=20.0),
            Spec("/lidar_b/scan", "lidar_b", 541, 270.0, rate * 1.2, (11.8, 9.8, -2.4),
                 phase_s=0.037, no_return=0.0, range_max=25.0, negative=True)])
    return out


def measure(name: str, mode: str, specs: list[Spec], root: Path,
            loops: bool = False) -> dict[str, Any]:
    people = loop_people(5) if loops else standard_people(5)
    world = World(specs, people, duration=20.0, start_s=1.7e9, mode=mode, seed=len(name))
    gen = generate(world, root / name)
    gt_at_frames(world, gen)
    gt, res = str(gen.gt_csv), {}
    for assoc in ("rbmcdaf", "independent"):
        out = root / name / assoc
        _run("track", str(gen.path), "--out", str(out), "--mode", mode, "--association", assoc)
        e = json.loads(_run("evaluate", str(out / "tracks.csv"), gt, "--start", START,
                            "--json"))
        res[assoc] = {k: e[k] for k in ("mota", "idf1", "id_switches", "false_positives",
                                        "misses", "num_objects", "success_ratio")}
    if mode == "legs":
        for det in ("accumulation", "clustering"):
            out = root / name / det
            _run("detect", str(gen.path), "--out", str(out), "--detector", det)
            e = json.loads(_run("evaluate-detection", str(out / "detections.csv"), gt,
                                "--scanners", str(gen.scanners_toml), "--every", "5",
                                "--start", START, "--json"))
            s1 = e["situation"]["I"]
            res[det] = {"ratio_I": s1["ratio_mean"], "clean_I": s1["clean_ratio_mean"],
                        "noisy_new": e["noisy"].get("new_all_frames")}
    else:
        out = root / name / "count"
        _run("count", str(gen.path), "--out", str(out))
        res["count"] = json.loads(_run("evaluate-count", str(out / "counts.csv"), gt,
                                       "--scanners", str(gen.scanners_toml), "--start",
                                       START, "--json"))
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--loops", action="store_true",
                    help="people walk smooth loops instead of back and forth")
    args = ap.parse_args()
    root = args.out or Path(tempfile.mkdtemp(prefix="robust_measure_"))
    results = {name: measure(name, mode, specs, root, args.loops)
               for name, (mode, specs) in setups(args.quick).items()}
    print(json.dumps(results, indent=2))
    if args.out is None:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
