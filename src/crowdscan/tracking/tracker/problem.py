"""Steps 2–3: the association problem of one frame's new measurements.

The strategy (default
:class:`~crowdscan.tracking.association.IndependentMAP`, [C] §6.2; RBMC-DAF
plugs in the same way) gets the predicted tracks and the new measurements
and gates and scores the pairs by
``P_D · e · Z_position · Z_coherency / (λ (1 − P_D) Z_clutter)``
([C] eq. 14–16); this module sets the gates and the clutter terms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdscan.tracking.association import AssociationProblem
from crowdscan.tracking.likelihood import Coherency, clutter_density
from crowdscan.tracking.tracker.checks import fraction, non_negative, positive
from crowdscan.tracking.tracker.detection import NewMeasurements
from crowdscan.tracking.tracker.store import TrackStore
from crowdscan.types import FloatArray


@dataclass(frozen=True)
class AssociationParams:
    """Gates, clutter and the coherency cue (``[tracker.association]``).

    Parameters
    ----------
    gate_d2 : float
        Mahalanobis² gate (default 11.8, the 99.7 % point of χ²₂ — "3 σ").
    gate_distance : float
        Euclidean gate cap, metres (default 1.2: more than a long stride
        plus foot offsets at 2 steps per second).
    clutter : float
        Clutter intensity λ in m⁻²; 0 = ``expected_clutter / area`` with the
        area given to the tracker (default 0).
    expected_clutter : float
        False new measurements per frame over the covered area (default 2.0).
    coherency_floor : float
        Smallest ``Z_coherency`` used (default 1e-3).
    clutter_coherency : float
        ``Z_coherency`` expected of a line to a clutter measurement (or to
        another person's foot); the cue enters as ``Z_coherency /
        clutter_coherency`` (default 0.01: a line over mostly empty floor;
        at 10 Hz the image holds the swing foot only at samples ~0.3 m
        apart, and a true line between one person's feet scores ≈ 0.02–0.1).
    """

    gate_d2: float = 11.8
    gate_distance: float = 1.2
    clutter: float = 0.0
    expected_clutter: float = 2.0
    coherency_floor: float = 1e-3
    clutter_coherency: float = 0.01

    def __post_init__(self) -> None:
        positive(self, "gate_d2", "gate_distance", "expected_clutter")
        non_negative(self, "clutter")
        fraction(self, "clutter_coherency", "(0, 1]")
        fraction(self, "coherency_floor", "(0, 1]")


class ProblemBuilder:
    """Builds each frame's :class:`~crowdscan.tracking.association.AssociationProblem`.

    Parameters
    ----------
    params : AssociationParams
    q : float
        The motion model's process noise (a stateful strategy predicts its own beliefs).
    area : float
        Covered floor area (m²) for the clutter intensity when
        ``params.clutter`` is 0.

    Attributes
    ----------
    clutter : float
        Clutter intensity λ, m⁻².
    """

    def __init__(self, params: AssociationParams, q: float, area: float) -> None:
        self.params = params
        self.q = q
        self.clutter = (params.clutter if params.clutter > 0
                        else clutter_density(area, params.expected_clutter))

    def build(self, tracks: TrackStore, prior_mean: FloatArray, prior_cov: FloatArray,
              dt: float, new: NewMeasurements, R_target: FloatArray, p_detect: FloatArray,
              coherency: Coherency | None) -> AssociationProblem:
        """The problem of the predicted ``tracks`` (posteriors ``prior_*`` ``dt`` ago) and ``new``.

        ``R_target (N, 2, 2)`` and ``p_detect (N,)`` come from the detection
        model; ``coherency`` is the frame's cue (``None``: none).
        """
        p = self.params
        dts = np.empty(len(tracks))
        dts.fill(dt)
        return AssociationProblem(
            ids=tracks.ids, prior_mean=prior_mean, prior_cov=prior_cov,
            dt=dts, q=self.q, mean=tracks.mean, cov=tracks.cov, anchor=tracks.anchor,
            z=new.z, R_meas=new.R, R_target=R_target, existence=new.existence,
            coherency=coherency, p_detect=p_detect, clutter=self.clutter,
            gate_d2=p.gate_d2, gate_dist=p.gate_distance,
            coherency_floor=p.coherency_floor, clutter_coherency=p.clutter_coherency)
