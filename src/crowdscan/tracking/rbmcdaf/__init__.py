"""Rao-Blackwellised Monte Carlo data association for groups of any size ([C] §6.3).

For targets that interact (a component of the correlation graph,
:mod:`crowdscan.tracking.graph`) a set of particles is kept; each particle
holds a Kalman mean and covariance per target (SPEC.md §5.4).  Per step with
measurements, for each group ([C] eq. 19–24, :func:`group_step`):

1. predict every particle's Gaussians analytically;
2. relabel each particle's targets to the tracker's prediction;
3. sample one valid association per particle, target by target in the
   particle's own random order, each target choosing among its gated
   measurements not yet taken, or none, with probability ∝ the
   Rao-Blackwellised predictive likelihood (Gaussian × coherency × clutter);
4. weight each particle by the normaliser of its sequential proposal;
5. Kalman-update each particle's targets with their sampled measurements;
6. resample (systematic "roulette wheel") when the effective sample size
   drops below ``resample_threshold · P``.

The association reported to the tracker is the joint hypothesis of most
posterior mass, summed exactly over the particles; it overrules the
independent assignment of the group only when it holds ``override_mass`` of
the mass.  The tracker's Gaussian of a person is the Kalman update of its
prediction with the reported association, not the mixture's moments: two
people walking side by side are exchangeable, the posterior honestly spreads
over both labellings, and its mean sits between the two (coalescence).

Bounded cost: components are capped at ``GraphParams.max_group`` targets,
and a group of ``T`` targets gets ``min(n_particles, max(min_particles,
max_work // T))`` particles, so a group step costs ``O(max_work · M)``
whatever the group size.

Modules, bottom up: :mod:`.params`; :mod:`.particles` (the set, its distinct
particles, prediction, relabelling, resampling); :mod:`.sampler` (the
sequential sampling); :mod:`.update` (the Kalman updates); :mod:`.coherency`
(per-particle coherency); :mod:`.report` (the exact report); :mod:`.group`
(one group's step); :mod:`.observe` (body-centre updates of the particles);
:mod:`.joint` (every group of a frame, across frames); :mod:`.strategy` (the
tracker's :class:`RBMCDAF`).
"""

from crowdscan.tracking.rbmcdaf.coherency import LogCoherency
from crowdscan.tracking.rbmcdaf.group import GroupProblem, GroupStep, group_step
from crowdscan.tracking.rbmcdaf.joint import (
    JointAssociation,
    JointResult,
    PairEvidence,
    ParticleCoherency,
)
from crowdscan.tracking.rbmcdaf.params import RBMCDAFParams
from crowdscan.tracking.rbmcdaf.particles import (
    ParticleSet,
    effective_sample_size,
    init_particles,
    predict_particles,
    systematic_resample,
)
from crowdscan.tracking.rbmcdaf.sampler import SampledAssociation, sample_associations
from crowdscan.tracking.rbmcdaf.strategy import RBMCDAF
from crowdscan.tracking.rbmcdaf.update import update_particles

__all__ = [
    "RBMCDAF",
    "GroupProblem",
    "GroupStep",
    "JointAssociation",
    "JointResult",
    "LogCoherency",
    "PairEvidence",
    "ParticleCoherency",
    "ParticleSet",
    "RBMCDAFParams",
    "SampledAssociation",
    "effective_sample_size",
    "group_step",
    "init_particles",
    "predict_particles",
    "sample_associations",
    "systematic_resample",
    "update_particles",
]
