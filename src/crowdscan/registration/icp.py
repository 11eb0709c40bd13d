"""2-D point-to-line ICP of two scanners' clouds, with blob centres matched point-to-point."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from crowdscan.geometry import rotation
from crowdscan.registration.clouds import Cloud
from crowdscan.registration.params import RegistrationParams
from crowdscan.types import FloatArray, ScannerPose


@dataclass(frozen=True)
class IcpResult:
    """Outcome of :func:`icp`: the pose and how well the clouds agree there."""

    pose: ScannerPose
    rms: float
    overlap: float
    matched_lines: int
    matched_blobs: int
    iterations: int
    converged: bool
    information: FloatArray = dataclasses.field(default_factory=lambda: np.zeros((3, 3)))


def icp(
    source: Cloud | FloatArray,
    target: Cloud | FloatArray,
    initial: ScannerPose,
    params: RegistrationParams | None = None,
) -> IcpResult:
    """Align ``source`` to ``target`` by 2-D point-to-line ICP (plus blob centres).

    Parameters
    ----------
    source : Cloud or (N, 2) ndarray
        Static points in the source scanner's frame (an array = lines only).
    target : Cloud or (M, 2) ndarray
        Static points in the target scanner's frame.
    initial : ScannerPose
        Initial guess of the source frame in the target frame.
    params : RegistrationParams, optional

    Returns
    -------
    IcpResult
        ``pose`` maps source to target (``target ≈ R source + t``); ``rms``
        of the final point-to-line (and blob) residuals; ``overlap`` is the
        fraction of the smaller line cloud matched within
        ``final_correspondence`` and ``line_distance``; matched counts.

    Notes
    -----
    Point-to-line: minimise ``Σ w (nᵀ(R p + t − q))²`` (lines) ``+ β Σ w
    ‖R p + t − q‖²`` (blob centres, ``β = blob_weight``), linearised in the
    left increment ``(dx, dy, dθ)``; Cauchy weights whose scale shrinks with
    the correspondence distance (from a quarter of ``max_correspondence``
    down to ``line_distance / 2``) curb wrong matches.  [C] §3 gives no details; this
    is the standard Gauss-Newton PL-ICP (Censi 2008) without its exact solver.
    """
    p = params if params is not None else RegistrationParams()
    src, tgt = _as_cloud(source), _as_cloud(target)
    lines = _Lines.of(src, tgt, p) if src.lines.shape[0] >= 3 and tgt.lines.shape[0] >= 3 \
        else None
    blobs = _Blobs.of(src, tgt) if src.blobs.shape[0] >= 1 and tgt.blobs.shape[0] >= 1 \
        else None
    if lines is None and blobs is None:
        return IcpResult(initial, math.inf, 0.0, 0, 0, 0, False)
    R = rotation(initial.yaw)
    t = np.array([initial.x, initial.y])
    dmax = p.max_correspondence
    converged = False
    it = 0
    # the Cauchy scale keeps shrinking after the search radius has stopped at
    # final_correspondence: far neighbours still serve point-to-line, but only
    # residuals of the order of the noise keep their full weight
    scale_floor = p.line_distance / 2.0
    scale = p.max_correspondence / 4.0
    A_lines = A_blobs = np.zeros((3, 3))
    for it in range(1, p.iterations + 1):  # noqa: B007 - `it` is reported
        A, g, n_used, A_lines, A_blobs = _normal_equations(lines, blobs, R, t, dmax, scale, p)
        if n_used < 3:
            break
        delta = -np.linalg.solve(A, g)
        dR = rotation(float(delta[2]))
        R = dR @ R
        t = dR @ t + delta[:2]
        step = math.hypot(delta[0], delta[1]) + abs(delta[2])
        if dmax <= p.final_correspondence and scale <= scale_floor and step < p.tolerance:
            converged = True
            break
        dmax = max(p.final_correspondence, dmax * p.shrink)
        scale = max(scale_floor, scale * p.shrink)
    pose = ScannerPose(float(t[0]), float(t[1]), math.atan2(R[1, 0], R[0, 0]))
    return _result(pose, lines, blobs, R, t, A_lines, A_blobs, it, converged, p)


def _normal_equations(lines: _Lines | None, blobs: _Blobs | None, R: FloatArray,
                      t: FloatArray, dmax: float, scale: float, p: RegistrationParams
                      ) -> tuple[FloatArray, FloatArray, int, FloatArray, FloatArray]:
    """``A``, ``g`` of the Gauss-Newton step ``A δ = −g``, the matches, and the lines' and
    blobs' parts of ``A`` (zero for a kind not matched)."""
    A = 1e-9 * np.eye(3)
    g = np.zeros(3)
    n_used = 0
    A_lines = A_blobs = np.zeros((3, 3))
    if lines is not None:
        A_lines, g_lines, n_lines = lines.terms(R, t, dmax, scale)
        A += A_lines
        g += g_lines
        n_used += n_lines
    if blobs is not None:
        A_blobs, g_blobs, n_blobs = blobs.terms(R, t, dmax, scale, p)
        A += A_blobs
        g += g_blobs
        n_used += n_blobs
    return A, g, n_used, A_lines, A_blobs


def _rms(r: FloatArray) -> float:
    return float(np.sqrt(np.mean(r**2))) if r.size else math.inf


def _result(pose: ScannerPose, lines: _Lines | None, blobs: _Blobs | None, R: FloatArray,
            t: FloatArray, A_lines: FloatArray, A_blobs: FloatArray, iterations: int,
            converged: bool, p: RegistrationParams) -> IcpResult:
    """How well the clouds agree at the final pose: RMS, overlap, matches, information."""
    line_r = lines.residuals(R, t, p) if lines is not None else None
    blob_d = blobs.distances(R, t, p) if blobs is not None else None
    matched_lines = int(line_r.size) if line_r is not None else 0
    matched_blobs = int(blob_d.size) if blob_d is not None else 0
    overlap = 0.0
    if lines is not None:
        overlap = matched_lines / min(lines.src.shape[0], lines.tgt.shape[0])
    # the lines' RMS says how well the surfaces agree; blob centres are only estimates
    # (beam-quantised bearings), so they give the RMS only when too few lines matched
    if line_r is not None and matched_lines >= p.min_points:
        rms = _rms(line_r)
    else:
        rms = _rms(next((r for r in (blob_d, line_r) if r is not None and r.size), np.zeros(0)))
    # information of the left increment: Hessians over the noise of each kind of match
    # (blob weights carry blob_weight, take it out again)
    rms_lines = _rms(line_r) if line_r is not None else math.inf
    rms_blobs = _rms(blob_d) if blob_d is not None else math.inf
    info = np.zeros((3, 3))
    if math.isfinite(rms_lines):
        info += A_lines / max(rms_lines, 0.005) ** 2
    if math.isfinite(rms_blobs) and p.blob_weight > 0:
        info += A_blobs / p.blob_weight / max(rms_blobs, 0.01) ** 2
    return IcpResult(pose, rms, overlap, matched_lines, matched_blobs, iterations, converged,
                     info)


def _as_cloud(c: Cloud | FloatArray) -> Cloud:
    if isinstance(c, Cloud):
        return c
    return Cloud(np.asarray(c, dtype=np.float64).reshape(-1, 2), np.zeros((0, 2)))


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


@dataclass(frozen=True, eq=False)
class _Lines:
    """Point-to-line matching of the source's line points to the target's."""

    src: FloatArray
    tgt: FloatArray
    tree: cKDTree
    normals: FloatArray

    @staticmethod
    def of(src: Cloud, tgt: Cloud, p: RegistrationParams) -> _Lines:
        tree = cKDTree(tgt.lines)
        return _Lines(src.lines, tgt.lines, tree, _normals(tgt.lines, tree, p.normal_neighbours))

    def terms(self, R: FloatArray, t: FloatArray, dmax: float, scale: float
              ) -> tuple[FloatArray, FloatArray, int]:
        """Gauss-Newton Hessian and gradient of the Cauchy-weighted residuals, and the matches."""
        moved = self.src @ R.T + t
        d, idx = self.tree.query(moved, distance_upper_bound=dmax)
        ok = np.isfinite(d)
        n = self.normals[idx[ok]]
        pts = moved[ok]
        r = np.einsum("ij,ij->i", n, pts - self.tgt[idx[ok]])
        J = np.column_stack((n[:, 0], n[:, 1], n[:, 1] * pts[:, 0] - n[:, 0] * pts[:, 1]))
        w = 1.0 / (1.0 + (r / scale) ** 2)
        hessian: FloatArray = J.T @ (J * w[:, None])
        gradient: FloatArray = J.T @ (w * r)
        return hessian, gradient, int(ok.sum())

    def residuals(self, R: FloatArray, t: FloatArray, p: RegistrationParams) -> FloatArray:
        """Point-to-line residuals within ``final_correspondence`` and ``line_distance``."""
        moved = self.src @ R.T + t
        d, idx = self.tree.query(moved, distance_upper_bound=p.final_correspondence)
        ok = np.isfinite(d)
        r = np.einsum("ij,ij->i", self.normals[idx[ok]], moved[ok] - self.tgt[idx[ok]])
        out: FloatArray = r[np.abs(r) <= p.line_distance]
        return out


@dataclass(frozen=True, eq=False)
class _Blobs:
    """Point-to-point matching of blob centres, each only within its group."""

    src: Cloud
    tgt: Cloud
    tree: cKDTree
    offsets: FloatArray

    @staticmethod
    def of(src: Cloud, tgt: Cloud) -> _Blobs:
        return _Blobs(src, tgt, cKDTree(tgt.blobs + tgt.group_offsets()), src.group_offsets())

    def terms(self, R: FloatArray, t: FloatArray, dmax: float, scale: float,
              p: RegistrationParams) -> tuple[FloatArray, FloatArray, int]:
        """Gauss-Newton Hessian and gradient of the weighted centre errors, and the matches."""
        moved_b = self.src.blobs @ R.T + t
        d, idx = self.tree.query(moved_b + self.offsets,
                                 distance_upper_bound=max(dmax, p.blob_distance))
        ok = np.isfinite(d)
        pts = moved_b[ok]
        q = self.tgt.blobs[idx[ok]]
        e = pts - q                                              # (k, 2)
        W = blob_weights(pts - t, q, p, self.src.bearing_sd, self.tgt.bearing_sd)
        m2 = np.einsum("ki,kij,kj->k", e, W, e) / p.blob_weight
        W = W / (1.0 + m2 / scale**2)[:, None, None]
        # J = [[1, 0, −y], [0, 1, x]] per blob
        J = np.zeros((pts.shape[0], 2, 3))
        J[:, 0, 0] = J[:, 1, 1] = 1.0
        J[:, 0, 2], J[:, 1, 2] = -pts[:, 1], pts[:, 0]
        WJ = np.einsum("kij,kjl->kil", W, J)
        hessian: FloatArray = np.einsum("kil,kim->lm", J, WJ)
        gradient: FloatArray = np.einsum("kil,ki->l", WJ, e)
        return hessian, gradient, int(ok.sum())

    def distances(self, R: FloatArray, t: FloatArray, p: RegistrationParams) -> FloatArray:
        """Centre distances of the matches within ``blob_distance``."""
        d, _ = self.tree.query(self.src.blobs @ R.T + t + self.offsets,
                               distance_upper_bound=p.blob_distance)
        out: FloatArray = d[np.isfinite(d)]
        return out


def blob_weights(src_ray: FloatArray, tgt: FloatArray, p: RegistrationParams,
                 src_bearing: float | None = None,
                 tgt_bearing: float | None = None) -> FloatArray:
    """(k, 2, 2) weight matrices of blob matches: ``blob_weight · 2σ_a² · C⁻¹``.

    Parameters
    ----------
    src_ray : (k, 2) ndarray
        Source blob centres relative to the source scanner, in the target frame.
    tgt : (k, 2) ndarray
        Matched target blob centres (target frame, scanner at the origin).
    p : RegistrationParams

    Notes
    -----
    Each centre's covariance is ``σ_a² u uᵀ + σ_l(r)² v vᵀ`` (``u`` its ray, ``v``
    across it, ``σ_l(r) = clip(blob_bearing_sd · r)``: the beams quantise the
    bearing); the match's is the sum of both plus ``σ_ρ² (u_s − u_t)(u_s −
    u_t)ᵀ`` — a leg of radius ``ρ + δ`` moves each centre by ``δ`` along its ray,
    so two scanners' centres differ by ``δ (u_t − u_s)`` whatever the pose.  The
    near scanner's precise bearing and both ranges thus count, and the
    quantised bearings and the unknown radius do not.  Normalised so that two
    isotropic ``blob_along_sd`` centres weigh ``blob_weight``.
    """
    def cov(x: FloatArray, bearing: float | None) -> tuple[FloatArray, FloatArray]:
        r = np.maximum(np.hypot(*x.T), 1e-9)
        u = x / r[:, None]
        v = np.stack((-u[:, 1], u[:, 0]), 1)
        sd = p.blob_bearing_sd if bearing is None else bearing
        lat = np.clip(sd * r, p.blob_lateral_min, p.blob_lateral_max)
        c = (p.blob_along_sd**2 * np.einsum("ki,kj->kij", u, u)
             + (lat**2)[:, None, None] * np.einsum("ki,kj->kij", v, v))
        return c, u
    cs, us = cov(src_ray, src_bearing)
    ct, ut = cov(tgt, tgt_bearing)
    d = us - ut
    c = cs + ct + p.blob_radius_sd**2 * np.einsum("ki,kj->kij", d, d)
    if not p.blob_covariance:
        c = np.broadcast_to(2.0 * p.blob_along_sd**2 * np.eye(2), c.shape)
    out: FloatArray = p.blob_weight * 2.0 * p.blob_along_sd**2 * np.linalg.inv(c)
    return out
