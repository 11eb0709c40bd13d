"""The parameters of RBMC-DAF ([C] §6.3), the ``[tracking.rbmcdaf]`` table."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from crowdscan.params import check

_ORDER = "every particle draws its own random order of its targets each step"
_ESTIMATE = ("a person's reported Gaussian is the Kalman update of the tracker's prediction "
             "with the reported association")


@dataclass(frozen=True)
class RBMCDAFParams:
    """Parameters of RBMC-DAF ([C] §6.3).

    Attributes
    ----------
    n_particles : int
        Particles per group (default 100, as [C]).
    min_particles : int
        Fewest particles a large group is cut down to by ``max_work``
        (default 16).
    max_work : int
        Cap on particles × targets per group (default 1600: 100 particles up
        to 16 targets' worth); bounds the cost of big groups.
    gate_chi2 : float
        Gate on the squared Mahalanobis distance (χ², 2 dof; default 11.8,
        ≈ 3 σ, 99.7 %).  The tracker's strategy uses its problem's gate.
    p_detect : float
        Probability that a target yields a measurement in a step, when the
        caller does not give one per target (default 0.9); in ``(0, 1)``.
    resample_threshold : float
        Resample when ESS < ``resample_threshold · P`` (default 0.5).
    skip_unambiguous : bool
        A group without particles whose gated pairs are one-to-one (no
        measurement in two members' gates, no member with two) is no joint
        problem: each member takes its measurement if the posterior odds say
        so, as the independent filter would, and the particles are built at
        the first real ambiguity (default True: saves most of the cost in a
        crowd, and the sampling noise of trivial steps).
    particle_coherency : bool
        Each particle draws the coherency line of a target from the last foot
        *that particle* gave the target, not the tracker's (default True):
        two hypotheses about who stepped where differ most in it.
    relabel : bool
        Before sampling, relabel each particle's targets to best match the
        tracker's prediction (groups of 2–4), so that the particles cannot
        drift into a 50/50 mix of two people's labellings (default True:
        fewer label flips of people walking side by side).
    override_mass : float
        The particles' joint hypothesis overrules the independent assignment
        of the group only when it holds at least this much posterior mass;
        below it the group takes the independent decision (default 0.7;
        0 = always the particles').  One step's near coin toss is the
        independent MAP's to make (its choice reinforces itself and keeps two
        parallel walkers apart); evidence gathered over steps (a crossing's
        velocities, per-particle coherency) is the particles'.  0.7 trades
        swapped crossings against flipped parallel walkers evenly.
    """

    REMOVED: ClassVar[dict[str, str]] = {
        "randomise_order": _ORDER,
        "order": _ORDER,
        "report": ("the report is the joint hypothesis of most posterior mass, "
                   "summed exactly over the particles"),
        "estimate": _ESTIMATE,
        "align_estimate": _ESTIMATE,
        "align_reference": _ESTIMATE,
        "inherit": "a group whose membership changes is rebuilt from its members' Gaussians",
        "prune": "the particles keep their weights whatever is reported",
    }
    """Keys of earlier versions, and why they went (:func:`crowdscan.params.params_from_dict`)."""

    n_particles: int = 100
    min_particles: int = 16
    max_work: int = 1600
    gate_chi2: float = 11.8
    p_detect: float = 0.9
    resample_threshold: float = 0.5
    skip_unambiguous: bool = True
    particle_coherency: bool = True
    relabel: bool = True
    override_mass: float = 0.7

    def __post_init__(self) -> None:
        check(self.n_particles >= 1, f"n_particles = {self.n_particles} must be >= 1")
        check(self.min_particles >= 1, f"min_particles = {self.min_particles} must be >= 1")
        check(self.max_work >= 1, f"max_work = {self.max_work} must be >= 1")
        check(self.gate_chi2 > 0.0, f"gate_chi2 = {self.gate_chi2} must be > 0")
        check(0.0 < self.p_detect < 1.0, f"p_detect = {self.p_detect} must be in (0, 1)")
        check(0.0 <= self.override_mass <= 1.0,
              f"override_mass = {self.override_mass} must be in [0, 1]")
        check(0.0 <= self.resample_threshold <= 1.0,
              f"resample_threshold = {self.resample_threshold} must be in [0, 1]")

    def particles_for(self, n_targets: int) -> int:
        """Particles for a group of ``n_targets``: ``n_particles`` capped by ``max_work``."""
        cap = max(self.min_particles, self.max_work // max(n_targets, 1))
        return max(1, min(self.n_particles, cap))
