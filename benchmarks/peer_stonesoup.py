"""Peer baseline: the same detections through Stone Soup's GNN and JPDA (EHM) and through ours.

Run it in a separate virtualenv that has Stone Soup (it must not go into the
project's shared one, it may pin other numpy/scipy)::

    python3.11 -m venv /tmp/ssvenv && /tmp/ssvenv/bin/pip install stonesoup -e .
    /tmp/ssvenv/bin/python benchmarks/peer_stonesoup.py [--source pipeline|synthetic]
        [--seconds 60] [--people 50] [--seed 0] [--json]

Without Stone Soup it prints a message and exits 0.

Detections.  ``--source pipeline`` (default when the pipeline exists) runs
the simulator's ``hall`` preset through crowdscan's legs pipeline and keeps
every frame's detections and the ground truth; ``--source synthetic``
generates foot detections directly: people walking on a 30 × 30 m floor, one
stance foot landing every ≈ 0.55 s (left/right alternating, ±0.12 m to the
side, up to 0.25 m ahead of the body centre), 3 cm noise, Poisson clutter, 5 %
missed steps.  Newly landed feet are ``new`` detections; in later frames the
stance foot persists (``new = False``).

Every tracker gets exactly the ``new`` detections of every frame (the update
measurements); ours also gets the persisting ones, which only keep tracks
alive — that is part of our tracker's input, Stone Soup has no notion of it.
Stone Soup's models are set to ours: constant velocity with the same ``q``,
an isotropic measurement noise of the detector's σ plus our foot-offset σ, a
multi-measurement initiator (3 points, like our ``min_confirm_hits``) and an
update-time deleter with our ``max_coast``.

Scores: motmetrics CLEAR-MOT on every frame, a match within 0.5 m of the
person's centre: MOTA, IDF1, ID switches; and ms per frame of the tracking
step alone (detections given), as process CPU time (``time.process_time``:
the machine is shared, and CPU time is what load does not inflate).

Each tracker runs in a fresh worker process of its own (as ``pyperf`` does),
given the sequence through a temporary pickle: none is timed in a heap shaped
by the simulation, the pipeline run and the evaluation that made the
sequence, or by the trackers before it.  Measured in one process after
``--source pipeline`` had run, ours was ≈ 20 % slower (1.33–1.47 against
1.06–1.25 ms per frame, interleaved runs); ``--in-process`` keeps that
behaviour.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import pickle
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

NS = 1_000_000_000


@dataclass
class Sequence:
    """Per frame: stamp, detections (all) and the ground truth."""

    stamps_ns: list[int]
    xy: list[np.ndarray]          # (M, 2)
    new: list[np.ndarray]         # (M,) bool
    sigma: float                  # detector σ of a detection, metres
    gt_ids: list[np.ndarray]
    gt_xy: list[np.ndarray]
    area: float
    source: str
    cov: list[np.ndarray] | None = None   # (M, 2, 2) per frame; None: sigma² I
    existence: list[np.ndarray] | None = None
    pipeline: dict[str, Any] | None = None   # ours through the full pipeline, for reference


# --------------------------------------------------------------- detections
def synthetic(seconds: float, people: int, seed: int, rate: float = 30.0) -> Sequence:
    """Foot detections of ``people`` walkers (see module docstring)."""
    rng = np.random.default_rng(seed)
    half = 15.0
    n_frames = int(seconds * rate)
    dt = 1.0 / rate
    pos = rng.uniform(-half + 1, half - 1, (people, 2))
    speed = rng.uniform(0.8, 1.5, people)
    goal = rng.uniform(-half + 1, half - 1, (people, 2))
    step_T = rng.uniform(0.5, 0.62, people)
    phase = rng.uniform(0, 1, people) * step_T
    side = rng.choice([-1.0, 1.0], people)
    foot = pos.copy()
    foot_age = np.full(people, 1e9)
    stamps, xys, news, gids, gxys = [], [], [], [], []
    for k in range(n_frames):
        to_goal = goal - pos
        d = np.linalg.norm(to_goal, axis=1)
        far = d < 0.5
        goal[far] = rng.uniform(-half + 1, half - 1, (int(far.sum()), 2))
        to_goal = goal - pos
        d = np.linalg.norm(to_goal, axis=1, keepdims=True)
        heading = to_goal / np.maximum(d, 1e-9)
        vel = heading * speed[:, None]
        pos = pos + vel * dt
        t = k * dt
        landed = np.floor((t + phase) / step_T) != np.floor((t - dt + phase) / step_T)
        landed &= rng.random(people) > 0.05
        normal = np.stack([-heading[:, 1], heading[:, 0]], axis=1)
        side = np.where(landed, -side, side)
        lead = rng.uniform(0.0, 0.25, people)
        new_foot = pos + heading * lead[:, None] + normal * (0.12 * side)[:, None]
        foot = np.where(landed[:, None], new_foot + rng.normal(0, 0.03, (people, 2)), foot)
        foot_age = np.where(landed, 0.0, foot_age + dt)
        visible = foot_age < step_T            # the stance foot persists for one step
        n_clutter = rng.poisson(0.3)
        clutter = rng.uniform(-half, half, (n_clutter, 2))
        xy = np.concatenate([foot[visible], clutter])
        new = np.concatenate([foot_age[visible] == 0.0, rng.random(n_clutter) < 0.3])
        stamps.append(round(t * NS))
        xys.append(xy)
        news.append(new)
        gids.append(np.arange(people))
        gxys.append(pos.copy())
    return Sequence(stamps, xys, news, 0.03, gids, gxys, (2 * half) ** 2, "synthetic")


def from_pipeline(seconds: float, seed: int, preset: str = "hall") -> Sequence:
    """Run crowdscan's legs pipeline (RBMC-DAF) on a simulated preset; keep detections + GT.

    The pipeline's own scores (with the accumulated image's coherency cue,
    which a detection list cannot carry) are kept in ``Sequence.pipeline``.
    """
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent))
    from bench_rbmcdaf import run_pipeline, simulate_frames
    from crowdscan.tracking.likelihood import covered_area

    sim, frames = simulate_frames(preset, seconds, seed)
    res = run_pipeline(sim, frames, "rbmcdaf", seed)
    dets = res.pop("detections")
    gt = sim.gt
    times, inv = np.unique(gt.time, return_inverse=True)
    order = np.argsort(inv, kind="stable")
    split = np.cumsum(np.bincount(inv))[:-1]
    rows = np.split(order, split)
    stamps = [int(d.stamp_ns) for d in dets]
    near = np.abs(np.array(stamps)[:, None] / NS - times[None, :]).argmin(axis=1)
    from crowdscan.config import Config

    area = covered_area(sim.scanners, Config().pipeline.coverage_range)
    return Sequence(stamps, [np.asarray(d.xy) for d in dets], [np.asarray(d.new) for d in dets],
                    0.03, [gt.person_id[rows[k]] for k in near],
                    [np.stack([gt.x[rows[k]], gt.y[rows[k]]], axis=1) for k in near], area,
                    f"pipeline:{preset}", [np.asarray(d.cov) for d in dets],
                    [np.asarray(d.existence) for d in dets], res)


# --------------------------------------------------------------- scoring
def score(seq: Sequence, track_ids: list[np.ndarray], track_xy: list[np.ndarray],
          max_dist: float = 0.5) -> dict[str, float]:
    """CLEAR-MOT over every frame with motmetrics."""
    import motmetrics as mm

    acc = mm.MOTAccumulator(auto_id=True)
    for gi, gx, ti, tx in zip(seq.gt_ids, seq.gt_xy, track_ids, track_xy, strict=True):
        dist = mm.distances.norm2squared_matrix(gx, tx, max_d2=max_dist**2)
        acc.update(gi.tolist(), ti.tolist(), np.sqrt(dist))
    mh = mm.metrics.create()
    s = mh.compute(acc, metrics=["mota", "motp", "idf1", "num_switches", "num_false_positives",
                                 "num_misses"], name="x")
    return {"mota": round(float(s["mota"].iloc[0]), 4), "motp": round(float(s["motp"].iloc[0]), 4),
            "idf1": round(float(s["idf1"].iloc[0]), 4),
            "id_switches": int(s["num_switches"].iloc[0]),
            "false_positives": int(s["num_false_positives"].iloc[0]),
            "misses": int(s["num_misses"].iloc[0])}


# --------------------------------------------------------------- trackers
def run_ours(seq: Sequence, association: str, seed: int) -> dict[str, Any]:
    """crowdscan's Tracker with the chosen association strategy."""
    from crowdscan.tracking.association import IndependentMAP
    from crowdscan.tracking.rbmcdaf import RBMCDAF
    from crowdscan.tracking.tracker import Tracker
    from crowdscan.types import Detections

    strategy = (RBMCDAF(rng=np.random.default_rng(seed)) if association == "rbmcdaf"
                else IndependentMAP())
    tracker = Tracker(association=strategy, area=seq.area)
    ids, xys = [], []
    elapsed = 0.0
    for k, (stamp, xy, new) in enumerate(zip(seq.stamps_ns, seq.xy, seq.new, strict=True)):
        if seq.cov is not None and seq.existence is not None:
            m = len(xy)
            det = Detections(stamp, xy, seq.cov[k], seq.existence[k], new, np.ones(m), "foot")
        else:
            det = Detections.build(stamp, xy, seq.sigma, new=new)
        t0 = time.process_time()
        est = tracker.step(det)
        elapsed += time.process_time() - t0
        ids.append(np.array([e.id for e in est], dtype=np.int64))
        xys.append(np.array([e.state[0:2] for e in est]).reshape(-1, 2))
    out: dict[str, Any] = {"tracker": f"crowdscan {association}"}
    out.update(score(seq, ids, xys))
    out["ms_per_frame"] = round(1e3 * elapsed / len(seq.stamps_ns), 4)
    return out


def run_stonesoup(seq: Sequence, kind: str) -> dict[str, Any]:
    """Stone Soup GNN or JPDA-with-EHM on the ``new`` detections of every frame."""
    from stonesoup.dataassociator.neighbour import GNNWith2DAssignment
    from stonesoup.dataassociator.probability import JPDAwithEHM
    from stonesoup.deleter.time import UpdateTimeDeleter
    from stonesoup.hypothesiser.distance import DistanceHypothesiser
    from stonesoup.hypothesiser.probability import PDAHypothesiser
    from stonesoup.initiator.simple import MultiMeasurementInitiator
    from stonesoup.measures import Mahalanobis
    from stonesoup.models.measurement.linear import LinearGaussian
    from stonesoup.models.transition.linear import (
        CombinedLinearGaussianTransitionModel,
        ConstantVelocity,
    )
    from stonesoup.predictor.kalman import KalmanPredictor
    from stonesoup.tracker.simple import MultiTargetMixtureTracker, MultiTargetTracker
    from stonesoup.types.detection import Clutter, Detection
    from stonesoup.types.state import GaussianState
    from stonesoup.updater.kalman import KalmanUpdater

    from crowdscan.tracking.tracker import TrackerParams

    tp = TrackerParams()
    # same motion model as ours; the foot offset folded into an isotropic noise
    sigma2 = seq.sigma**2 + 0.5 * (tp.detection.sigma_along**2 + tp.detection.sigma_across**2)
    transition = CombinedLinearGaussianTransitionModel([ConstantVelocity(tp.motion.q),
                                                        ConstantVelocity(tp.motion.q)])
    measurement = LinearGaussian(ndim_state=4, mapping=(0, 2), noise_covar=np.eye(2) * sigma2)
    predictor = KalmanPredictor(transition)
    updater = KalmanUpdater(measurement)
    gate = math.sqrt(tp.association.gate_d2)
    gnn = GNNWith2DAssignment(DistanceHypothesiser(predictor, updater, Mahalanobis(),
                                                   missed_distance=gate))
    deleter = UpdateTimeDeleter(datetime.timedelta(seconds=tp.deletion.max_coast))
    prior = GaussianState(np.zeros((4, 1)), np.diag([0.0, tp.initiation.velocity_var, 0.0,
                                                     tp.initiation.velocity_var]))
    initiator = MultiMeasurementInitiator(
        prior_state=prior, measurement_model=measurement,
        deleter=UpdateTimeDeleter(datetime.timedelta(seconds=tp.deletion.tentative_coast)),
        data_associator=gnn, updater=updater, min_points=tp.confirmation.min_confirm_hits)
    t0_dt = datetime.datetime(2000, 1, 1)
    frames: list[tuple[datetime.datetime, set[Detection]]] = []
    for stamp, xy, new in zip(seq.stamps_ns, seq.xy, seq.new, strict=True):
        when = t0_dt + datetime.timedelta(microseconds=stamp / 1000)
        frames.append((when, {Detection(np.array([[x], [y]]), timestamp=when,
                                        measurement_model=measurement)
                              for x, y in xy[new]}))
    if kind == "gnn":
        tracker: Any = MultiTargetTracker(initiator=initiator, deleter=deleter,
                                          detector=frames, data_associator=gnn,
                                          updater=updater)
    else:
        # P_D per frame as ours: a walking person lands a foot step_rate times a second
        dt = (seq.stamps_ns[1] - seq.stamps_ns[0]) / NS if len(seq.stamps_ns) > 1 else 1 / 30
        pd = 1.0 - math.exp(-tp.detection.step_rate * dt)
        clutter = tp.association.expected_clutter / seq.area
        jpda = JPDAwithEHM(PDAHypothesiser(predictor, updater, clutter_spatial_density=clutter,
                                           prob_detect=pd, prob_gate=0.997))
        tracker = MultiTargetMixtureTracker(initiator=initiator, deleter=deleter,
                                            detector=frames, data_associator=jpda,
                                            updater=updater)
    del Clutter
    ids: list[np.ndarray] = []
    xys: list[np.ndarray] = []
    number: dict[int, int] = {}
    it = iter(tracker)
    elapsed = 0.0
    for _ in frames:
        t0 = time.process_time()
        _, tracks = next(it)
        elapsed += time.process_time() - t0
        row_ids, row_xy = [], []
        for tr in tracks:
            key = id(tr)
            if key not in number:
                number[key] = len(number) + 1
            sv = tr.state_vector
            row_ids.append(number[key])
            row_xy.append((float(sv[0, 0]), float(sv[2, 0])))
        ids.append(np.array(row_ids, dtype=np.int64))
        xys.append(np.array(row_xy).reshape(-1, 2))
    out: dict[str, Any] = {"tracker": f"stonesoup {kind}"}
    out.update(score(seq, ids, xys))
    out["ms_per_frame"] = round(1e3 * elapsed / len(frames), 4)
    return out


def run_tracker(seq: Sequence, name: str, seed: int) -> dict[str, Any]:
    """One tracker on ``seq`` in this process: ``rbmcdaf``/``independent`` (ours) or
    ``gnn``/``jpda`` (Stone Soup)."""
    if name in ("rbmcdaf", "independent"):
        return run_ours(seq, name, seed)
    return run_stonesoup(seq, name)


def run_isolated(seq_file: Path, name: str, seed: int) -> dict[str, Any]:
    """:func:`run_tracker` in a fresh worker process (this script with ``--worker``)."""
    cmd = [sys.executable, __file__, "--worker", name, "--sequence", str(seq_file),
           "--seed", str(seed)]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"peer_stonesoup worker {name!r} failed "
                           f"(exit {done.returncode}): {done.stderr.strip()}")
    out: dict[str, Any] = json.loads(done.stdout)
    return out


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--source", choices=["pipeline", "synthetic"], default=None)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--people", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--trackers", default="rbmcdaf,independent,gnn,jpda")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--in-process", action="store_true",
                    help="time every tracker in this process instead of a fresh worker each")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--sequence", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        with open(args.sequence, "rb") as fh:
            print(json.dumps(run_tracker(pickle.load(fh), args.worker, args.seed)))
        return 0
    try:
        import stonesoup  # noqa: F401
    except ImportError:
        print("peer_stonesoup: stonesoup is not installed here; run it from a separate venv: "
              "python3.11 -m venv /tmp/ssvenv && /tmp/ssvenv/bin/pip install stonesoup -e . "
              "&& /tmp/ssvenv/bin/python benchmarks/peer_stonesoup.py")
        return 0
    source = args.source
    if source is None:
        try:
            import crowdscan.pipeline  # noqa: F401
            source = "pipeline"
        except ImportError:
            source = "synthetic"
    seq = (from_pipeline(args.seconds, args.seed) if source == "pipeline"
           else synthetic(args.seconds, args.people, args.seed))
    n_new = int(sum(int(n.sum()) for n in seq.new))
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        seq_file = Path(tmp) / "sequence.pkl"
        if not args.in_process:
            with open(seq_file, "wb") as fh:
                pickle.dump(seq, fh)
        for name in args.trackers.split(","):
            results.append(run_tracker(seq, name, args.seed) if args.in_process
                           else run_isolated(seq_file, name, args.seed))
            print(f"  {results[-1]}", file=sys.stderr, flush=True)
    ours = next((r for r in results if r["tracker"] == "crowdscan rbmcdaf"), None)
    if ours is not None:
        for r in results:
            r["speedup_of_ours"] = round(r["ms_per_frame"] / max(ours["ms_per_frame"], 1e-9), 1)
    report = {"source": seq.source, "frames": len(seq.stamps_ns), "new_detections": n_new,
              "people": int(max(len(g) for g in seq.gt_ids)), "seed": args.seed,
              "results": results}
    if seq.pipeline is not None:
        report["ours_full_pipeline"] = {k: seq.pipeline[k] for k in
                                        ("ms_per_frame", "stages_ms_per_frame", "metrics")}
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(f"source {seq.source}: {report['frames']} frames, {n_new} new detections, "
              f"{report['people']} people at most")
        print(f"{'tracker':24s} {'MOTA':>7s} {'IDF1':>7s} {'IDsw':>6s} {'FP':>7s} {'FN':>7s} "
              f"{'ms/frame':>9s} {'x ours':>7s}")
        for r in results:
            print(f"{r['tracker']:24s} {r['mota']:7.3f} {r['idf1']:7.3f} {r['id_switches']:6d} "
                  f"{r['false_positives']:7d} {r['misses']:7d} {r['ms_per_frame']:9.3f} "
                  f"{r.get('speedup_of_ours', float('nan')):7.1f}")
        if seq.pipeline is not None:
            pm = seq.pipeline["metrics"]
            print(f"(ours through the whole pipeline, coherency cue included: MOTA "
                  f"{pm['mota']:.3f}, IDF1 {pm['idf1']:.3f}, ID switches {pm['id_switches']})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
