"""How the background starts: quality from the first frame, with and without ``--learn``.

Runs the commands a user runs on recordings made by ``crowdscan simulate``
(``SIM/<preset><seed>/``) and evaluates everything **from the first frame**
(``--start 0``):

- legs presets: ``track`` + ``evaluate`` (MOTA, IDF1), ``detect`` +
  ``evaluate-detection`` ([C]'s detection ratio I / II);
- bodies presets (``lab``): ``track --mode bodies`` + ``evaluate`` and
  ``count`` + ``evaluate-count`` (var(Δn) per scanner).

``--src`` picks the code (another checkout's ``src``) so that one script
measures before and after; ``--variant`` the background start::

    python benchmarks/bench_bgstart.py --sim /tmp/sim --work /tmp/w --variant whole
    python benchmarks/bench_bgstart.py ... --variant learn     # --learn background.mcap
    python benchmarks/bench_bgstart.py ... --variant stream    # --no-first-pass

``run()`` (``make bench``) measures the first pass's CPU time against
tracking's on one short simulation.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
CLI = str(Path(sys.executable).with_name("crowdscan"))
BODIES = ("lab",)


def _cli(args: list[str], src: Path, out_json: bool = False) -> Any:
    env = dict(os.environ, PYTHONPATH=str(src))
    done = subprocess.run([CLI, *args], capture_output=True, text=True, env=env, cwd=REPO,
                          check=False)
    if done.returncode != 0:
        raise SystemExit(f"crowdscan {' '.join(args)}: {done.stderr.strip()[-400:]}")
    return json.loads(done.stdout) if out_json else None


def measure(sim: Path, work: Path, src: Path, variant: str,
            extra: tuple[str, ...] = ()) -> dict[str, Any]:
    """Every metric of one simulation folder under one background start."""
    rec, gt = str(sim / "recording.mcap"), str(sim / "gt.csv")
    scn = ["--scanners", str(sim / "scanners.toml")]
    start = {"learn": ["--learn", str(sim / "background.mcap")], "stream": ["--no-first-pass"],
             "whole": [], "base": []}[variant]
    bodies = sim.name.rstrip("0123456789") in BODIES
    out: dict[str, Any] = {}
    res = work / "track"
    _cli(["track", rec, *scn, *start, *extra, "--out", str(res), "--mode",
          "bodies" if bodies else "legs"], src)
    m = _cli(["evaluate", str(res / "tracks.csv"), gt, "--json"], src, True)
    out.update(mota=m["mota"], idf1=m["idf1"], id_switches=m["id_switches"],
               fp=m["false_positives"], fn=m["misses"])
    if bodies:
        res = work / "count"
        _cli(["count", rec, *scn, *start, *extra, "--out", str(res)], src)
        c = _cli(["evaluate-count", str(res / "counts.csv"), gt, "--start", "0", "--json"],
                 src, True)
        out["count_var"] = {k: v["var"] for k, v in c["scanners"].items()}
        out["count_mean_abs"] = {k: v["mean_abs"] for k, v in c["scanners"].items()}
    else:
        res = work / "detect"
        _cli(["detect", rec, *scn, *start, *extra, "--out", str(res)], src)
        d = _cli(["evaluate-detection", str(res / "detections.csv"), gt, "--start", "0",
                  "--every", "15", "--json"], src, True)
        out["ratio_I"] = d["situation"]["I"]["ratio_mean"]
        out["ratio_II"] = d["situation"]["II"]["ratio_mean"]
    return out


def first_pass_cost(seconds: float = 20.0, seed: int = 1) -> dict[str, float]:
    """CPU seconds of the first pass and of tracking over one ``hall`` simulation, and per frame."""
    from crowdscan.config import Config
    from crowdscan.pipeline import Pipeline, frames_of
    from crowdscan.simulation import simulate

    sim = simulate("hall", duration=seconds, seed=seed)
    best_first = best_track = float("inf")
    frames = 0
    for _ in range(3):
        pipe = Pipeline.from_config(Config(), sim.scanners)
        t0 = time.process_time()
        pipe.prepare(sim.scans)
        t1 = time.process_time()
        frames = sum(1 for _ in pipe.run(frames_of(sim.scans, sim.frames)))
        t2 = time.process_time()
        best_first, best_track = min(best_first, t1 - t0), min(best_track, t2 - t1)
    return {"frames": frames, "first_pass_cpu_s": best_first, "track_cpu_s": best_track,
            "first_pass_ms_per_frame": 1000 * best_first / frames,
            "track_ms_per_frame": 1000 * best_track / frames,
            "ratio": best_first / best_track}


def run() -> dict[str, Any]:
    """``make bench``: the first pass's cost relative to tracking (CPU time, best of 3)."""
    return {"first_pass_cost_hall_20s": first_pass_cost()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim", type=Path, required=True, help="folder of <preset><seed>/ sims")
    ap.add_argument("--work", type=Path, required=True)
    ap.add_argument("--src", type=Path, default=REPO / "src")
    ap.add_argument("--variant", choices=("whole", "learn", "stream", "base"), default="whole")
    ap.add_argument("--runs", nargs="*", default=None, help="sim folder names (default: all)")
    ap.add_argument("--config", type=Path, default=None, help="--config for every command")
    ap.add_argument("--tag", default=None, help="work subfolder (default: the variant)")
    args = ap.parse_args()
    names = args.runs or sorted(p.name for p in args.sim.iterdir() if (p / "gt.csv").exists())
    extra = ("--config", str(args.config)) if args.config else ()
    table = {}
    for name in names:
        table[name] = measure(args.sim / name, args.work / (args.tag or args.variant) / name,
                              args.src, args.variant, extra)
        print(json.dumps({name: table[name]}), flush=True)


if __name__ == "__main__":
    main()
