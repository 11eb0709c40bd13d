"""RBMC-DAF for every correlated group of a frame, across frames ([C] §6.3.3).

Each frame the correlation graph (:mod:`crowdscan.tracking.graph`) groups the
targets that interact; every group of ≥ 2 is one :func:`.group.group_step`
problem, and its particles are kept between frames keyed by the sorted tuple
of its members' track ids.  When a group's membership changes its old set is
dropped and the new group's particles are built from its members' Gaussians,
which the tracker holds; tracks and ids are the tracker's, so merges and
splits keep them.

Practical heuristics besides [C]'s own two (gating, sequential sampling): a
group without particles whose gated pairs are one-to-one is handled like the
independent filter until its first real ambiguity (``skip_unambiguous``); the
measurements the independent assignment gives to people outside any group
are withheld from the groups; a group whose members' Gaussians the tracker
changed itself (a standing person's keep-alive update) is rebuilt from them;
and a group whose members gate no measurement costs nothing — its particles
stay at their last stamp and are predicted when a measurement arrives (the
constant-velocity prediction over ``dt₁ + dt₂`` equals two predictions).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from crowdscan.tracking import kalman
from crowdscan.tracking.graph import GraphParams, partition
from crowdscan.tracking.rbmcdaf.coherency import LogCoherency
from crowdscan.tracking.rbmcdaf.group import GroupProblem, group_step
from crowdscan.tracking.rbmcdaf.observe import Observation, observe_sets
from crowdscan.tracking.rbmcdaf.params import RBMCDAFParams
from crowdscan.tracking.rbmcdaf.particles import ParticleSet, as_shape, init_particles
from crowdscan.types import BoolArray, FloatArray, IntArray

_NONE = np.full(1, -1, dtype=np.int64)
Key = tuple[int, ...]
"""A group's key: its members' track ids, sorted."""


@dataclass(frozen=True, eq=False)
class ParticleCoherency:
    """What each particle needs to draw its own coherency lines ([C] eq. 16).

    Attributes
    ----------
    anchor : (T, 2) ndarray
        Each target's last foot (the tracker's): a new set's anchors.
    term : (T, M) ndarray
        The part of :attr:`PairEvidence.log_extra` that is ``ln Z_coherency``
        from ``anchor``; each particle's own replaces it.
    log_coherency : callable
        ``log_coherency(start (K, 2), end (K, 2)) -> (K,)``.
    """

    anchor: FloatArray
    term: FloatArray
    log_coherency: LogCoherency


@dataclass(frozen=True, eq=False)
class PairEvidence:
    """What the caller's scorer knows about a frame's (target, measurement) pairs.

    Attributes
    ----------
    p_detect : float or (T,) ndarray, optional
        Default :attr:`RBMCDAFParams.p_detect`.
    clutter_density : float
        ``λ`` (m⁻²).
    log_extra : (T, M) ndarray, optional
        Further log-likelihood terms (``ln Z_coherency`` etc.).
    gated : (T, M) bool ndarray, optional
        The caller's gate on the predicted Gaussians (default: squared
        Mahalanobis distance below ``params.gate_chi2``).  It decides the
        graph's shared-measurement links and which measurements a group is
        offered; each particle is gated again on its own Gaussians.
    log_gauss : (T, M) ndarray, optional
        ``ln N(z_m; H x_t, H P Hᵀ + R_tm)`` of the gated pairs, when the
        caller's gate computed it with the same numbers: the one-to-one
        shortcut reads it instead of evaluating it again.
    claims : (T,) int ndarray, optional
        The independent assignment of every target (``-1`` none).  The
        measurements it gives to targets alone in the graph are not offered
        to the groups (a singleton may gate a group's measurement, and the one
        that explains it best should keep it), and a group whose particles are
        unsure (below ``override_mass``) takes its part of it.
    coherency : ParticleCoherency, optional
        With it, particles carry their own anchors.
    """

    p_detect: FloatArray | float | None = None
    clutter_density: float = 1e-2
    log_extra: FloatArray | None = None
    gated: BoolArray | None = None
    log_gauss: FloatArray | None = None
    claims: IntArray | None = None
    coherency: ParticleCoherency | None = None


@dataclass(frozen=True, eq=False)
class JointResult:
    """What :meth:`JointAssociation.step` decided for the targets it handled.

    Attributes
    ----------
    labels : (T,) int ndarray
        Component of each target in the correlation graph.
    joint : (T,) bool ndarray
        True for targets in a component of ≥ 2 (handled here); the rest are
        left for the independent path.
    assoc : (T,) int ndarray
        For joint targets the measurement they took (``-1`` none); ``-2`` for
        targets left to the independent path.
    mean : (T, 4) ndarray
        Joint targets' posterior means: the Kalman update of their prediction
        with ``assoc`` (the prediction after a step with ``defer_update``);
        the input prediction elsewhere.
    cov : (T, 4, 4) ndarray
    taken : (M,) bool ndarray
        Measurements taken by joint targets (not available to the others).
    n_groups : int
        Components of size ≥ 2 this step.
    """

    labels: IntArray
    joint: BoolArray
    assoc: IntArray
    mean: FloatArray
    cov: FloatArray
    taken: BoolArray
    n_groups: int


class _Frame(NamedTuple):
    """One step's inputs, as arrays."""

    ids: list[int]
    mean: FloatArray            # (T, 4) predicted
    cov: FloatArray             # (T, 4, 4)
    stamp_ns: int
    z: FloatArray               # (M, 2)
    R: FloatArray               # (T, M, 2, 2)
    q: float
    pd: FloatArray              # (T,)
    clutter: float
    log_extra: FloatArray | None
    gated: BoolArray            # (T, M)
    log_gauss: FloatArray | None
    claims: IntArray | None
    coherency: ParticleCoherency | None


@dataclass(eq=False)
class _Outcome:
    """What a step decided so far (the groups are visited in turn)."""

    assoc: IntArray                                     # (T,) as JointResult.assoc
    taken: set[int] = field(default_factory=set)
    rows: list[int] = field(default_factory=list)       # the Kalman updates to make
    cols: list[int] = field(default_factory=list)
    live: dict[Key, ParticleSet] = field(default_factory=dict)
    pending: list[tuple[Key, IntArray]] = field(default_factory=list)
    kept: list[tuple[Key, list[int]]] = field(default_factory=list)


@dataclass(eq=False)
class JointAssociation:
    """RBMC-DAF for every correlated group, across steps (the stateful part).

    The caller (the tracker) holds each target's Gaussian, predicts it every
    frame, and writes back the means and covariances this returns.

    Parameters
    ----------
    params : RBMCDAFParams
    graph : GraphParams
    rng : numpy.random.Generator
    sets : dict
        Each group's :class:`ParticleSet`, keyed by its members' sorted ids.
    returned : dict
        Per set, the posterior means its members had when last returned: a
        group whose members' Gaussians the caller changed since is rebuilt.
    """

    params: RBMCDAFParams = field(default_factory=RBMCDAFParams)
    graph: GraphParams = field(default_factory=GraphParams)
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    sets: dict[Key, ParticleSet] = field(default_factory=dict)
    returned: dict[Key, FloatArray] = field(default_factory=dict)
    _pending: list[tuple[Key, IntArray]] = field(default_factory=list, repr=False)

    def reset(self) -> None:
        """Forget every group's particles (the rng stream continues)."""
        self.sets = {}
        self.returned = {}
        self._pending = []

    def step(self, ids: ArrayLike, mean: ArrayLike, cov: ArrayLike, stamp_ns: int,
             z: ArrayLike, R: ArrayLike, *, q: float, evidence: PairEvidence | None = None,
             prior_mean: ArrayLike | None = None, defer_update: bool = False) -> JointResult:
        """Build the correlation graph and run RBMC-DAF on every group of ≥ 2.

        Parameters
        ----------
        ids : (T,) int ndarray
            Track ids (stable keys of the groups).
        mean, cov : (T, 4), (T, 4, 4) ndarrays
            The tracker's predicted Gaussians at ``stamp_ns``.
        stamp_ns : int
        z, R : (M, 2), (M, 2, 2) or (T, M, 2, 2) ndarrays
            This step's measurements and their noise.
        q : float
            Process noise spectral density.
        evidence : PairEvidence, optional
            The caller's scores of the pairs (default: the Gaussians alone).
        prior_mean : (T, 4) ndarray, optional
            The caller's posteriors of the previous step: a group whose
            members' are not what this returned last time is rebuilt.
        defer_update : bool
            Leave the Kalman updates of the joint targets to the caller, who
            makes them (with the same numbers) together with its other
            targets and hands the posterior means to :meth:`settle`.

        Notes
        -----
        Groups are processed largest first; a measurement taken by an
        earlier group is not offered to later groups (only possible when
        ``max_group`` split a component).
        """
        fr = _frame(ids, mean, cov, stamp_ns, z, R, q, evidence or PairEvidence(), self.params)
        M = fr.z.shape[0]
        prior = None if prior_mean is None else np.asarray(prior_mean,
                                                           dtype=np.float64).reshape(-1, 4)
        # the bookkeeping walks Python lists and sets: a frame has a few gated
        # pairs, a handful of groups and a few dozen targets, and each numpy call
        # on its (T, M) masks cost more than the walk
        label_list, comps = partition(fr.mean, fr.cov, self.graph, fr.gated)
        members = [c for c in comps if len(c) >= 2]
        joint_l = [len(comps[lab]) >= 2 for lab in label_list]
        joint = np.array(joint_l, dtype=bool)
        out = _Outcome(np.where(joint, -1, -2).astype(np.int64))
        # the gated measurements of each target, ascending (row-major pairs)
        row_js: dict[int, list[int]] = {}
        pt, pj = fr.gated.nonzero()
        for t, j in zip(pt.tolist(), pj.tolist(), strict=True):
            row_js.setdefault(t, []).append(j)
        reserved: set[int] = set()
        if fr.claims is not None and M:
            reserved = {x for x, jt in zip(fr.claims.tolist(), joint_l, strict=True)
                        if x >= 0 and not jt}
        in_set, unchanged = self._held(fr.ids, prior)
        hard = None
        if M and self.params.skip_unambiguous:
            hard = _skip_unambiguous(fr, row_js, reserved, joint_l, label_list, in_set, out)
        # largest first (a stable sort)
        for k in sorted(range(len(members)), key=lambda k: -len(members[k])):
            gl = members[k]
            if hard is not None and label_list[gl[0]] not in hard:
                continue
            # a group none of whose members gates a measurement or has particles
            # only gets "none": most groups of a frame
            if any(t in row_js or t in in_set for t in gl):
                self._step_group(fr, gl, row_js, reserved, unchanged, out)
        self._keep(fr, out)
        taken_arr = np.zeros(M, dtype=bool)
        taken_arr[list(out.taken)] = True
        out_m, out_P = fr.mean.copy(), fr.cov.copy()
        result = JointResult(np.array(label_list, dtype=np.int64), joint, out.assoc, out_m,
                             out_P, taken_arr, len(members))
        if defer_update:
            return result
        if out.rows:
            rows, cols = np.array(out.rows, dtype=np.int64), np.array(out.cols, dtype=np.int64)
            out_m[rows], out_P[rows] = kalman.update(fr.mean[rows], fr.cov[rows], fr.z[cols],
                                                     fr.R[rows, cols])
        self.settle(out_m)
        return result

    def _held(self, ids: list[int], prior: FloatArray | None
              ) -> tuple[set[int], set[Key] | None]:
        """The rows of targets in a particle set, and the sets still valid (or ``None``:
        not known without the caller's ``prior_mean``)."""
        if not self.sets:
            return set(), None
        row_of = dict(zip(ids, range(len(ids)), strict=True))
        in_set = {row_of[i] for key in self.sets for i in key if i in row_of}
        # the sets whose members' posteriors are the ones returned last time,
        # for every set at once (one comparison per group was most of the
        # loop's work on the groups that only keep their particles)
        return in_set, None if prior is None else self._unchanged(row_of, prior)

    def _step_group(self, fr: _Frame, gl: list[int], row_js: dict[int, list[int]],
                    reserved: set[int], unchanged: set[Key] | None, out: _Outcome) -> None:
        """One group's step: its particles, its measurements, its decision."""
        # sorted ids make the key independent of the caller's track order
        gl.sort(key=fr.ids.__getitem__)
        key = tuple(fr.ids[i] for i in gl)
        ps = self.sets.get(key)
        if ps is not None and unchanged is not None and key not in unchanged:
            ps = None
        # the members' gated measurements still free (not reserved, not taken by
        # an earlier group), row by row in the group's order
        sub = [(t, j) for t in gl for j in row_js.get(t, ())
               if j not in reserved and j not in out.taken]
        if not sub:
            # a group without particles yet gets them when a measurement comes:
            # until then they would all equal the tracker's Gaussians
            if ps is not None:
                out.live[key] = ps
                out.kept.append((key, gl))
            return
        sel_l = sorted({j for _, j in sub})
        # one-to-one (no measurement twice, no member twice): no joint problem
        if (ps is None and self.params.skip_unambiguous and len(sel_l) == len(sub)
                and len({t for t, _ in sub}) == len(sub)):
            _one_to_one(sub, fr, out)
            return
        g = np.array(gl, dtype=np.int64)
        sel = np.array(sel_l, dtype=np.int64)
        ps, problem = self._group_problem(fr, g, sel, ps)
        res = group_step(ps, problem, self.params, self.rng)
        out.live[key] = res.particles
        # local → global measurement indices; -1 (none) picks the appended -1
        a = np.concatenate((sel, _NONE))[res.assoc]
        if res.mode_mass < self.params.override_mass and fr.claims is not None:
            # the particles are not sure: keep the independent path's decision;
            # they overrule it only with evidence gathered over steps (a
            # crossing's velocities, a coherent stride), not on one step's coin toss
            ca = fr.claims[g]
            if not any(x in out.taken for x in ca.tolist() if x >= 0):
                a = ca
        out.assoc[g] = a
        hits = [(t, x) for t, x in zip(gl, a.tolist(), strict=True) if x >= 0]
        out.taken.update(x for _, x in hits)
        # the particles settle who took which foot; the reported Gaussian is the
        # Kalman update of that decision (no mixture spread: two people side by
        # side are exchangeable, and the mixture's mean sits between them).  All
        # groups' updates are one batch after the loop (row by row the same numbers)
        out.rows += [t for t, _ in hits]
        out.cols += [x for _, x in hits]
        out.pending.append((key, g))

    def _group_problem(self, fr: _Frame, g: IntArray, sel: IntArray, ps: ParticleSet | None
                       ) -> tuple[ParticleSet, GroupProblem]:
        """The particles (new ones if ``ps`` is ``None``) and the problem of the group of
        rows ``g`` offered the measurements ``sel``."""
        # (rows g, columns sel): one gather each
        gsel = (g[:, None], sel)
        extra = None if fr.log_extra is None else fr.log_extra[gsel]
        mg = fr.mean[g]
        coh = fr.coherency if extra is not None else None
        if ps is None:
            ps = init_particles(mg, fr.cov[g], self.params.particles_for(g.size), fr.stamp_ns,
                                None if coh is None else np.asarray(coh.anchor)[g])
        log_coh = None
        if coh is not None and ps.anchor is not None and extra is not None:
            # each particle's coherency from its own anchors replaces the term
            # from the tracker's
            extra = extra - np.asarray(coh.term)[gsel]
            log_coh = coh.log_coherency
        return ps, GroupProblem(fr.stamp_ns, fr.z[sel], fr.R[gsel], fr.q, fr.pd[g],
                                fr.clutter, extra, log_coh, mg)

    def _keep(self, fr: _Frame, out: _Outcome) -> None:
        """The step's sets become the state; a set kept untouched returned its prediction."""
        returned: dict[Key, FloatArray] = {}
        if out.kept:
            # their means gathered in one call
            rows_kept = fr.mean.take([i for _, gl in out.kept for i in gl], axis=0)
            end = 0
            for key, gl in out.kept:
                returned[key] = rows_kept[end:end + len(gl)]
                end += len(gl)
        # sets of groups that dissolved are dropped: their members hold their Gaussians
        self.sets = out.live
        self.returned = returned
        self._pending = out.pending

    def _unchanged(self, row_of: dict[int, int], prior_mean: FloatArray) -> set[Key]:
        """The keys of :attr:`sets` whose members are all present (rows ``row_of``)
        with ``prior_mean (T, 4)`` within 1e-9 of what the last step returned."""
        keys: list[Key] = []
        rows: list[int] = []
        starts: list[int] = []
        before: list[FloatArray] = []
        for key in self.sets:
            b = self.returned.get(key)
            rk = [row_of.get(i, -1) for i in key]
            if b is not None and -1 not in rk:
                keys.append(key)
                starts.append(len(rows))
                rows += rk
                before.append(b)
        if not keys:
            return set()
        dev = np.abs(prior_mean.take(rows, axis=0) - np.concatenate(before)).ravel()
        # each set's largest deviation over its rows' four components; a NaN
        # deviation counts as unchanged, as ``max > 1e-9`` is False for it
        worst: list[float] = np.maximum.reduceat(dev, [4 * s for s in starts]).tolist()
        return {k for k, w in zip(keys, worst, strict=True) if not w > 1e-9}

    def settle(self, mean: ArrayLike) -> None:
        """Remember the posterior means of the last :meth:`step`'s groups.

        ``mean (T, 4)``: every target of that step, in its order.  The next
        step compares its ``prior_mean`` with them to tell whether the caller
        changed a group's Gaussians.  :meth:`step` calls it itself unless
        ``defer_update``.
        """
        mm = np.asarray(mean, dtype=np.float64).reshape(-1, 4)
        for key, g in self._pending:
            self.returned[key] = mm[g]
        self._pending = []

    def observe(self, ids: ArrayLike, z: ArrayLike, R: ArrayLike, *, lead: float, q: float,
                stamp_ns: int, mean: ArrayLike, cov: ArrayLike
                ) -> tuple[FloatArray, FloatArray]:
        """Condition the caller's Gaussians and every group's particles on measurements
        of known origin.

        ``z[k]`` measures the body centre of target ``ids[k]`` — the state
        moved back by ``lead`` seconds; ``mean[k], cov[k]`` are the caller's
        Gaussian of ``ids[k]``.  Returns their update
        (:func:`kalman.update_lagged`): ``(K, 4)`` means and ``(K, 4, 4)``
        covariances, which the next :meth:`step` compares with.  Each
        particle's Gaussian of that target gets the same update when that
        target is its nearest to the body centre (:func:`.observe.observe_sets`).
        """
        mm = np.asarray(mean, dtype=np.float64).reshape(-1, 4)
        cc = np.asarray(cov, dtype=np.float64).reshape(-1, 4, 4)
        zz = np.asarray(z, dtype=np.float64).reshape(-1, 2)
        RR = np.asarray(R, dtype=np.float64).reshape(-1, 2, 2)
        if not self.sets:
            return kalman.update_lagged(mm, cc, zz, RR, lead)
        obs = Observation(np.asarray(ids, dtype=np.int64).reshape(-1).tolist(), zz, RR, lead,
                          q, int(stamp_ns))
        post, post_cov, updated, where = observe_sets(self.sets, obs, mm, cc)
        for key, ps in updated.items():
            self.sets[key] = ps
            before = self.returned.get(key)
            if before is not None:
                cols, rows = where[key]
                before = before.copy()
                before[cols] = post[rows]
                self.returned[key] = before
        return post, post_cov


def _frame(ids: ArrayLike, mean: ArrayLike, cov: ArrayLike, stamp_ns: int, z: ArrayLike,
           R: ArrayLike, q: float, ev: PairEvidence, params: RBMCDAFParams) -> _Frame:
    """The step's inputs as arrays; the gate when the caller gives none."""
    m = np.asarray(mean, dtype=np.float64).reshape(-1, 4)
    P = np.asarray(cov, dtype=np.float64).reshape(-1, 4, 4)
    zz = np.asarray(z, dtype=np.float64).reshape(-1, 2)
    T, M = m.shape[0], zz.shape[0]
    Rb = as_shape(R, (T, M, 2, 2))
    pd = as_shape(params.p_detect if ev.p_detect is None else ev.p_detect, (T,))
    log_extra = None if ev.log_extra is None else np.asarray(ev.log_extra)
    if ev.gated is not None:
        gated = np.asarray(ev.gated, dtype=bool).reshape(T, M)
    elif M:
        gated = kalman.mahalanobis2(m[:, None, :], P[:, None], zz[None], Rb) < params.gate_chi2
        if log_extra is not None:
            gated &= np.isfinite(log_extra)
    else:
        gated = np.zeros((T, 0), dtype=bool)
    claims = None if ev.claims is None else np.asarray(ev.claims, dtype=np.int64).reshape(T)
    return _Frame(np.asarray(ids, dtype=np.int64).reshape(-1).tolist(), m, P, int(stamp_ns),
                  zz, Rb, q, pd, ev.clutter_density, log_extra, gated, ev.log_gauss, claims,
                  ev.coherency)


def _skip_unambiguous(fr: _Frame, row_js: dict[int, list[int]], reserved: set[int],
                      joint_l: list[bool], label_list: list[int], in_set: set[int],
                      out: _Outcome) -> set[int]:
    """Every group that is no joint problem, in one batch; the labels of the others.

    No joint problem: no member has particles, each member gates at most one
    free measurement and each of those is gated by no other joint target.  The
    group loop would only have taken each such pair when its posterior odds
    beat "none" (:func:`_one_to_one`); its measurements are no other group's,
    so the order of the groups cannot matter and no random number is drawn.
    """
    gf = [(t, j) for t, js in row_js.items() if joint_l[t] for j in js if j not in reserved]
    hard = {label_list[t] for t in in_set}
    # the rows with two free measurements, the measurements of two rows
    seen_t: set[int] = set()
    seen_j: set[int] = set()
    multi: set[int] = set()
    shared: set[int] = set()
    for t, j in gf:
        (multi if t in seen_t else seen_t).add(t)
        (shared if j in seen_j else seen_j).add(j)
    hard.update(label_list[t] for t, j in gf if t in multi or j in shared)
    easy = [(t, j) for t, j in gf if label_list[t] not in hard]
    if easy:
        _one_to_one(easy, fr, out)
    return hard


def _one_to_one(pairs: list[tuple[int, int]], fr: _Frame, out: _Outcome) -> None:
    """Take the ``pairs`` ``(t, j)`` (no conflicts) whose posterior odds beat "none".

    Each accepted pair is written to ``out.assoc[t] = j``, its measurement to
    ``out.taken`` and the pair to the Kalman updates to make.
    """
    t = np.array([p[0] for p in pairs], dtype=np.int64)
    j = np.array([p[1] for p in pairs], dtype=np.int64)
    if fr.log_gauss is None:
        ll = kalman.log_likelihood(fr.mean[t], fr.cov[t], fr.z[j], fr.R[t, j])
    else:
        ll = fr.log_gauss[t, j]
    pt = fr.pd[t]
    odds = ll + np.log(pt) - np.log1p(-pt) - np.log(fr.clutter)
    if fr.log_extra is not None:
        odds = odds + fr.log_extra[t, j]
    ok = odds > 0.0
    if ok.any():
        t, j = t[ok], j[ok]
        out.assoc[t] = j
        tl, jl = t.tolist(), j.tolist()
        out.taken.update(jl)
        out.rows += tl
        out.cols += jl
