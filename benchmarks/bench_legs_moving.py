"""Leg detection without a background, on leg_tracker's labelled training scans (real data).

``../shared/data/real/leg_tracker_training/`` (Leigh et al., ICRA 2015; BSD-3):
``positive_*_extracted.bag`` — full Hokuyo scans (``/training_scan``) of people
walking past a wheelchair robot with each labelled leg's cluster position on
``/leg_cluster_positions``; ``negative_2.bag`` — three scanners' scans of scenes
without people (every segment is a negative).

Every scan is cut into segments (:func:`crowdscan.legs.segments.segment_points`);
a segment whose centre is within :data:`MATCH_M` of a labelled leg is that
leg's (a label with none is a leg the segmentation lost: a miss for every
method).  Held out by recording: **train** on ``positive_1/2/3`` and the
negative bag's ``/left_scan`` and ``/rear_scan``, **test** on ``positive_4/6``
and ``/right_scan``.  Methods, each scored on the test scans:

``all segments``
    every segment is a leg ([C]'s clustering baseline with no background);
``width``
    the segments detector's size test (``min_points``, ``leg_min … leg_max``);
``width + in front``
    the size test and nearer than both neighbours (the detector's test before);
``width + stands free``
    the segments detector's leg test: the size test, in front of a neighbour
    on at least one side and flush with neither
    (:mod:`crowdscan.legs.segments`);
``random forest``
    scikit-learn's ``RandomForestClassifier`` (200 trees, leaves of ≥ 2, seed
    0; leg_tracker's method) on :func:`crowdscan.legs.features.segment_features`,
    at the probability threshold whose out-of-bag recall on the *training* legs
    equals the ``width + stands free`` rule's there (so the two compare at one
    recall); only when scikit-learn is installed (the ``bench`` extra).

Precision = legs found / segments called legs (positive scans' labelled legs and
every negative scan's segment; unlabelled segments of positive scans are not
counted, as leg_tracker trains); recall = legs found / labelled legs.

**The simulated robot** (``robot``): ``crowdscan simulate robot`` on the
held-out seed :data:`ROBOT_SEED` (60 s; and the same drive with
:data:`CLUTTER` thin posts on the floor, a furnished room), tracked with the
default (``background = "world"``: the recording has ``/tf``) and with
``background = "none"``, scored by ``evaluate --protocol leg_tracker``; the
cost is the CPU time of :func:`crowdscan.app.track` (reading the recording,
placing the scans, the offline stage) against the drive's length — the
issue's "≥ 20× real time for one 10 Hz scanner".

    python benchmarks/bench_legs_moving.py          # JSON
    python benchmarks/bench_legs_moving.py robot    # only the simulated robot
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from crowdscan.app import evaluate_leg_tracker, track
from crowdscan.config import Config
from crowdscan.io.rosbag import open_recording
from crowdscan.legs.features import N_FEATURES, segment_features
from crowdscan.legs.segments import SegmentsParams, segment_points
from crowdscan.simulation.platform import PlatformParams, simulate_platform, write_platform
from crowdscan.types import FloatArray, Points

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real" / \
    "leg_tracker_training"
MATCH_M = 0.15
TRAIN = ("positive_1_extracted.bag", "positive_2_extracted.bag", "positive_3_extracted.bag")
TEST = ("positive_4_extracted.bag", "positive_6_extracted.bag")
NEG_TRAIN = ("/left_scan", "/rear_scan")
NEG_TEST = ("/right_scan",)
ORIGIN = np.zeros((1, 2))
#: columns of segment_features (the forest's); the rules also read the two after them
FEATURES = N_FEATURES
#: the segments detector's leg test
RULE = "width + stands free"
#: the simulated robot's seed (held out: ≥ 1000, never looked at while tuning) and posts
ROBOT_SEED = 1000
CLUTTER = 300


def _points(scan: Any) -> Points:
    ok = np.flatnonzero(np.isfinite(scan.ranges))
    ang = scan.scanner.angles[ok]
    r = scan.ranges[ok]
    xy = np.column_stack([r * np.cos(ang), r * np.sin(ang)])
    return Points(xy, np.zeros(ok.size, np.int64), ok.astype(np.int64))


def _scan_rows(points: Points, params: SegmentsParams) -> tuple[FloatArray, FloatArray]:
    """The segments' features, then (bench-only columns) ``front_sides`` and ``flush``."""
    seg = segment_points(points, ORIGIN, params)
    return np.column_stack([segment_features(seg, points, ORIGIN), seg.front_sides,
                            seg.flush]), seg.centre


def positives(name: str, params: SegmentsParams) -> tuple[FloatArray, np.ndarray, int]:
    """Features of a positive bag's segments, which are labelled legs, and the labels' count."""
    with open_recording(DATA / name) as rec:
        labels = [(t, np.array([[p.position.x, p.position.y] for p in m.poses]).reshape(-1, 2))
                  for t, m in rec.messages("/leg_cluster_positions")]
        bag_ns, _ = rec.scan_times("/training_scan")
        scans = list(rec.scans())
    label_t = np.array([t for t, _ in labels], np.int64)
    feats, is_leg, n_labels = [], [], 0
    for scan, t in zip(scans, bag_ns, strict=True):
        k = int(np.argmin(np.abs(label_t - t)))
        legs = labels[k][1]
        f, centre = _scan_rows(_points(scan), params)
        n_labels += legs.shape[0]
        if not legs.shape[0] or not centre.shape[0]:
            continue
        d = np.hypot(centre[:, None, 0] - legs[None, :, 0], centre[:, None, 1] - legs[None, :, 1])
        # each label takes its nearest segment within MATCH_M; other segments are unlabelled
        best = np.argmin(d, axis=0)
        hit = d[best, np.arange(legs.shape[0])] <= MATCH_M
        feats.append(f[best[hit]])
        is_leg.append(np.ones(int(hit.sum()), bool))
    return np.concatenate(feats), np.concatenate(is_leg), n_labels


def negatives(topics: tuple[str, ...], params: SegmentsParams) -> tuple[FloatArray, int]:
    """Features of every segment of the negative bag's scans on ``topics``, and the scans."""
    rows = []
    for topic in topics:   # one scanner at a time: the bag has no poses for them
        with open_recording(DATA / "negative_2.bag", [topic]) as rec:
            rows += [_scan_rows(_points(scan), params)[0] for scan in rec.scans()]
    return np.concatenate(rows), len(rows)


def _rules(f: FloatArray, p: SegmentsParams) -> dict[str, np.ndarray]:
    width = (f[:, 0] >= p.min_points) & (f[:, 1] >= p.leg_min) & (f[:, 1] <= p.leg_max)
    return {"all segments": np.ones(f.shape[0], bool), "width": width,
            "width + in front": width & (f[:, 8] > 0),
            "width + stands free": width & (f[:, FEATURES] >= 1) & (f[:, FEATURES + 1] == 0)}


def _score(pos_call: np.ndarray, neg_call: np.ndarray, n_labels: int, n_neg: int
           ) -> dict[str, float]:
    tp, fp = int(pos_call.sum()), int(neg_call.sum())
    return {"precision": round(tp / max(tp + fp, 1), 4), "recall": round(tp / n_labels, 4),
            "false_legs_per_negative_scan": round(fp / n_neg, 3)}


def _forest(forest_class: Any, train: list[tuple[FloatArray, np.ndarray, int]],
            neg_train: FloatArray, pos_test: FloatArray, neg_test: FloatArray, n_labels: int,
            n_neg: int, p: SegmentsParams) -> dict[str, float]:
    """The forest at the threshold whose out-of-bag recall on the training legs is the rule's."""
    pos_train = np.concatenate([f for f, _, _ in train])
    x = np.concatenate([pos_train, neg_train])[:, :FEATURES]
    y = np.concatenate([np.ones(pos_train.shape[0], bool), np.zeros(neg_train.shape[0], bool)])
    forest = forest_class(n_estimators=200, min_samples_leaf=2, random_state=0, n_jobs=1,
                          oob_score=True).fit(x, y)
    oob = forest.oob_decision_function_[: pos_train.shape[0], 1]
    rule_recall = float(_rules(pos_train, p)[RULE].mean())
    threshold = float(np.quantile(oob, 1.0 - rule_recall))
    t1 = time.process_time()
    pos_call = forest.predict_proba(pos_test[:, :FEATURES])[:, 1] >= threshold
    neg_call = forest.predict_proba(neg_test[:, :FEATURES])[:, 1] >= threshold
    scored: dict[str, float] = _score(pos_call, neg_call, n_labels, n_neg)
    scored["threshold"] = round(threshold, 4)
    scored["predict_cpu_ms_per_segment"] = round(
        1e3 * (time.process_time() - t1) / (pos_test.shape[0] + neg_test.shape[0]), 4)
    return scored


def robot(seed: int = ROBOT_SEED, duration: float = 60.0) -> dict[str, Any]:
    """The simulated robot's scores and cost, per background and furnishing (module docstring)."""
    out: dict[str, Any] = {"seed": seed, "duration_s": duration}
    with tempfile.TemporaryDirectory(prefix="bench-robot-") as tmp:
        for clutter in (0, CLUTTER):
            run_ = simulate_platform(duration, seed, PlatformParams(clutter=clutter))
            rec = write_platform(run_, Path(tmp) / f"sim{clutter}") / "recording.mcap"
            length = (run_.scans[-1].stamp_ns - run_.scans[0].stamp_ns) / 1e9
            for background in ("world", "none"):
                cfg = Config() if background == "world" else \
                    Config().with_section("pipeline", background="none")
                res = Path(tmp) / f"t{clutter}{background}"
                t0 = time.process_time()
                track(cfg, rec, res)
                cpu = time.process_time() - t0
                m = evaluate_leg_tracker(rec, res / "tracks.csv").as_dict()
                m.update(cpu_s=round(cpu, 2), ms_per_scan=round(1e3 * cpu / len(run_.scans), 2),
                         x_real_time=round(length / cpu, 1))
                out[f"clutter {clutter}, {background}"] = m
    return out


def run() -> dict[str, Any]:
    out = {"robot": robot()}
    out.update(training_scans())
    return out


def training_scans() -> dict[str, Any]:
    """The leg tests on leg_tracker's labelled scans (module docstring)."""
    if not DATA.is_dir():
        return {"skipped": f"{DATA} not available"}
    p = SegmentsParams()
    t0 = time.process_time()
    train = [positives(n, p) for n in TRAIN]
    test = [positives(n, p) for n in TEST]
    neg_train, _ = negatives(NEG_TRAIN, p)
    neg_test, n_neg = negatives(NEG_TEST, p)
    pos_test = np.concatenate([f for f, _, _ in test])
    n_labels = sum(n for _, _, n in test)
    out: dict[str, Any] = {
        "test": {"labelled_legs": n_labels, "found_by_segmentation": int(pos_test.shape[0]),
                 "negative_scans": n_neg, "negative_segments": int(neg_test.shape[0])},
        "train": {"legs": int(sum(f.shape[0] for f, _, _ in train)),
                  "negative_segments": int(neg_train.shape[0])},
        "methods": {}}
    for name, call in _rules(pos_test, p).items():
        out["methods"][name] = _score(call, _rules(neg_test, p)[name], n_labels, n_neg)
    try:
        from sklearn.ensemble import RandomForestClassifier
    except ImportError:
        out["methods"]["random forest"] = "scikit-learn not installed"
    else:
        out["methods"]["random forest"] = _forest(RandomForestClassifier, train, neg_train,
                                                  pos_test, neg_test, n_labels, n_neg, p)
    out["cpu_s"] = round(time.process_time() - t0, 2)
    return out


if __name__ == "__main__":
    print(json.dumps(robot() if sys.argv[1:] == ["robot"] else run(), indent=2))
