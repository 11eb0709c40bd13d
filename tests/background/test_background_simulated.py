"""Foreground precision and recall against the simulator's per-return truth (short runs).

The full-length numbers are in docs/results.md; these floors guard them on 30 s runs.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from crowdscan.background import make_background
from crowdscan.simulation import Simulation, simulate


def evaluate(sim: Simulation, method: str, after: float = 15.0,
             moving_speed: float = 0.2) -> dict[str, float]:
    """Precision/recall of ``method`` on returns after ``after`` seconds.

    ``recall_moving`` counts only the returns of people whose centre moves at
    ``moving_speed`` or faster at that time (people standing for longer than
    the static time are background by definition of both methods).
    """
    model = make_background(method, sim.scanners)  # type: ignore[arg-type]
    gt = sim.gt
    times = np.unique(gt.time)
    speed = np.hypot(gt.vx, gt.vy)
    top = int(gt.person_id.max()) + 1 if gt.person_id.size else 1
    t0 = sim.scans[0].stamp_ns
    c: dict[str, Any] = dict.fromkeys(("tp", "fp", "fn", "tp_mv", "fn_mv"), 0)
    for scan, hit in zip(sim.scans, sim.hit_id, strict=True):
        fg = model.foreground(scan)
        if not model.ready(scan.scanner.name) or (scan.stamp_ns - t0) / 1e9 < after:
            continue
        k = min(int(np.searchsorted(times, scan.time)), times.size - 1)
        rows = gt.time == times[k]
        fast = np.zeros(top + 1, bool)
        fast[gt.person_id[rows]] = speed[rows] >= moving_speed
        person = hit >= 0
        moving = person & fast[np.where(person, hit, top)]
        valid = np.isfinite(scan.ranges)
        c["tp"] += int((fg & person).sum())
        c["fp"] += int((fg & (hit == -1)).sum())
        c["fn"] += int((~fg & person & valid).sum())
        c["tp_mv"] += int((fg & moving).sum())
        c["fn_mv"] += int((~fg & moving & valid).sum())
    return {"precision": c["tp"] / max(c["tp"] + c["fp"], 1),
            "recall": c["tp"] / max(c["tp"] + c["fn"], 1),
            "recall_moving": c["tp_mv"] / max(c["tp_mv"] + c["fn_mv"], 1),
            "returns": c["tp"] + c["fn"]}


@pytest.fixture(scope="module")
def lab() -> Simulation:
    return simulate("lab", duration=30.0, seed=1)


@pytest.fixture(scope="module")
def hall() -> Simulation:
    return simulate("hall", duration=30.0, seed=1)


@pytest.mark.parametrize("method", ["reference", "occupancy"])
def test_lab_precision_recall(lab: Simulation, method: str) -> None:
    m = evaluate(lab, method)
    assert m["returns"] > 10_000
    assert m["precision"] >= 0.99 and m["recall"] >= 0.99, m


def test_hall_reference(hall: Simulation) -> None:
    m = evaluate(hall, "reference")
    # people of the replayed crowd stand still for the whole run: background for ever
    assert m["precision"] >= 0.995 and m["recall_moving"] >= 0.95, m


def test_hall_occupancy(hall: Simulation) -> None:
    m = evaluate(hall, "occupancy")
    assert m["precision"] >= 0.99 and m["recall_moving"] >= 0.99, m
