"""Counting at other angular resolutions than the 0.25° the defaults were tuned on.

The truth of a count is "people whose returns span at least ``min_hits`` beams
of 0.25°" once the scanners' resolutions are known; the seeded ``lab``
simulations at 0.5° and 1° (30 s, seed 5) have per-scan mean ``|Δn|`` ceilings
measured with margin (measured: 0.5° fuzzy 0.39 / 0.31 per scanner, 0.42
fused; 1° 0.61 / 0.41, 0.59; with a fixed 5 returns as the truth the 1° count
was off by more than one person per scan).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from segbench import compare_on_simulation

from crowdscan.errors import InputError
from crowdscan.evaluation.counting import (
    CountEvalParams,
    beam_weights,
    evaluate_counts,
    present,
)
from crowdscan.fusion import FusionParams
from crowdscan.io.groundtruth import GroundTruthTable
from crowdscan.io.results import CountTable
from crowdscan.segmentation import FuzzyParams
from crowdscan.simulation import Simulation, make_scene, run_scene


def _gt(hits: list[list[int]]) -> GroundTruthTable:
    """One frame at t = 1 s, one person per row with the given hits per scanner."""
    h = np.array(hits, dtype=np.int64)
    n = h.shape[0]
    z = np.zeros(n)
    return GroundTruthTable(np.full(n, 1.0), np.arange(n, dtype=np.int64), z, z, z, z,
                            h.sum(axis=1), h, ("/a", "/b"))


def test_present_counts_reference_beams() -> None:
    gt = _gt([[5, 0], [4, 3], [0, 2], [1, 1], [0, 1]])
    # /a at 0.25° (as float32 stores it), /b at 1°: one /b return weighs 4 beams
    res = [float(np.float32(math.radians(0.25))), math.radians(1.0)]
    w = beam_weights(res, CountEvalParams().reference_resolution)
    assert present(gt, 0, 5, w).tolist() == [True, False, False, False, False]
    assert present(gt, 1, 5, w).tolist() == [False, True, True, False, False]
    # fused: 5, 4 + 12, 8, 1 + 4 = 5, 4 reference beams
    assert present(gt, None, 5, w).tolist() == [True, True, True, True, False]
    # without resolutions every return counts one
    assert present(gt, 1, 5).tolist() == [False] * 5
    assert present(gt, None, 5).tolist() == [True, True, False, False, False]


def test_evaluate_counts_with_resolutions() -> None:
    gt = _gt([[6, 3], [6, 2]])
    stamps = np.array([10**9, 10**9], dtype=np.int64)
    counts = CountTable(stamps, ("/a", "/b"), np.array([2.0, 2.0]))
    plain = evaluate_counts(counts, gt)
    assert plain.stats["/b"].bias == 2.0  # nobody has 5 returns from /b
    res = {"/a": math.radians(0.25), "/b": math.radians(0.5)}
    rep = evaluate_counts(counts, gt, resolutions=res)
    assert rep.stats["/a"].bias == 0.0
    assert rep.stats["/b"].bias == 1.0  # 3 returns at 0.5° = 6 beams, 2 = 4 < 5
    assert rep.params["min_hits_per_scanner"] == {"/a": 5, "/b": 3}
    with pytest.raises(InputError, match="/b"):
        evaluate_counts(counts, gt, resolutions={"/a": math.radians(0.25)})


def _lab(res_deg: float, seed: int, duration: float) -> Simulation:
    scene = make_scene("lab")
    n = round(110.0 / res_deg) + 1
    sensors = tuple(dataclasses.replace(s, n_beams=n, fov_deg=(n - 1) * res_deg)
                    for s in scene.scanners)
    return run_scene(dataclasses.replace(scene, scanners=sensors), duration, seed)


@pytest.mark.parametrize(("res_deg", "ceiling", "fused_ceiling"),
                         [(0.5, 0.55, 0.60), (1.0, 0.80, 0.80)])
def test_lab_count_at_coarser_resolution(res_deg: float, ceiling: float,
                                         fused_ceiling: float) -> None:
    sim = _lab(res_deg, 5, 30.0)
    assert all(sc.resolution == pytest.approx(math.radians(res_deg)) for sc in sim.scanners)
    res = compare_on_simulation(sim, fuzzy=FuzzyParams(), fusion=FusionParams(),
                                d_max=(0.25,))
    fuzzy = res["table"]["fuzzy"]
    thr = res["table"]["threshold d_max=0.25"]
    for name in ("/scan_0", "/scan_1"):
        assert fuzzy[name]["mean_abs"] < ceiling, (name, fuzzy[name])
        # neither scanner over-counts (the fixed-5-returns truth made it +1 per scan at 1°)
        assert -0.7 < fuzzy[name]["bias"] < 0.2, (name, fuzzy[name])
        assert fuzzy[name]["var"] < thr[name]["var"]  # [R]: fuzzy has the lower variance
    assert fuzzy["fused"]["mean_abs"] < fused_ceiling, fuzzy["fused"]
    assert fuzzy["fused"]["var"] < thr["fused"]["var"]
