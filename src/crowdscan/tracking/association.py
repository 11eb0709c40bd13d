"""Gating and data association: the problem, a pluggable strategy, independent MAP.

The tracker builds one :class:`AssociationProblem` per step (predicted
targets, this step's measurements, their noises, the coherency cue, the
clutter and detection terms) and hands it to an :class:`AssociationStrategy`.
A strategy returns an :class:`AssociationResult`: which measurement each
target took (or none) and the targets' posterior means/covariances.  The
tracker only manages tracks from that result, so a joint strategy
(RBMC-DAF, SPEC.md §5.4) plugs in without touching track management.

:class:`IndependentMAP` is [C] §6.2: each target's association is its maximum
posterior among the gated measurements or "none"; conflicts (two targets
wanting one measurement) are resolved jointly by solving the assignment on
the log posterior ratios (``scipy.optimize.linear_sum_assignment``), which is
the MAP of the independent posteriors under the constraint that a measurement
has at most one origin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from crowdscan.tracking import kalman
from crowdscan.tracking.likelihood import Coherency, log_coherency
from crowdscan.types import FloatArray, IntArray


@dataclass(frozen=True, eq=False)
class AssociationProblem:
    """One step's association problem (all arrays read as inputs, never modified).

    Parameters
    ----------
    ids : (N,) ndarray of int64
        Track ids (stateful strategies key their state on them).
    prior_mean, prior_cov : (N, 4), (N, 4, 4) ndarray
        Targets' posteriors at their previous step.
    dt : (N,) ndarray
        Time since each target's previous step, seconds.
    q : float
        Process noise spectral density used for the prediction.
    mean, cov : (N, 4), (N, 4, 4) ndarray
        Predicted targets.
    anchor : (N, 2) ndarray
        Each target's last foot/measurement: start of the coherency line.
    z : (M, 2) ndarray
        Measurements usable for updates.
    R_meas : (M, 2, 2) ndarray
        Their detector covariances.
    R_target : (N, 2, 2) ndarray
        Per-target extra measurement covariance (foot offset aligned with the
        heading; zeros in bodies mode).  The pair's noise is
        ``R_meas[i] + R_target[j]``.
    existence : (M,) ndarray
        Probability that each measurement is real.
    coherency : callable or None
        ``coherency(start (K, 2), end (K, 2)) -> (K,)``; ``None`` = 1.
    p_detect : (N,) ndarray
        Probability that each target yields a measurement this step.
    clutter : float
        Clutter intensity λ (m⁻²).
    gate_d2 : float
        Mahalanobis² gate.
    gate_dist : float
        Euclidean gate (m) on top of it: a huge predicted covariance must not
        make a coasting track grab a measurement across the room.
    coherency_floor : float
        Smallest coherency value used (see :func:`log_coherency`).
    clutter_coherency : float
        ``Z_coherency`` expected of a line to a *clutter* measurement; the
        coherency enters the odds as ``Z_coherency / clutter_coherency`` (the
        likelihood ratio of the cue under "same person" against "clutter"),
        so that its absolute scale, which depends on the detector, cancels.
        Used only when ``coherency`` is given (default 1).
    """

    ids: IntArray
    prior_mean: FloatArray
    prior_cov: FloatArray
    dt: FloatArray
    q: float
    mean: FloatArray
    cov: FloatArray
    anchor: FloatArray
    z: FloatArray
    R_meas: FloatArray
    R_target: FloatArray
    existence: FloatArray
    coherency: Coherency | None
    p_detect: FloatArray
    clutter: float
    gate_d2: float
    gate_dist: float
    coherency_floor: float = 1e-3
    clutter_coherency: float = 1.0

    @property
    def n_targets(self) -> int:
        """``N``."""
        return int(self.mean.shape[0])

    @property
    def n_measurements(self) -> int:
        """``M``."""
        return int(self.z.shape[0])

    def pair_noise(self, rows: IntArray, cols: IntArray) -> FloatArray:
        """``R`` of target ``rows[k]`` with measurement ``cols[k]``: (K, 2, 2)."""
        # take along axis 0: fancy indexing of 3-D arrays costs more per call
        out: FloatArray = self.R_meas.take(cols, axis=0) + self.R_target.take(rows, axis=0)
        return out


@dataclass(frozen=True, eq=False)
class GatedPairs:
    """The target–measurement pairs inside the gate and their scores.

    Parameters
    ----------
    rows, cols : (K,) ndarray of int64
        Target and measurement index of each gated pair, sorted by target,
        then measurement (as :func:`gate` makes them; no pair twice).
    log_position : (K,) ndarray
        ``ln Z_position`` ([C] eq. 15).
    log_coherency : (K,) ndarray
        ``ln Z_coherency`` ([C] eq. 16).
    log_ratio : (K,) ndarray
        ``ln [P_D · e · Z_position · Z_coherency / (λ (1 − P_D) Z_clutter)]``
        (``Z_clutter`` = ``clutter_coherency``): the log
        posterior odds of "target j took measurement i" against "target j
        missed and measurement i is clutter" — positive means worth assigning.
    """

    rows: IntArray
    cols: IntArray
    log_position: FloatArray
    log_coherency: FloatArray
    log_ratio: FloatArray


def _no_pairs() -> GatedPairs:
    empty_i = np.zeros(0, np.int64)
    empty_f = np.zeros(0)
    return GatedPairs(empty_i, empty_i, empty_f, empty_f, empty_f)


def gate(problem: AssociationProblem) -> GatedPairs:
    """Gate all pairs and score those inside ([C] §6.2 and eq. 14–16).

    The Mahalanobis distances of all ``N × M`` pairs are one broadcast; the
    coherency callable is asked only about the gated pairs (it is the costly
    part: a line integral in the accumulated image).
    """
    n, m = problem.n_targets, problem.n_measurements
    if n == 0 or m == 0:
        return _no_pairs()
    diff = problem.z[None, :, :] - problem.mean[:, None, 0:2]
    near = np.einsum("nmi,nmi->nm", diff, diff) <= problem.gate_dist**2
    rows, cols = near.nonzero()
    if rows.size == 0:
        return _no_pairs()
    # the gate and the log-likelihood share ν, S⁻¹ and det S: one evaluation
    # (whole rows gathered with take: cheaper than mixed fancy indexing)
    d2, det = kalman.mahalanobis2_det(problem.mean.take(rows, axis=0),
                                      problem.cov.take(rows, axis=0),
                                      problem.z.take(cols, axis=0), problem.pair_noise(rows, cols))
    keep = d2 <= problem.gate_d2
    if np.count_nonzero(keep) < keep.size:
        rows, cols, d2, det = rows[keep], cols[keep], d2[keep], det[keep]
    lp = kalman.log_density(d2, det)
    if problem.coherency is None:
        # no cue (bodies mode, detections only): log_coherency's zeros without
        # gathering the lines' ends
        lc = np.zeros(rows.size)
    else:
        lc = log_coherency(problem.coherency, problem.anchor.take(rows, axis=0),
                           problem.z.take(cols, axis=0), problem.coherency_floor)
    # np.clip as its two ufuncs: the same values, a third of the overhead
    pd = np.minimum(np.maximum(problem.p_detect[rows], 1e-9), 1.0 - 1e-9)
    ex = np.minimum(np.maximum(problem.existence[cols], 1e-9), 1.0)
    lr = (np.log(pd) + np.log(ex) + lp + lc - math.log(max(problem.clutter, 1e-300))
          - np.log1p(-pd))
    if problem.coherency is not None:
        lr -= math.log(problem.clutter_coherency)
    return GatedPairs(rows.astype(np.int64, copy=False), cols.astype(np.int64, copy=False),
                      lp, lc, lr)


@dataclass(frozen=True, eq=False)
class AssociationResult:
    """What a strategy decided.

    Parameters
    ----------
    assigned : (N,) ndarray of int64
        Measurement index taken by each target, ``-1`` for none.  No index
        appears twice.
    mean, cov : (N, 4), (N, 4, 4) ndarray
        Posterior of each target (the prediction where nothing was assigned).
    log_ratio : (N,) ndarray
        Log posterior odds of the chosen pair (0 where none).
    log_coherency : (N,) ndarray
        ``ln Z_coherency`` of the chosen pair (0 where none).
    log_position : (N,) ndarray
        ``ln Z_position`` of the chosen pair (0 where none).
    """

    assigned: IntArray
    mean: FloatArray
    cov: FloatArray
    log_ratio: FloatArray
    log_coherency: FloatArray
    log_position: FloatArray = field(default_factory=lambda: np.zeros(0))


class AssociationStrategy(Protocol):
    """Anything that turns an :class:`AssociationProblem` into an :class:`AssociationResult`.

    A stateful strategy (RBMC-DAF particles) keys its state on
    ``problem.ids`` and drops ids no longer present; :meth:`reset` forgets all.
    """

    def associate(self, problem: AssociationProblem) -> AssociationResult:
        """Decide this step's associations and posteriors."""
        ...

    def reset(self) -> None:
        """Forget any internal state (the tracker was reset)."""
        ...

    def observe(self, ids: IntArray, z: FloatArray, R: FloatArray, *, lead: float, q: float,
                mean: FloatArray, cov: FloatArray) -> tuple[FloatArray, FloatArray]:
        """A further measurement of known origin after :meth:`associate`.

        ``z[k]`` (noise ``R[k]``) measures the body centre of track ``ids[k]``,
        which is the state moved back by ``lead`` seconds; ``mean[k], cov[k]``
        are that track's Gaussian now.  Returns the tracks' posteriors (the
        Kalman update of :func:`kalman.update_lagged`), as :meth:`associate`
        returns its own; a stateful strategy conditions its internal beliefs
        on the measurements too.
        """
        ...


def assign_max_ratio(pairs: GatedPairs, n: int, m: int) -> IntArray:
    """The assignment maximising the summed positive log ratios, one measurement per target.

    Parameters
    ----------
    pairs : GatedPairs
    n, m : int
        Number of targets and measurements.

    Returns
    -------
    (n,) ndarray of int64
        Measurement per target or ``-1``.

    Notes
    -----
    Equivalent to the assignment with one "missed / clutter" dummy column per
    target at cost 0: a pair with a non-positive log ratio is never better
    than the dummy, so only pairs with a positive ratio enter the (reduced)
    matrix given to ``linear_sum_assignment``.
    """
    out = np.empty(n, dtype=np.int64)
    out.fill(-1)
    good = pairs.log_ratio > 0.0
    if not np.count_nonzero(good):
        return out
    rows, cols, lr = pairs.rows[good], pairs.cols[good], pairs.log_ratio[good]
    if np.bincount(rows).max() == 1 and np.bincount(cols).max() == 1:
        # no target and no measurement in two positive pairs (most frames): the
        # assignment takes every pair, as linear_sum_assignment would (each row
        # and column of its matrix holds one negative cost, all strictly < 0)
        out[rows] = cols
        return out
    ur, ri = _unique_inverse(rows)
    uc, ci = _unique_inverse(cols)
    cost = np.zeros((ur.size, uc.size))
    # pairs outside the gate cost 0, the same as the dummy, and are dropped below
    cost[ri, ci] = -lr
    r, c = linear_sum_assignment(cost)
    chosen = cost[r, c] < 0.0
    out[ur[r[chosen]]] = uc[c[chosen]]
    return out


def sorted_classes(x: NDArray[Any]) -> tuple[IntArray, IntArray]:
    """The distinct values of ``x (N,)`` by one stable sort: ``(first, inverse)``.

    ``first (U,)``: the index of each distinct value's first occurrence, in
    ascending value order; ``inverse (N,)``: each element's distinct value,
    so ``x[first][inverse] == x``.  numpy ≥ 2.3 answers ``np.unique`` with a
    hash table and a sort of the result, which cost more than the sort and
    one comparison of neighbours.
    """
    order = x.argsort(kind="stable")
    s = x.take(order)
    new = np.empty(s.size, dtype=bool)
    new[:1] = True
    np.not_equal(s[1:], s[:-1], out=new[1:])
    first: IntArray = order[new]
    inverse: IntArray = np.empty(s.size, dtype=np.int64)
    inverse[order] = new.cumsum() - 1
    return first, inverse


def _unique_inverse(x: IntArray) -> tuple[IntArray, IntArray]:
    """``np.unique(x, return_inverse=True)`` of a few indices (:func:`sorted_classes`)."""
    first, inverse = sorted_classes(x)
    return x.take(first), inverse


class IndependentMAP:
    """Independent Kalman filters with MAP association ([C] §6.2), conflicts resolved jointly."""

    def associate(self, problem: AssociationProblem) -> AssociationResult:
        """Gate, score, assign (no measurement to two targets), Kalman-update the assigned."""
        n, m = problem.n_targets, problem.n_measurements
        pairs = gate(problem)
        assigned = assign_max_ratio(pairs, n, m)
        return result_from_assignment(problem, pairs, assigned)

    def reset(self) -> None:
        """Stateless: nothing to forget."""

    def observe(self, ids: IntArray, z: FloatArray, R: FloatArray, *, lead: float, q: float,
                mean: FloatArray, cov: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The tracks' Kalman update; stateless, so that is all there is."""
        return kalman.update_lagged(mean, cov, z, R, lead)


def result_from_assignment(problem: AssociationProblem, pairs: GatedPairs,
                           assigned: IntArray) -> AssociationResult:
    """Kalman-update the targets with their assigned measurements (vectorised)."""
    n = problem.n_targets
    mean = problem.mean.copy()
    cov = problem.cov.copy()
    lr = np.zeros(n)
    lc = np.zeros(n)
    lp = np.zeros(n)
    rows = (assigned >= 0).nonzero()[0]
    if rows.size:
        cols = assigned[rows]
        R = problem.pair_noise(rows, cols)
        mean[rows], cov[rows] = kalman.update(problem.mean.take(rows, axis=0),
                                              problem.cov.take(rows, axis=0),
                                              problem.z.take(cols, axis=0), R)
        # look up the chosen pairs' scores (the pairs are sorted by (row, col), so
        # their keys are increasing: no argsort)
        key = pairs.rows * max(problem.n_measurements, 1) + pairs.cols
        want = rows * max(problem.n_measurements, 1) + cols
        pos = key.searchsorted(want)
        lr[rows] = pairs.log_ratio[pos]
        lc[rows] = pairs.log_coherency[pos]
        lp[rows] = pairs.log_position[pos]
    return AssociationResult(assigned, mean, cov, lr, lc, lp)
