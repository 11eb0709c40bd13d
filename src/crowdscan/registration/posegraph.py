"""Least-squares pose graph over the pairs ICP accepted, with wrong minima dropped.

Unknowns are the poses of all scanners but the anchor (held at its initial
pose, so the result stays in the initial file's fixed frame); each accepted
pair ``(i, j)`` with ICP measurement ``z_ij`` contributes ``((x, y) of
relative(x_i, x_j) − z_ij) / sigma_xy`` and the wrapped yaw difference
``/ sigma_yaw`` (SPEC.md §2.3).  A robust (Cauchy) solution finds the pairs
that disagree with the others, one at a time; the final solution weighs each
pair by its ICP information.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from crowdscan.errors import InputError, where
from crowdscan.geometry import compose, invert, relative, wrap_angle
from crowdscan.registration.params import RegistrationParams
from crowdscan.types import FloatArray, Scanner, ScannerPose


@dataclass(frozen=True)
class PairResult:
    """ICP result of one pair: pose of scanner ``j`` in the frame of scanner ``i``."""

    i: int
    j: int
    relative: ScannerPose
    rms: float
    overlap: float
    matched: int
    blobs: int
    iterations: int
    converged: bool
    accepted: bool
    reason: str = ""
    # after the pose-graph adjustment: disagreement of the pair with the final poses
    residual_xy: float = math.nan
    residual_yaw: float = math.nan
    # (3, 3) information of the ICP pose (left increment in scanner i's frame)
    information: FloatArray | None = None


def adjust_poses(scanners: Sequence[Scanner], pairs: list[PairResult], p: RegistrationParams,
                 anchor: int) -> tuple[list[ScannerPose], list[PairResult]]:
    """Pose-graph adjustment over the accepted pairs (module docstring).

    Returns
    -------
    poses : list of ScannerPose
        One per scanner, the anchor's unchanged.
    pairs : list of PairResult
        ``pairs`` with the dropped ones no longer accepted (and why), and the
        accepted ones' residuals against ``poses``.

    Raises
    ------
    InputError
        A scanner not linked to the anchor by accepted pairs; a solution that
        does not converge.
    """
    accepted = [pr for pr in pairs if pr.accepted]
    _check_connected(scanners, pairs, accepted, anchor)
    graph = _PoseGraph(scanners, anchor)
    roots, norm = _information_roots(accepted)
    sol, pairs, accepted = _robust_solution(graph, pairs, accepted, p)
    if p.use_information:
        sol = least_squares(graph.weighted, sol.x, args=(accepted, roots, norm, p))
    else:
        sol = least_squares(graph.residuals, sol.x, args=(accepted, p))
    _check_solution(sol)
    final = [graph.pose_of(sol.x, k) for k in range(len(scanners))]
    final = [q if k == anchor else ScannerPose(q.x, q.y, float(wrap_angle(q.yaw)))
             for k, q in enumerate(final)]
    done: list[PairResult] = []
    for pr in pairs:
        if pr.accepted:
            exy, eyaw = _pose_error(pr.relative, relative(final[pr.i], final[pr.j]))
            pr = dataclasses.replace(pr, residual_xy=exy, residual_yaw=eyaw)
        done.append(pr)
    return final, done


class _PoseGraph:
    """The unknowns (every pose but the anchor's, as one vector) and the pair residuals."""

    def __init__(self, scanners: Sequence[Scanner], anchor: int) -> None:
        self.scanners = scanners
        self.anchor = anchor
        self.free = [k for k in range(len(scanners)) if k != anchor]
        self.slot = {k: m for m, k in enumerate(self.free)}
        self.fixed = scanners[anchor].pose

    def pose_of(self, v: FloatArray, k: int) -> ScannerPose:
        if k == self.anchor:
            return self.fixed
        m = self.slot[k]
        return ScannerPose(float(v[3 * m]), float(v[3 * m + 1]), float(v[3 * m + 2]))

    def initial_values(self, accepted: Sequence[PairResult]) -> FloatArray:
        """The initial guess of the poses, replaced by the anchor-chained ICP result where a
        direct pair to the anchor exists (closer to the optimum)."""
        x0 = np.zeros(3 * len(self.free))
        for k in self.free:
            guess = self.scanners[k].pose
            for pr in accepted:
                if pr.i == self.anchor and pr.j == k:
                    guess = compose(self.fixed, pr.relative)
                elif pr.j == self.anchor and pr.i == k:
                    guess = compose(self.fixed, invert(pr.relative))
            x0[3 * self.slot[k]:3 * self.slot[k] + 3] = (guess.x, guess.y, guess.yaw)
        return x0

    def residuals(self, v: FloatArray, accepted: Sequence[PairResult],
                  p: RegistrationParams) -> FloatArray:
        """Every pair's disagreement over the nominal ``sigma_xy`` and ``sigma_yaw``."""
        out = np.empty(3 * len(accepted))
        for e, pr in enumerate(accepted):
            pred = relative(self.pose_of(v, pr.i), self.pose_of(v, pr.j))
            out[3 * e] = (pred.x - pr.relative.x) / p.sigma_xy
            out[3 * e + 1] = (pred.y - pr.relative.y) / p.sigma_xy
            out[3 * e + 2] = float(wrap_angle(pred.yaw - pr.relative.yaw)) / p.sigma_yaw
        return out

    def weighted(self, v: FloatArray, accepted: Sequence[PairResult],
                 roots: dict[tuple[int, int], FloatArray], norm: float,
                 p: RegistrationParams) -> FloatArray:
        """Every pair's disagreement weighted by the square root of its ICP information."""
        out = np.empty(3 * len(accepted))
        for e, pr in enumerate(accepted):
            pred = relative(self.pose_of(v, pr.i), self.pose_of(v, pr.j))
            d = compose(pred, invert(pr.relative))
            delta = np.array([d.x, d.y, float(wrap_angle(d.yaw))])
            out[3 * e:3 * e + 3] = roots[(pr.i, pr.j)] @ delta / norm / p.sigma_xy
        return out


def _information_roots(accepted: Sequence[PairResult]
                       ) -> tuple[dict[tuple[int, int], FloatArray], float]:
    """Per pair a root of its ICP information, and the largest root entry (the norm).

    Each pair is weighted by its ICP information, so that it counts in the
    directions its matches constrain (walls across, legs along) and not in
    the others; normalised so that the strongest pair weighs like ``sigma_xy``.
    """
    roots: dict[tuple[int, int], FloatArray] = {}
    for pr in accepted:
        info = pr.information if pr.information is not None else np.zeros((3, 3))
        w, v = np.linalg.eigh(0.5 * (info + info.T))
        roots[(pr.i, pr.j)] = (v * np.sqrt(np.clip(w, 0.0, None))).T   # root.T @ root = info
    norm = max(max(float(np.abs(r).max()) for r in roots.values()), 1e-12)
    return roots, norm


def _robust_solution(graph: _PoseGraph, pairs: list[PairResult], accepted: list[PairResult],
                     p: RegistrationParams) -> tuple[Any, list[PairResult], list[PairResult]]:
    """The Cauchy-loss solution, after dropping the pairs that disagree with it.

    A pair that ICP locked into a wrong minimum (symmetric rooms) disagrees
    with the others: the worst pair is dropped while it is further than
    ``outlier_sigmas`` from the solution (one at a time: one bad pair drags
    the others), keeping every scanner linked to the anchor.
    """
    x0 = graph.initial_values(accepted)
    while True:
        sol = least_squares(graph.residuals, x0, loss="cauchy", f_scale=3.0,
                            args=(accepted, p))
        _check_solution(sol)
        errs = []
        for e, pr in enumerate(accepted):
            exy, eyaw = _pose_error(pr.relative, relative(graph.pose_of(sol.x, pr.i),
                                                          graph.pose_of(sol.x, pr.j)))
            errs.append((max(exy / p.sigma_xy, eyaw / p.sigma_yaw), e, exy, eyaw))
        dropped = False
        for score, e, exy, eyaw in sorted(errs, reverse=True):
            if score <= p.outlier_sigmas:
                break
            rest = [pr for k, pr in enumerate(accepted) if k != e]
            try:
                _check_connected(graph.scanners, pairs, rest, graph.anchor)
            except InputError:
                continue
            bad = accepted[e]
            reason = (f"inconsistent with the other pairs ({exy:.3f} m, "
                      f"{math.degrees(eyaw):.2f}°)")
            pairs = [dataclasses.replace(pr, accepted=False, reason=reason)
                     if (pr.i, pr.j) == (bad.i, bad.j) else pr for pr in pairs]
            accepted = rest
            x0 = sol.x
            dropped = True
            break
        if not dropped:
            return sol, pairs, accepted


def _check_solution(sol: Any) -> None:
    if not sol.success or not np.all(np.isfinite(sol.x)):
        raise InputError(f"registration: the pose adjustment did not converge: {sol.message}")


def _check_connected(scanners: Sequence[Scanner], pairs: Sequence[PairResult],
                     accepted: Sequence[PairResult], anchor: int) -> None:
    """Raise unless every scanner is linked to the anchor through accepted pairs."""
    n = len(scanners)
    reach = {anchor}
    grew = True
    while grew:
        grew = False
        for pr in accepted:
            if (pr.i in reach) != (pr.j in reach):
                reach |= {pr.i, pr.j}
                grew = True
    if len(reach) < n:
        lonely = min(k for k in range(n) if k not in reach)
        why = [f"with {scanners[pr.j if pr.i == lonely else pr.i].name}: {pr.reason}"
               for pr in pairs if lonely in (pr.i, pr.j) and pr.reason]
        raise InputError(f"{where(topic=scanners[lonely].name)}cannot register: no pair links "
                         f"it to {scanners[anchor].name}: {'; '.join(why) or 'no pairs'}")


def _pose_error(a: ScannerPose, b: ScannerPose) -> tuple[float, float]:
    e = relative(a, b)
    return math.hypot(e.x, e.y), abs(float(wrap_angle(e.yaw)))
