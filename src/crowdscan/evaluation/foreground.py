"""Static/dynamic separation judged against a simulation's per-return truth (SPEC.md §2)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from crowdscan.types import Scan

if TYPE_CHECKING:
    from crowdscan.background import BackgroundModel
    from crowdscan.simulation import Simulation


def foreground_quality(sim: Simulation, model: BackgroundModel, *, after: float = 15.0,
                       moving_speed: float = 0.2,
                       learn: Sequence[Scan] | None = None) -> dict[str, float]:
    """Precision and recall of ``model``'s foreground on the returns of ``sim``.

    Parameters
    ----------
    sim : Simulation
        Its ``hit_id`` says which person (≥ 0) or the static scene (−1) each
        return hit.
    model : BackgroundModel
        A fresh model for ``sim.scanners``; every scan is passed through it in
        order, and those before ``after`` seconds (or before it is ready) are
        not judged.
    after : float
        Seconds from the first scan before returns are judged.
    moving_speed : float
        ``recall_moving`` counts only returns on people whose centre moves at
        least this fast at that time (people standing longer than the static
        time are background by definition of both methods).
    learn : sequence of Scan, optional
        Scans of the empty scene to learn a reference background from first
        (what ``--learn background.mcap`` does).

    Returns
    -------
    dict
        ``precision``, ``recall``, ``recall_moving``, ``person_returns``
        (returns on people that were judged) and ``false_positives``.
    """
    if learn is not None:
        model.learn(learn)  # type: ignore[attr-defined]
    gt = sim.gt
    times = np.unique(gt.time)
    speed = np.hypot(gt.vx, gt.vy)
    top = int(gt.person_id.max()) + 1 if gt.person_id.size else 1
    t0 = sim.scans[0].stamp_ns if sim.scans else 0
    c = dict.fromkeys(("tp", "fp", "fn", "tp_mv", "fn_mv"), 0)
    for scan, hit in zip(sim.scans, sim.hit_id, strict=True):
        fg = model.foreground(scan)
        if not model.ready(scan.scanner.name) or (scan.stamp_ns - t0) / 1e9 < after:
            continue
        fast = np.zeros(top + 1, bool)
        if times.size:
            rows = gt.time == times[min(int(np.searchsorted(times, scan.time)), times.size - 1)]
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
            "person_returns": c["tp"] + c["fn"], "false_positives": c["fp"]}
