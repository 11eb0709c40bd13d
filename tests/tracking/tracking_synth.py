"""Synthetic stance-foot detections of walking/standing people (test helper, not a test).

Each person walks in a straight line at constant velocity (or stands).  Foot
``k`` lands every ``period`` seconds, alternately left/right of the heading by
``width/2``, at the place the body centre passes ``lead`` seconds after the
detector reports it as *new* (``delay`` seconds after landing); it persists
until it lifts off (``stance`` seconds after landing) plus ``linger``.  A standing person's two
feet are new in the first frame and persist for ever.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdscan.types import NS_PER_S, Detections


@dataclass
class Person:
    p0: tuple[float, float]
    v: tuple[float, float]
    t0: float = 0.0
    t1: float = 1e9
    phase: float = 0.0


def centre(person: Person, t: np.ndarray) -> np.ndarray:
    return np.asarray(person.p0) + np.outer(t - person.t0, person.v)


def feet(person: Person, t_end: float, period: float = 0.5, width: float = 0.2,
         stance: float = 0.6, delay: float = 0.1, linger: float = 0.3, lead: float = 0.1):
    """Rows (x, y, t_new, t_gone) of every foot of the person."""
    v = np.asarray(person.v, float)
    speed = float(np.hypot(*v))
    t1 = min(person.t1, t_end)
    if speed < 1e-9:
        c = np.asarray(person.p0, float)
        off = np.array([0.0, width / 2])
        return np.array([[*(c + off), person.t0, t1], [*(c - off), person.t0, t1]])
    h = v / speed
    n = np.array([-h[1], h[0]])
    tk = np.arange(person.t0 + person.phase, t1, period)
    side = np.where(np.arange(tk.size) % 2 == 0, 1.0, -1.0)
    pos = centre(person, tk + delay + lead) + side[:, None] * n * width / 2
    return np.column_stack([pos, tk + delay, np.minimum(tk + stance + linger, t1)])


def detections(people: list[Person], duration: float, rate: float = 30.0, sigma: float = 0.03,
               clutter_rate: float = 0.0,
               area: tuple[float, float, float, float] = (-10, 10, -10, 10),
               seed: int = 0):
    """Yield (Detections, {person index: centre}) per frame."""
    rng = np.random.default_rng(seed)
    allfeet = [feet(p, duration) for p in people]
    table = np.concatenate(allfeet) if allfeet else np.zeros((0, 4))
    noise = rng.normal(0.0, sigma, size=(table.shape[0], 2))
    times = np.arange(0.0, duration, 1.0 / rate)
    for k, t in enumerate(times):
        on = (table[:, 2] <= t + 1e-9) & (t < table[:, 3])
        new = on & (table[:, 2] > t - 1.0 / rate + 1e-9)
        if k == 0:
            new = on.copy()
        xy = table[on, :2] + noise[on]
        is_new = new[on]
        nc = rng.poisson(clutter_rate)
        if nc:
            cx = rng.uniform(area[0], area[1], nc)
            cy = rng.uniform(area[2], area[3], nc)
            xy = np.concatenate([xy, np.column_stack([cx, cy])])
            is_new = np.concatenate([is_new, np.ones(nc, bool)])
        det = Detections.build(round(t * NS_PER_S), xy, 0.05, new=is_new)
        truth = {i: centre(p, np.array([t]))[0] for i, p in enumerate(people)
                 if p.t0 <= t < p.t1}
        yield det, truth


def leg_points(people: list[Person], t: float, per_leg: int = 6, radius: float = 0.06,
               width: float = 0.2, stride: float = 0.35, period: float = 0.5,
               seed: int = 0) -> np.ndarray:
    """(N, 2) foreground points of every present person's two legs at time ``t``.

    The legs sit ``width/2`` either side of the heading and swing ``±stride``
    along it with the step ``period`` (opposite phases); each leg is a disc
    of ``radius`` sampled at ``per_leg`` points.
    """
    rng = np.random.default_rng(seed + round(t * 1000))
    out = []
    for p in people:
        if not p.t0 <= t < p.t1:
            continue
        c = centre(p, np.array([t]))[0]
        v = np.asarray(p.v, float)
        speed = float(np.hypot(*v))
        h = v / speed if speed > 1e-9 else np.array([1.0, 0.0])
        n = np.array([-h[1], h[0]])
        swing = stride * np.sin(np.pi * t / period) if speed > 1e-9 else 0.0
        for side in (1.0, -1.0):
            leg = c + side * n * width / 2 + side * h * swing
            ang = rng.uniform(0, 2 * np.pi, per_leg)
            out.append(leg + radius * np.column_stack([np.cos(ang), np.sin(ang)]))
    return np.concatenate(out) if out else np.zeros((0, 2))
