"""The tracker's RBMC-DAF association strategy: joint for groups, independent for the rest."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from crowdscan.tracking.association import (
    AssociationProblem,
    AssociationResult,
    GatedPairs,
    assign_max_ratio,
    gate,
    result_from_assignment,
)
from crowdscan.tracking.graph import GraphParams
from crowdscan.tracking.likelihood import log_coherency
from crowdscan.tracking.rbmcdaf.joint import JointAssociation, PairEvidence, ParticleCoherency
from crowdscan.tracking.rbmcdaf.params import RBMCDAFParams
from crowdscan.types import NS_PER_S, FloatArray, IntArray


class RBMCDAF:
    """The tracker's association strategy: RBMC-DAF for groups, independent MAP for the rest.

    Implements :class:`crowdscan.tracking.association.AssociationStrategy`.
    Each step: gate and score all pairs exactly as the independent strategy
    does (Mahalanobis and Euclidean gates, ``Z_position``, ``Z_coherency``,
    existence, ``P_D``, clutter); build the correlation graph on the predicted
    targets (:mod:`crowdscan.tracking.graph`); run :class:`JointAssociation`
    on every component of ≥ 2; the remaining targets keep their part of the
    independent MAP assignment of all targets ([C] §6.2) — the measurements it
    gives them are withheld from the groups, so the two never conflict.

    Parameters
    ----------
    params : RBMCDAFParams
    graph : GraphParams
    rng : numpy.random.Generator
        The only source of randomness (seeded runs are reproducible).

    Notes
    -----
    ``params.gate_chi2`` is replaced by the problem's ``gate_d2`` so both
    paths gate alike; everything in the independent path's log odds besides
    ``Z_position``, ``P_D`` and ``λ`` (``Z_coherency``, the measurement's
    existence, the scorer's normalisation of coherency) enters the sampling
    as ``log_extra``, so that fresh particles weigh each pair exactly as the
    independent path does.  The strategy keeps a clock advanced by the
    largest ``problem.dt`` of each call (every track is stepped each frame),
    which dates the groups' lazily predicted particles.
    """

    def __init__(self, params: RBMCDAFParams | None = None, graph: GraphParams | None = None,
                 rng: np.random.Generator | None = None) -> None:
        self.params = params if params is not None else RBMCDAFParams()
        self.graph = graph if graph is not None else GraphParams()
        self.joint = JointAssociation(self.params, self.graph,
                                      rng if rng is not None else np.random.default_rng(0))
        self._clock_ns = 0

    def reset(self) -> None:
        """Forget every group's particles (the rng stream continues)."""
        self.joint.reset()
        self._clock_ns = 0

    def observe(self, ids: IntArray, z: FloatArray, R: FloatArray, *, lead: float, q: float,
                mean: FloatArray, cov: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The tracks' and the groups' particles' body-centre updates (see
        :meth:`JointAssociation.observe`)."""
        return self.joint.observe(ids, z, R, lead=lead, q=q, stamp_ns=self._clock_ns,
                                  mean=mean, cov=cov)

    def associate(self, problem: AssociationProblem) -> AssociationResult:
        """Joint association for groups, independent MAP for singletons."""
        n = problem.n_targets
        if n:
            dt = float(problem.dt.max())
            if math.isfinite(dt) and dt > 0.0:
                self._clock_ns += round(dt * NS_PER_S)
        pairs = gate(problem)
        if self.params.gate_chi2 != problem.gate_d2:
            self.joint.params = dataclasses.replace(self.params,
                                                    gate_chi2=float(problem.gate_d2))
        claims = assign_max_ratio(pairs, n, problem.n_measurements)
        R = problem.R_meas[None, :, :, :] + problem.R_target[:, None, :, :]
        jr = self.joint.step(problem.ids, problem.mean, problem.cov, self._clock_ns,
                             problem.z, R, q=problem.q, evidence=self._evidence(problem, pairs,
                                                                                 claims),
                             prior_mean=problem.prior_mean, defer_update=True)
        # singletons keep their part of the independent MAP assignment: groups
        # were not offered the measurements it gives them
        assigned = np.where(jr.joint, jr.assoc, claims)
        # one Kalman update for every assigned target, the groups' included (the
        # step deferred its own: the same rows and numbers, one call fewer)
        res = result_from_assignment(problem, pairs, assigned)
        self.joint.settle(res.mean)
        return res

    def _evidence(self, problem: AssociationProblem, pairs: GatedPairs, claims: IntArray
                  ) -> PairEvidence:
        """What the independent path's scores tell the groups (:class:`PairEvidence`)."""
        rows, cols = pairs.rows, pairs.cols
        n, m = problem.n_targets, problem.n_measurements
        gated = np.zeros((n, m), dtype=bool)
        gated[rows, cols] = True
        # Everything in the independent path's log odds except the Gaussian and
        # the P_D / clutter terms the sampler adds itself (coherency, existence,
        # any normalisation the scorer applies): with fresh particles the joint
        # path then weighs each pair exactly as the independent one does.
        # np.clip as its two ufuncs: the same values, a third of the overhead
        pd = np.minimum(np.maximum(problem.p_detect, 1e-9), 1.0 - 1e-9)
        clutter = max(problem.clutter, 1e-300)
        extra = np.full((n, m), -np.inf)
        pr = pd[rows]
        extra[rows, cols] = (pairs.log_ratio - pairs.log_position - np.log(pr)
                             + np.log1p(-pr) + np.log(clutter))
        log_gauss = np.zeros((n, m))
        log_gauss[rows, cols] = pairs.log_position
        coherency = None
        if problem.coherency is not None and self.params.particle_coherency:
            term = np.zeros((n, m))
            term[rows, cols] = pairs.log_coherency
            fn, floor = problem.coherency, problem.coherency_floor

            def log_coh(start: FloatArray, end: FloatArray) -> FloatArray:
                return log_coherency(fn, start, end, floor)

            coherency = ParticleCoherency(problem.anchor, term, log_coh)
        return PairEvidence(pd, clutter, extra, gated, log_gauss, claims, coherency)
