"""Foreground precision and recall against the simulator's per-return truth (short runs).

The full-length numbers are in docs/results.md; these floors guard them on 30 s runs.
"""

from __future__ import annotations

import pytest

from crowdscan.background import make_background
from crowdscan.evaluation.foreground import foreground_quality
from crowdscan.simulation import Simulation, simulate


def evaluate(sim: Simulation, method: str, after: float = 15.0) -> dict[str, float]:
    """Precision/recall of a fresh ``method`` model on returns after ``after`` seconds."""
    return foreground_quality(sim, make_background(method, sim.scanners),  # type: ignore[arg-type]
                              after=after)


@pytest.fixture(scope="module")
def lab() -> Simulation:
    return simulate("lab", duration=30.0, seed=1)


@pytest.fixture(scope="module")
def hall() -> Simulation:
    return simulate("hall", duration=30.0, seed=1)


@pytest.mark.parametrize("method", ["reference", "occupancy"])
def test_lab_precision_recall(lab: Simulation, method: str) -> None:
    m = evaluate(lab, method)
    assert m["person_returns"] > 10_000
    assert m["precision"] >= 0.99 and m["recall"] >= 0.99, m


def test_hall_reference(hall: Simulation) -> None:
    m = evaluate(hall, "reference")
    # people of the replayed crowd stand still for the whole run: background for ever
    assert m["precision"] >= 0.995 and m["recall_moving"] >= 0.95, m


def test_hall_occupancy(hall: Simulation) -> None:
    m = evaluate(hall, "occupancy")
    assert m["precision"] >= 0.99 and m["recall_moving"] >= 0.99, m
