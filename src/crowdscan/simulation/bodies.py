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
