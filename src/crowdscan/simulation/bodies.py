"""People at body (waist) height: one torso ellipse each, oriented by heading.

Anthropometry: adult shoulder (bideltoid) breadth ≈ 0.40–0.50 m and chest
depth ≈ 0.22–0.28 m (e.g. NASA-STD-3000 / Pheasant, *Bodyspace*), giving the
default semi-axes 0.22 × 0.13 m; each person draws their own.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdscan.simulation.scene import PeopleParams
from crowdscan.types import FloatArray


@dataclass(frozen=True, eq=False)
class Torsos:
    """Per-person torso shape.

    Parameters
    ----------
    axes : (N, 2) ndarray
        Semi-axes ``(across the shoulders, front-back)``, metres.
    """

    axes: FloatArray

    def angles(self, heading: FloatArray) -> FloatArray:
        """Orientation of the ellipses' first axis: across the shoulders, ⟂ heading."""
        out: FloatArray = heading + np.pi / 2
        return out


def torsos(n: int, people: PeopleParams, rng: np.random.Generator) -> Torsos:
    """Draw ``n`` torso shapes (Gaussian around the means, clipped to ±3σ)."""
    sd = people.torso_sd
    a = np.clip(rng.normal(people.torso_a, sd, n), people.torso_a - 3 * sd, people.torso_a + 3 * sd)
    b = np.clip(rng.normal(people.torso_b, sd, n), people.torso_b - 3 * sd, people.torso_b + 3 * sd)
    return Torsos(np.column_stack((a, np.minimum(a, b))))


def leg_radii(n: int, people: PeopleParams, rng: np.random.Generator) -> FloatArray:
    """(N,) per-person leg cross-section radius, uniform in the configured range."""
    out: FloatArray = rng.uniform(people.leg_radius_min, people.leg_radius_max, n)
    return out


def arms(pos: FloatArray, vel: FloatArray, heading: FloatArray, phase: FloatArray,
         body: Torsos, people: PeopleParams) -> tuple[FloatArray, FloatArray]:
    """Centres of the two forearm/hand cross-sections at waist height.

    Parameters
    ----------
    pos, vel : (T, N, 2) ndarray
    heading : (T, N) ndarray
    phase : (T, N) ndarray
        Gait phase in steps (:class:`crowdscan.simulation.gait.Feet`).
    body : Torsos
    people : PeopleParams

    Returns
    -------
    left, right : (T, N, 2) ndarray

    Notes
    -----
    Each arm hangs just outside the shoulder ellipse and swings fore-aft in
    opposition to the leg on its side (left arm forward with the right leg),
    with an amplitude growing with speed, ``min(arm_swing · v, 0.3)`` m;
    standing arms hang still.  The left foot is the stance foot on even
    steps, so the right leg is at its rearmost at even integer phases and the
    left arm then too: ``left = −A cos(πφ)``, ``right = +A cos(πφ)``.
    """
    speed = np.hypot(vel[..., 0], vel[..., 1])
    amp = np.minimum(people.arm_swing * speed, 0.3) * np.cos(np.pi * phase)
    e = np.stack((np.cos(heading), np.sin(heading)), axis=-1)
    n = np.stack((-e[..., 1], e[..., 0]), axis=-1)
    side = (body.axes[:, 0] + people.arm_radius + 0.01)[None, :, None]
    left: FloatArray = pos + side * n - amp[..., None] * e
    right: FloatArray = pos - side * n + amp[..., None] * e
    return left, right
