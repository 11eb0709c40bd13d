"""Registration of several scanners from their background scans ([C] §3, SPEC.md §2.3).

[C] keeps an overlap between scanners and finds their relative poses by
matching the background scans, from an initial guess given by hand, then
adjusts all poses together.  Here:

1. each scanner's static points are its reference background
   (:func:`background_points`: the learned per-beam background range, so
   people walking during the recording do not disturb it);
2. every pair of scanners is aligned by 2-D point-to-line ICP
   (:func:`icp`, scipy ``cKDTree``) starting from the relative pose of the
   initial guess, with a shrinking correspondence distance so that the
   large initial errors (tens of cm, several degrees) are pulled in first;
3. pairs whose converged overlap is too small are dropped, and a
   least-squares pose-graph adjustment over all remaining pairs
   (``scipy.optimize.least_squares``) gives the poses, with the first
   scanner (the anchor) held at its initial pose so the result stays in the
   initial file's fixed frame.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial import cKDTree

from crowdscan.background.reference import ReferenceBackground, ReferenceParams
from crowdscan.errors import InputError, where
from crowdscan.geometry import compose, invert, relative, rotation, wrap_angle
from crowdscan.params import check
from crowdscan.types import FloatArray, Scan, Scanner, ScannerPose


@dataclass(frozen=True)
class RegistrationParams:
    """Parameters of pairwise ICP and the pose adjustment.

    Parameters
    ----------
    max_correspondence : float
        Initial correspondence distance, metres (default 2.0): must exceed the
        initial guess's error at the far points (5° at 20 m is 1.7 m).
    final_correspondence : float
        Correspondence distance the schedule shrinks to, metres (default 0.1).
    shrink : float
        Factor applied to the correspondence distance per iteration (default 0.8).
    iterations : int
        Most ICP iterations per pair (default 100).
    tolerance : float
        Convergence: pose update below this (metres, and radians × 1 m) at the
        final correspondence distance (default 1e-6).
    normal_neighbours : int
        Neighbours used to fit each target point's line normal (default 6).
    min_points : int
        Fewest matched points for a pair to count as overlapping (default 30).
    min_overlap : float
        Fewest fraction of the smaller cloud matched within
        ``final_correspondence`` at convergence (default 0.1).
    max_rms : float
        Largest accepted point-to-line RMS of a pair, metres (default 0.05).
    sigma_xy, sigma_yaw : float
        Nominal pair uncertainty in the pose graph (metres, radians; defaults
        0.01 and 0.002), scaled by ``1/√matched``-free weights: every accepted
        pair counts the same.
    outlier_sigmas : float
        A pair further than this many sigmas from the robust adjustment is
        dropped as a wrong ICP minimum (default 5).
    """

    max_correspondence: float = 2.0
    final_correspondence: float = 0.1
    shrink: float = 0.8
    iterations: int = 100
    tolerance: float = 1e-6
    normal_neighbours: int = 6
    min_points: int = 30
    min_overlap: float = 0.1
    max_rms: float = 0.05
    sigma_xy: float = 0.01
    sigma_yaw: float = 0.002
    outlier_sigmas: float = 5.0

    def __post_init__(self) -> None:
        check(self.max_correspondence >= self.final_correspondence > 0.0,
              f"max_correspondence = {self.max_correspondence} and final_correspondence = "
              f"{self.final_correspondence} must satisfy max >= final > 0")
        check(0.0 < self.shrink <= 1.0, f"shrink = {self.shrink} must be in (0, 1]")
        check(self.iterations >= 1, f"iterations = {self.iterations} must be >= 1")
        check(self.tolerance > 0.0, f"tolerance = {self.tolerance} must be > 0")
        check(self.normal_neighbours >= 2,
              f"normal_neighbours = {self.normal_neighbours} must be >= 2")
        check(self.min_points >= 3, f"min_points = {self.min_points} must be >= 3")
        check(0.0 <= self.min_overlap <= 1.0,
              f"min_overlap = {self.min_overlap} must be in [0, 1]")
        check(self.max_rms > 0.0, f"max_rms = {self.max_rms} must be > 0")
        check(self.outlier_sigmas > 0.0, f"outlier_sigmas = {self.outlier_sigmas} must be > 0")
        check(self.sigma_xy > 0.0 and self.sigma_yaw > 0.0,
              f"sigma_xy = {self.sigma_xy}, sigma_yaw = {self.sigma_yaw} must be > 0")


@dataclass(frozen=True)
class PairResult:
    """ICP result of one pair: pose of scanner ``j`` in the frame of scanner ``i``."""

    i: int
    j: int
    relative: ScannerPose
    rms: float
    overlap: float
    matched: int
    iterations: int
    converged: bool
    accepted: bool
    reason: str = ""
    # after the pose-graph adjustment: disagreement of the pair with the final poses
    residual_xy: float = math.nan
    residual_yaw: float = math.nan


@dataclass(frozen=True)
class Registration:
    """All poses and the per-pair evidence."""

    scanners: tuple[Scanner, ...]
    pairs: tuple[PairResult, ...]
    anchor: int


def background_points(background: FloatArray, scanner: Scanner) -> FloatArray:
    """(N, 2) static points of ``scanner`` in its own frame from background ranges.

    Parameters
    ----------
    background : (n_beams,) ndarray
        Per-beam background range (``+inf`` = none), e.g.
        :meth:`ReferenceBackground.background`.
    scanner : Scanner
    """
    bg = np.asarray(background, dtype=np.float64)
    keep = np.isfinite(bg)
    a = scanner.angles[keep]
    r = bg[keep]
    out: FloatArray = np.stack((r * np.cos(a), r * np.sin(a)), axis=-1)
    return out


def _normals(target: FloatArray, tree: cKDTree, k: int) -> FloatArray:
    """(M, 2) unit line normals of the target points (PCA of their k neighbours)."""
    k = min(k, target.shape[0])
    _, idx = tree.query(target, k=k)
    nb = target[idx]                                          # (M, k, 2)
    centred = nb - nb.mean(axis=1, keepdims=True)
    cov = np.einsum("mki,mkj->mij", centred, centred)
    _, vecs = np.linalg.eigh(cov)
    out: FloatArray = vecs[:, :, 0]                          # smallest eigenvalue's vector
    return out


def icp(
    source: FloatArray,
    target: FloatArray,
    initial: ScannerPose,
    params: RegistrationParams | None = None,
) -> tuple[ScannerPose, float, float, int, int, bool]:
    """Align ``source`` to ``target`` by 2-D point-to-line ICP.

    Parameters
    ----------
    source : (N, 2) ndarray
        Points in the source scanner's frame.
    target : (M, 2) ndarray
        Points in the target scanner's frame.
    initial : ScannerPose
        Initial guess of the source frame in the target frame.
    params : RegistrationParams, optional

    Returns
    -------
    pose : ScannerPose
        Source frame in the target frame: ``target ≈ R source + t``.
    rms : float
        Point-to-line RMS of the final matches, metres.
    overlap : float
        Fraction of the smaller cloud matched within ``final_correspondence``.
    matched, iterations : int
    converged : bool

    Notes
    -----
    Point-to-line: minimise ``Σ w (nᵀ(R p + t − q))²`` linearised in the
    left increment ``(dx, dy, dθ)``; Cauchy weights with a scale of a third of
    the current correspondence distance curb wrong matches while the
    distance is large.  ([C] §3 gives no details; this is the standard
    formulation of Censi's PL-ICP without its exact solution.)
    """
    p = params if params is not None else RegistrationParams()
    src = np.asarray(source, dtype=np.float64).reshape(-1, 2)
    tgt = np.asarray(target, dtype=np.float64).reshape(-1, 2)
    if src.shape[0] < p.min_points or tgt.shape[0] < p.min_points:
        return initial, math.inf, 0.0, 0, 0, False
    tree = cKDTree(tgt)
    normals = _normals(tgt, tree, p.normal_neighbours)
    R = rotation(initial.yaw)
    t = np.array([initial.x, initial.y])
    dmax = p.max_correspondence
    converged = False
    it = 0
    for it in range(1, p.iterations + 1):  # noqa: B007 - `it` is reported
        moved = src @ R.T + t
        d, idx = tree.query(moved, distance_upper_bound=dmax)
        ok = np.isfinite(d)
        if ok.sum() < p.min_points:
            break
        q = tgt[idx[ok]]
        n = normals[idx[ok]]
        pts = moved[ok]
        r = np.einsum("ij,ij->i", n, pts - q)
        J = np.column_stack((n[:, 0], n[:, 1], n[:, 1] * pts[:, 0] - n[:, 0] * pts[:, 1]))
        scale = dmax / 3.0
        w = 1.0 / (1.0 + (r / scale) ** 2)
        A = J.T @ (J * w[:, None]) + 1e-9 * np.eye(3)
        delta = -np.linalg.solve(A, J.T @ (w * r))
        dR = rotation(float(delta[2]))
        R = dR @ R
        t = dR @ t + delta[:2]
        step = math.hypot(delta[0], delta[1]) + abs(delta[2])
        if dmax <= p.final_correspondence and step < p.tolerance:
            converged = True
            break
        dmax = max(p.final_correspondence, dmax * p.shrink)
    pose = ScannerPose(float(t[0]), float(t[1]), math.atan2(R[1, 0], R[0, 0]))
    moved = src @ R.T + t
    d, idx = tree.query(moved, distance_upper_bound=p.final_correspondence)
    ok = np.isfinite(d)
    matched = int(ok.sum())
    if matched:
        r = np.einsum("ij,ij->i", normals[idx[ok]], moved[ok] - tgt[idx[ok]])
        rms = float(np.sqrt(np.mean(r**2)))
    else:
        rms = math.inf
    overlap = matched / min(src.shape[0], tgt.shape[0])
    return pose, rms, overlap, matched, it, converged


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


def register(
    scanners: Sequence[Scanner],
    clouds: Mapping[str, FloatArray],
    params: RegistrationParams | None = None,
    anchor: int = 0,
) -> Registration:
    """Register scanners from their static point clouds.

    Parameters
    ----------
    scanners : sequence of Scanner
        With their **initial** poses (the guess), in the fixed frame.
    clouds : mapping of str to (N, 2) ndarray
        Scanner name → static points in that scanner's own frame.
    params : RegistrationParams, optional
    anchor : int
        Index of the scanner held fixed at its initial pose.

    Returns
    -------
    Registration
        ``scanners`` with refined poses (``pose_source = "registration"``) and
        one :class:`PairResult` per pair tried, with its final residual.

    Raises
    ------
    InputError
        A scanner without a cloud; a scanner whose overlap with every other is
        too small (or whose ICP did not converge); a pose adjustment that
        does not converge.

    Notes
    -----
    Pose graph: unknowns are the poses of all scanners but the anchor;
    each accepted pair ``(i, j)`` with ICP measurement ``z_ij`` contributes
    ``((x, y) of relative(x_i, x_j) − z_ij) / sigma_xy`` and the wrapped yaw
    difference ``/ sigma_yaw``.  SPEC.md §2.3.
    """
    p = params if params is not None else RegistrationParams()
    n = len(scanners)
    if not 0 <= anchor < max(n, 1):
        raise InputError(f"registration anchor {anchor} is not a scanner index (0..{n - 1})")
    for s in scanners:
        if s.name not in clouds:
            raise InputError(f"{where(topic=s.name)}no static points to register")
    if n <= 1:
        return Registration(tuple(s.with_pose(s.pose, "registration") for s in scanners), (),
                            anchor)
    pairs: list[PairResult] = []
    for i in range(n):
        for j in range(i + 1, n):
            guess = relative(scanners[i].pose, scanners[j].pose)
            pose, rms, overlap, matched, its, conv = icp(
                clouds[scanners[j].name], clouds[scanners[i].name], guess, p)
            reason = ""
            if matched < p.min_points or overlap < p.min_overlap:
                reason = (f"overlap too small ({matched} matched points, "
                          f"{overlap:.1%} < min_overlap {p.min_overlap:.0%})")
            elif not conv:
                reason = f"ICP did not converge in {its} iterations"
            elif rms > p.max_rms:
                reason = f"point-to-line RMS {rms:.3f} m > max_rms {p.max_rms} m"
            pairs.append(PairResult(i, j, pose, rms, overlap, matched, its, conv,
                                    not reason, reason))
    accepted = [pr for pr in pairs if pr.accepted]
    _check_connected(scanners, pairs, accepted, anchor)
    free = [k for k in range(n) if k != anchor]
    slot = {k: m for m, k in enumerate(free)}
    fixed = scanners[anchor].pose

    def pose_of(v: FloatArray, k: int) -> ScannerPose:
        if k == anchor:
            return fixed
        m = slot[k]
        return ScannerPose(float(v[3 * m]), float(v[3 * m + 1]), float(v[3 * m + 2]))

    # initial values: the initial guess of the poses, replaced by the anchor-chained ICP
    # result where a direct pair to the anchor exists (closer to the optimum)
    x0 = np.zeros(3 * len(free))
    for k in free:
        guess = scanners[k].pose
        for pr in accepted:
            if pr.i == anchor and pr.j == k:
                guess = compose(fixed, pr.relative)
            elif pr.j == anchor and pr.i == k:
                guess = compose(fixed, invert(pr.relative))
        x0[3 * slot[k]:3 * slot[k] + 3] = (guess.x, guess.y, guess.yaw)

    def residuals(v: FloatArray) -> FloatArray:
        out = np.empty(3 * len(accepted))
        for e, pr in enumerate(accepted):
            pred = relative(pose_of(v, pr.i), pose_of(v, pr.j))
            out[3 * e] = (pred.x - pr.relative.x) / p.sigma_xy
            out[3 * e + 1] = (pred.y - pr.relative.y) / p.sigma_xy
            out[3 * e + 2] = float(wrap_angle(pred.yaw - pr.relative.yaw)) / p.sigma_yaw
        return out

    # a pair that ICP locked into a wrong minimum (symmetric rooms) disagrees with the
    # others: solve with a robust loss, drop pairs far from the solution, re-solve
    sol = least_squares(residuals, x0, loss="cauchy", f_scale=3.0)
    if not sol.success or not np.all(np.isfinite(sol.x)):
        raise InputError(f"registration: the pose adjustment did not converge: {sol.message}")
    rejected: dict[int, str] = {}
    for e, pr in enumerate(accepted):
        exy, eyaw = _pose_error(pr.relative, relative(pose_of(sol.x, pr.i), pose_of(sol.x, pr.j)))
        if exy > p.outlier_sigmas * p.sigma_xy or eyaw > p.outlier_sigmas * p.sigma_yaw:
            rejected[e] = (f"inconsistent with the other pairs ({exy:.3f} m, "
                           f"{math.degrees(eyaw):.2f}°)")
    if rejected:
        why = {(accepted[e].i, accepted[e].j): reason for e, reason in rejected.items()}
        pairs = [PairResult(pr.i, pr.j, pr.relative, pr.rms, pr.overlap, pr.matched,
                            pr.iterations, pr.converged, False, why[(pr.i, pr.j)])
                 if (pr.i, pr.j) in why else pr for pr in pairs]
        accepted = [pr for pr in pairs if pr.accepted]
        _check_connected(scanners, pairs, accepted, anchor)
    sol = least_squares(residuals, sol.x)
    if not sol.success or not np.all(np.isfinite(sol.x)):
        raise InputError(f"registration: the pose adjustment did not converge: {sol.message}")
    final = [pose_of(sol.x, k) for k in range(n)]
    final = [q if k == anchor else ScannerPose(q.x, q.y, float(wrap_angle(q.yaw)))
             for k, q in enumerate(final)]
    done: list[PairResult] = []
    for pr in pairs:
        if pr.accepted:
            exy, eyaw = _pose_error(pr.relative, relative(final[pr.i], final[pr.j]))
            pr = PairResult(pr.i, pr.j, pr.relative, pr.rms, pr.overlap, pr.matched,
                            pr.iterations, pr.converged, True, "", exy, eyaw)
        done.append(pr)
    out = tuple(s.with_pose(q, "registration") for s, q in zip(scanners, final, strict=True))
    return Registration(out, tuple(done), anchor)


def register_scans(
    scanners: Sequence[Scanner],
    scans: Iterable[Scan],
    params: RegistrationParams | None = None,
    background: ReferenceParams | None = None,
    anchor: int = 0,
) -> Registration:
    """Register scanners from a recording: learn each reference background, then :func:`register`.

    Parameters
    ----------
    scanners : sequence of Scanner
        Initial poses.
    scans : iterable of Scan
        Scans of those scanners (all of them are used to learn the background,
        so people walking through are filtered by the percentile).
    params : RegistrationParams, optional
    background : ReferenceParams, optional
        Background learning parameters (``learn_time`` is ignored: every scan
        is used).
    anchor : int

    Raises
    ------
    InputError
        Too few scans to learn a background, and the errors of :func:`register`.
    """
    model = ReferenceBackground(scanners, background)
    model.learn(scans)
    clouds: dict[str, FloatArray] = {}
    for s in scanners:
        if not model.ready(s.name):
            raise InputError(f"{where(topic=s.name)}too few scans to learn a background: 0")
        clouds[s.name] = background_points(model.background(s.name), s)
    return register(scanners, clouds, params, anchor)


def pose_error(estimate: ScannerPose, truth: ScannerPose) -> tuple[float, float]:
    """Translation (m) and absolute yaw (rad) error of ``estimate`` against ``truth``."""
    return math.hypot(estimate.x - truth.x, estimate.y - truth.y), abs(
        float(wrap_angle(estimate.yaw - truth.yaw)))


__all__ = [
    "PairResult",
    "Registration",
    "RegistrationParams",
    "background_points",
    "icp",
    "pose_error",
    "register",
    "register_scans",
]
