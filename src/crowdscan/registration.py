"""Registration of several scanners from their background scans ([C] §3, SPEC.md §2.3).

[C] keeps an overlap between scanners and finds their relative poses by
matching the background scans, from an initial guess given by hand, then
adjusts all poses together.  Here:

1. each scanner's static points are its reference background (the learned
   per-beam background range, a surface seen in 30 % of the scans, so people
   walking during the recording do not disturb it), split by
   :func:`split_cloud` into extended surfaces (walls, furniture) and small
   round *blobs* (legs of people who stood still, poles) replaced by their
   estimated centres (a fixed-radius circle fit to their returns) — two
   scanners see a leg from different sides, so only its centre is common;
2. :func:`register_scans` adds, per time slot, the stance feet of walking
   people seen by two scanners within ``sync_time``: in a room whose
   scanners share little static structure (the hall's adjacent sides share
   none) they are what links the scanners;
3. every pair is aligned by 2-D point-to-line ICP (:func:`icp`, scipy
   ``cKDTree``; blob centres point-to-point, within their time slot) from
   the relative pose of the initial guess, with a shrinking correspondence
   distance and robust scale so that large initial errors (tens of cm,
   several degrees) are pulled in first; a blob match is weighted by the
   inverse covariance of the two centres (beam-quantised bearing, unknown
   leg radius), so it counts in the directions the scanners measure well;
4. pairs with too little overlap, that did not converge, or that disagree
   with the others are dropped, and a least-squares pose graph over the
   rest (``scipy.optimize.least_squares``), each pair weighted by its ICP
   information, gives the poses, with the first scanner (the anchor) held
   at its initial pose so that the result stays in the initial file's fixed
   frame;
5. every pair's ICP is run again from the adjusted poses (pairs whose guess
   was outside the basin now converge) and the adjustment repeated.
"""
from __future__ import annotations

import dataclasses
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
from crowdscan.types import BoolArray, FloatArray, IntArray, Scan, Scanner, ScannerPose

REGISTRATION_BACKGROUND = ReferenceParams(support_fraction=0.3)


@dataclass(frozen=True)
class RegistrationParams:
    """Parameters of pairwise ICP and the pose adjustment.

    Parameters
    ----------
    max_correspondence : float
        Initial correspondence distance, metres (default 2.0): must exceed the
        initial guess's error at the far points (5° at 20 m is 1.7 m).
    final_correspondence : float
        Nearest-neighbour distance the schedule shrinks to, metres (default
        0.5).  Far walls are sampled sparsely (0.5° at 20 m is 17 cm, much more
        at grazing incidence), so the neighbour may lie well along the line;
        what must be small is the distance *to the line*:
    line_distance : float
        Largest point-to-line distance of a match that counts for the final
        overlap and RMS, metres (default 0.05); during the iterations it is
        the floor of the Cauchy weight's scale.  It also drops the matches of
        small objects seen from opposite sides (people who stood still in the
        learning window: a foot is ~10 cm wide).
    shrink : float
        Factor applied to the correspondence distance per iteration (default 0.8).
    iterations : int
        Most ICP iterations per pair (default 100).
    tolerance : float
        Convergence: pose update below this (metres, and radians × 1 m) at the
        final correspondence distance (default 1e-6).
    normal_neighbours : int
        Neighbours used to fit each target point's line normal (default 6).
    cluster_gap : float
        A range jump between neighbouring beams larger than this starts a new
        cluster, metres (default 0.2); see :func:`split_cloud`.
    blob_depth : float
        A blob's neighbouring beams must see at least this much farther
        (default 0.3 m).
    blob_extent : float
        Clusters at most this wide are blobs (default 0.25 m: a leg, a pole).
    blob_radius : float
        Assumed radius of a blob, to move its visible side to its centre
        (default 0.055 m, a leg).
    blob_distance : float
        Largest centre distance of a blob match that counts at the end
        (default 0.1 m).
    blob_weight : float
        Weight of two isotropic ``blob_along_sd`` centres matched, relative
        to one line point (default 0.5).  A line point has ~1 cm of range
        noise; a blob match, 2–5 cm and the same beams for a whole stance, so
        a small weight keeps the legs from bending what shared walls
        determine (yaw, across the walls).  Too small, and the line points
        that are not walls (a scanner housing against a wall, people standing
        at it) take over the along-wall direction.  Measured worst scanner
        error with 0.3 / 0.5 / 1 / 2: hall (10 s, seeds 1–12) 1.30 / 1.28 /
        1.77 / 1.66+ cm, corridor (10 s, seeds 1–3, before the per-scanner
        bearing sd, which brought 0.5 to 1.50 cm) 1.99 / 1.76 / 1.42 / 1.0 cm;
        with 0.05 the few stray line matches of the hall's leg-only pairs take
        over.
    min_blobs : int
        A pair without enough common lines still overlaps with this many
        matched blobs (default 6; the hall's scanners on adjacent sides share
        no wall at all, only the people who stood still).
    sync_time : float
        Moving legs of two scanners are matched when their scans are at most
        this far apart, seconds (default 0.02; a stance foot stands still,
        a swing foot's mismatch is cut by the robust weights).
    stance_distance : float
        A moving leg is used only when its centre moved at most this much
        since the same scanner's previous scan (default 0.01 m: stance feet).
    max_slots : int
        At most this many time slots of moving legs per pair (default 400).
    min_points : int
        Fewest matched line points for a pair to overlap by its lines
        (default 30).
    min_overlap : float
        Fewest fraction of the smaller cloud matched within
        ``final_correspondence`` and ``line_distance`` at convergence
        (default 0.1).
    max_rms : float
        Largest accepted point-to-line RMS of a pair, metres (default 0.05).
    max_blob_rms : float
        Largest accepted RMS of the blob-centre distances of a pair that
        overlaps by its blobs only, metres (default 0.08: far legs get one
        return each, and their centres scatter by about their radius across
        the ray).
    sigma_xy, sigma_yaw : float
        Nominal pair uncertainty in the pose graph (metres, radians; defaults
        0.01 and 0.002): the robust first adjustment and the outlier test
        weigh every accepted pair the same with them; the final adjustment
        (``use_information``) scales the information so that the strongest
        pair weighs like ``sigma_xy``.
    use_information : bool
        Weight the pairs of the final adjustment by their ICP information
        matrices (default True) instead of ``sigma_xy``/``sigma_yaw``.
    outlier_sigmas : float
        A pair further than this many sigmas from the robust adjustment is
        dropped as a wrong ICP minimum (default 5).
    blob_covariance : bool
        Weight each blob match by the inverse of its modelled covariance
        (default True; False = isotropic, ``blob_weight`` each), see
        :func:`_blob_weights`.
    blob_along_sd : float
        Standard deviation of a blob centre along its scanner's ray, metres
        (default 0.015: range noise plus the leg-radius spread).
    blob_bearing_sd : float
        Across the ray, the centre's standard deviation per metre of range
        (default 0.0025: a 0.5° beam spacing over √12), for clouds that do not
        carry their scanner's own (:func:`split_cloud` sets the scanner's
        angle increment over √12) …
    blob_lateral_min, blob_lateral_max : float
        … clipped to this interval, metres (defaults 0.005 and 0.032: beyond
        ~13 m a leg gets one return and its centre is anywhere within its
        radius, ρ/√3).
    blob_radius_sd : float
        Spread of real leg radii about ``blob_radius``, metres (default 0.009,
        4–7 cm): a wrong radius moves both centres along their rays, so the
        difference of two scanners' centres is uncertain along ``u_i − u_j``.
    blob_fit : bool
        Refine each blob centre by a fixed-radius circle fit to its returns
        (default True), see :func:`_fit_circles` …
    blob_fit_returns : int
        … if it has at most this many returns (default 4; with more, the
        mean of the returns is already between the beams, and the fixed
        radius of the fit, wrong by up to 1.5 cm, would bend the arc).
    blob_range_sd : float
        Range noise assumed by that fit, metres (default 0.01).
    second_pass : bool
        Run every pair's ICP again from the adjusted poses and adjust again
        (default True): a pair whose initial guess was outside its basin (two
        scanners 30 m apart with 10° of relative yaw error) is then registered
        too.
    """

    max_correspondence: float = 2.0
    final_correspondence: float = 0.5
    line_distance: float = 0.05
    shrink: float = 0.8
    iterations: int = 100
    tolerance: float = 1e-6
    normal_neighbours: int = 6
    cluster_gap: float = 0.2
    blob_extent: float = 0.25
    blob_radius: float = 0.055
    blob_depth: float = 0.3
    blob_distance: float = 0.1
    blob_weight: float = 0.5
    min_blobs: int = 6
    sync_time: float = 0.02
    stance_distance: float = 0.01
    max_slots: int = 400
    min_points: int = 30
    min_overlap: float = 0.1
    max_rms: float = 0.05
    max_blob_rms: float = 0.08
    sigma_xy: float = 0.01
    sigma_yaw: float = 0.002
    outlier_sigmas: float = 5.0
    use_information: bool = True
    blob_covariance: bool = True
    second_pass: bool = True
    blob_fit: bool = True
    blob_fit_returns: int = 4
    blob_range_sd: float = 0.01
    blob_along_sd: float = 0.015
    blob_bearing_sd: float = 0.0025
    blob_lateral_min: float = 0.005
    blob_lateral_max: float = 0.032
    blob_radius_sd: float = 0.009

    def __post_init__(self) -> None:
        check(self.max_correspondence >= self.final_correspondence > 0.0,
              f"max_correspondence = {self.max_correspondence} and final_correspondence = "
              f"{self.final_correspondence} must satisfy max >= final > 0")
        check(self.line_distance > 0.0, f"line_distance = {self.line_distance} must be > 0")
        check(0.0 < self.shrink <= 1.0, f"shrink = {self.shrink} must be in (0, 1]")
        check(self.iterations >= 1, f"iterations = {self.iterations} must be >= 1")
        check(self.tolerance > 0.0, f"tolerance = {self.tolerance} must be > 0")
        check(self.normal_neighbours >= 2,
              f"normal_neighbours = {self.normal_neighbours} must be >= 2")
        check(self.cluster_gap > 0.0 and self.blob_extent >= 0.0 and self.blob_radius >= 0.0
              and self.blob_depth >= 0.0,
              f"cluster_gap = {self.cluster_gap}, blob_extent = {self.blob_extent}, "
              f"blob_radius = {self.blob_radius}, blob_depth = {self.blob_depth}: must be "
              f"> 0, >= 0, >= 0, >= 0")
        check(self.blob_distance > 0.0 and self.blob_weight >= 0.0,
              f"blob_distance = {self.blob_distance} must be > 0 and blob_weight = "
              f"{self.blob_weight} >= 0")
        check(self.sync_time >= 0.0 and self.max_slots >= 1,
              f"sync_time = {self.sync_time} must be >= 0 and max_slots = {self.max_slots} >= 1")
        check(self.min_blobs >= 1, f"min_blobs = {self.min_blobs} must be >= 1")
        check(self.min_points >= 3, f"min_points = {self.min_points} must be >= 3")
        check(0.0 <= self.min_overlap <= 1.0,
              f"min_overlap = {self.min_overlap} must be in [0, 1]")
        check(self.max_rms > 0.0, f"max_rms = {self.max_rms} must be > 0")
        check(self.blob_fit_returns >= 1,
              f"blob_fit_returns = {self.blob_fit_returns} must be >= 1")
        check(self.max_blob_rms > 0.0, f"max_blob_rms = {self.max_blob_rms} must be > 0")
        check(self.outlier_sigmas > 0.0, f"outlier_sigmas = {self.outlier_sigmas} must be > 0")
        check(self.blob_along_sd > 0.0 and self.blob_bearing_sd >= 0.0
              and 0.0 < self.blob_lateral_min <= self.blob_lateral_max
              and self.blob_radius_sd >= 0.0 and self.blob_range_sd > 0.0,
              f"blob_along_sd = {self.blob_along_sd}, blob_bearing_sd = {self.blob_bearing_sd}, "
              f"blob_lateral_min = {self.blob_lateral_min}, blob_lateral_max = "
              f"{self.blob_lateral_max}, blob_radius_sd = {self.blob_radius_sd}, "
              f"blob_range_sd = {self.blob_range_sd}: must be > 0, >= 0, 0 < min <= max, "
              f">= 0, > 0")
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


@dataclass(frozen=True, eq=False)
class Cloud:
    """Static points of one scanner, split for matching (scanner frame).

    Parameters
    ----------
    lines : (N, 2) ndarray
        Points of extended surfaces (walls, furniture, pillars): matched
        point-to-line.
    blobs : (B, 2) ndarray
        Estimated centres of small round objects (legs of people who stood
        still, thin poles): matched point-to-point.  Two scanners see such an
        object from different sides, so its surface points would not match;
        its centre does.
    groups : (B,) ndarray of int64, optional
        A blob only matches blobs of the same group: group 0 = static, group
        ``k > 0`` = the legs seen in the ``k``-th time slot (moving people,
        seen by both scanners at about the same time).  Default all 0.
    bearing_sd : float, optional
        Standard deviation of a blob centre's bearing from beam quantisation,
        radians (the scanner's angle increment / √12); default
        ``RegistrationParams.blob_bearing_sd``.
    """

    lines: FloatArray
    blobs: FloatArray
    groups: IntArray | None = None
    bearing_sd: float | None = None

    def group_offsets(self) -> FloatArray:
        """(B, 2) far-apart offsets that keep the groups out of each other's reach."""
        g = np.zeros(self.blobs.shape[0]) if self.groups is None else self.groups
        out: FloatArray = np.stack((g * _GROUP_SPACING, np.zeros_like(g, dtype=np.float64)), 1)
        return out


_GROUP_SPACING = 1.0e5  # metres between blob groups in the KD-tree: never a neighbour


def split_cloud(background: FloatArray, scanner: Scanner,
                params: RegistrationParams | None = None,
                keep: BoolArray | None = None) -> Cloud:
    """Split a scanner's background into extended surfaces and small blobs.

    Parameters
    ----------
    background : (n_beams,) ndarray
        Per-beam static range (``+inf``/NaN = none), e.g.
        :meth:`ReferenceBackground.background`.
    scanner : Scanner
    params : RegistrationParams, optional
    keep : (n_beams,) ndarray of bool, optional
        For a live scan: only blobs all of whose beams are True (foreground)
        are returned, and no lines.

    Returns
    -------
    Cloud
        Runs of consecutive beams whose ranges differ by at most
        ``cluster_gap`` are clusters.  A cluster at most ``blob_extent`` wide
        whose two neighbouring beams both see at least ``blob_depth`` farther
        (or nothing) is a blob — a leg or pole standing in front of the scene
        — and becomes one centre: its mean pushed away from the scanner to
        the centre of a circle of radius ``blob_radius`` through its returns
        (the scanner sees the near side of a round object).
        Everything else is line points (far walls, sampled sparsely, stay
        lines because their neighbours are not behind them).
    """
    p = params if params is not None else RegistrationParams()
    r = np.asarray(background, dtype=np.float64)
    fin = np.isfinite(r)
    idx = np.flatnonzero(fin)
    if idx.size == 0:
        return Cloud(np.zeros((0, 2)), np.zeros((0, 2)))
    a = scanner.angles[idx]
    rr = r[idx]
    pts = np.stack((rr * np.cos(a), rr * np.sin(a)), axis=-1)
    # a run breaks at a missing beam or a range jump
    brk = (np.diff(idx) > 1) | (np.abs(np.diff(rr)) > p.cluster_gap)
    starts = np.concatenate(([0], np.flatnonzero(brk) + 1))
    ends = np.concatenate((starts[1:], [idx.size])) - 1
    lo = np.minimum.reduceat(pts, starts, axis=0)
    hi = np.maximum.reduceat(pts, starts, axis=0)
    extent = np.hypot(*(hi - lo).T)
    nearest = np.minimum.reduceat(rr, starts)
    far = np.where(np.isnan(r), np.inf, r)
    left_beam, right_beam = idx[starts] - 1, idx[ends] + 1
    left = np.where(left_beam >= 0, far[np.clip(left_beam, 0, r.size - 1)], np.inf)
    right = np.where(right_beam < r.size, far[np.clip(right_beam, 0, r.size - 1)], np.inf)
    blob = ((extent <= p.blob_extent) & (left > nearest + p.blob_depth)
            & (right > nearest + p.blob_depth))
    cluster = np.cumsum(np.concatenate(([False], brk)))
    size = ends - starts + 1
    mean = np.add.reduceat(pts, starts, axis=0) / size[:, None]
    norm = np.maximum(np.hypot(*mean.T), 1e-9)
    # a return at lateral offset l from the centre's ray lies sqrt(ρ² − l²) in front of
    # the centre: push each blob's mean by the mean of that over its returns (l measured
    # from the blob's mean ray); a lone return hit at a uniform offset: E = πρ/4
    rho = p.blob_radius
    across = np.stack((-mean[:, 1], mean[:, 0]), 1) / norm[:, None]
    lat = np.einsum("ij,ij->i", pts - mean[cluster], across[cluster])
    depth = np.sqrt(np.clip(rho**2 - lat**2, 0.0, None))
    push = np.add.reduceat(depth, starts) / size
    push = np.where(size == 1, math.pi * rho / 4.0, push)
    centres = mean * (1.0 + push / norm)[:, None]
    if keep is not None:
        kept = np.logical_and.reduceat(np.asarray(keep, dtype=np.bool_)[idx], starts)
        blob = blob & kept
    if p.blob_fit and (blob & (size <= p.blob_fit_returns)).any():
        # refine the blob centres by a fixed-radius circle fit to their returns: the
        # range profile places the centre between the beams (the mean of the returns
        # cannot), and its error changes from scan to scan with the range noise instead
        # of staying with the beams for the whole stance
        fit = blob & (size <= p.blob_fit_returns)
        mine = fit[cluster]
        sub_starts = np.concatenate(([0], np.cumsum(size[fit])[:-1]))
        centres = centres.copy()
        centres[fit] = _fit_circles(pts[mine], np.repeat(np.arange(int(fit.sum())), size[fit]),
                                    sub_starts, centres[fit], rho, p)
    bearing = abs(scanner.angle_increment) / math.sqrt(12.0)
    if keep is not None:
        return Cloud(np.zeros((0, 2)), centres[blob], bearing_sd=bearing)
    return Cloud(pts[~blob[cluster]], centres[blob], bearing_sd=bearing)


def _fit_circles(pts: FloatArray, cluster: IntArray, starts: IntArray, centres: FloatArray,
                 rho: float, p: RegistrationParams) -> FloatArray:
    """(B, 2) centres of circles of radius ``rho`` through each cluster's returns.

    Gauss-Newton on ``Σ (‖p_k − c‖ − ρ)² / σ_r²`` plus a prior on the offset from
    the initial ``centres`` (along the ray ``blob_along_sd``, across it
    ``blob_lateral_max``), so that a one-return cluster keeps its initial centre.

    Parameters
    ----------
    pts : (N, 2) ndarray
        Returns of the clusters, cluster after cluster.
    cluster : (N,) ndarray of int64
        Cluster of each return.
    starts : (B,) ndarray of int64
        First return of each cluster.
    centres : (B, 2) ndarray
        Initial centres (mean of the returns pushed back by the radius).
    rho : float
        Circle radius (``blob_radius``).
    p : RegistrationParams

    Notes
    -----
    Six Gauss-Newton steps in the (along-ray, across-ray) offset, vectorised
    over clusters with segment sums.  Two returns with different depths place
    the centre towards the nearer one (a sub-beam bearing); with 1 cm range
    noise this is noisy per scan but not stuck to the beams, so its error
    averages out over the scans of a stance foot, which the mean's does not.
    Not in [C] (§3 gives no details of the matching).
    """
    c0 = centres
    u = c0 / np.maximum(np.hypot(*c0.T), 1e-9)[:, None]
    v = np.stack((-u[:, 1], u[:, 0]), 1)
    wr = 1.0 / p.blob_range_sd**2
    pa, ps = 1.0 / p.blob_along_sd**2, 1.0 / p.blob_lateral_max**2
    c = c0.copy()
    for _ in range(6):
        d = pts - c[cluster]
        dist = np.maximum(np.hypot(*d.T), 1e-9)
        res = dist - rho
        gx, gy = -d[:, 0] / dist, -d[:, 1] / dist
        ja = gx * u[cluster, 0] + gy * u[cluster, 1]
        js = gx * v[cluster, 0] + gy * v[cluster, 1]
        off = c - c0
        oa = np.einsum("ij,ij->i", off, u)
        os_ = np.einsum("ij,ij->i", off, v)
        haa = np.add.reduceat(wr * ja * ja, starts) + pa
        has = np.add.reduceat(wr * ja * js, starts)
        hss = np.add.reduceat(wr * js * js, starts) + ps
        ga = np.add.reduceat(wr * ja * res, starts) + pa * oa
        gs = np.add.reduceat(wr * js * res, starts) + ps * os_
        det = haa * hss - has**2
        da = -(hss * ga - has * gs) / det
        ds = -(haa * gs - has * ga) / det
        c = c + da[:, None] * u + ds[:, None] * v
    return c


def _as_cloud(c: Cloud | FloatArray) -> Cloud:
    if isinstance(c, Cloud):
        return c
    return Cloud(np.asarray(c, dtype=np.float64).reshape(-1, 2), np.zeros((0, 2)))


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
    use_lines = src.lines.shape[0] >= 3 and tgt.lines.shape[0] >= 3
    use_blobs = src.blobs.shape[0] >= 1 and tgt.blobs.shape[0] >= 1
    if not (use_lines or use_blobs):
        return IcpResult(initial, math.inf, 0.0, 0, 0, 0, False)
    if use_lines:
        tree = cKDTree(tgt.lines)
        normals = _normals(tgt.lines, tree, p.normal_neighbours)
    if use_blobs:
        btree = cKDTree(tgt.blobs + tgt.group_offsets())
        src_off = src.group_offsets()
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
    A_lines = np.zeros((3, 3))
    A_blobs = np.zeros((3, 3))
    for it in range(1, p.iterations + 1):  # noqa: B007 - `it` is reported
        A = 1e-9 * np.eye(3)
        g = np.zeros(3)
        n_used = 0
        if use_lines:
            moved = src.lines @ R.T + t
            d, idx = tree.query(moved, distance_upper_bound=dmax)
            ok = np.isfinite(d)
            n = normals[idx[ok]]
            pts = moved[ok]
            r = np.einsum("ij,ij->i", n, pts - tgt.lines[idx[ok]])
            J = np.column_stack((n[:, 0], n[:, 1], n[:, 1] * pts[:, 0] - n[:, 0] * pts[:, 1]))
            w = 1.0 / (1.0 + (r / scale) ** 2)
            A_lines = J.T @ (J * w[:, None])
            A += A_lines
            g += J.T @ (w * r)
            n_used += int(ok.sum())
        if use_blobs:
            moved_b = src.blobs @ R.T + t
            d, idx = btree.query(moved_b + src_off,
                                 distance_upper_bound=max(dmax, p.blob_distance))
            ok = np.isfinite(d)
            pts = moved_b[ok]
            q = tgt.blobs[idx[ok]]
            e = pts - q                                              # (k, 2)
            W = _blob_weights(pts - t, q, p, src.bearing_sd, tgt.bearing_sd)
            m2 = np.einsum("ki,kij,kj->k", e, W, e) / p.blob_weight
            W = W / (1.0 + m2 / scale**2)[:, None, None]
            # J = [[1, 0, −y], [0, 1, x]] per blob
            J = np.zeros((pts.shape[0], 2, 3))
            J[:, 0, 0] = J[:, 1, 1] = 1.0
            J[:, 0, 2], J[:, 1, 2] = -pts[:, 1], pts[:, 0]
            WJ = np.einsum("kij,kjl->kil", W, J)
            A_blobs = np.einsum("kil,kim->lm", J, WJ)
            A += A_blobs
            g += np.einsum("kil,ki->l", WJ, e)
            n_used += int(ok.sum())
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
    residuals = []
    matched_lines = matched_blobs = 0
    overlap = 0.0
    if use_lines:
        moved = src.lines @ R.T + t
        d, idx = tree.query(moved, distance_upper_bound=p.final_correspondence)
        ok = np.isfinite(d)
        r = np.einsum("ij,ij->i", normals[idx[ok]], moved[ok] - tgt.lines[idx[ok]])
        r = r[np.abs(r) <= p.line_distance]
        matched_lines = int(r.size)
        residuals.append(r)
        overlap = matched_lines / min(src.lines.shape[0], tgt.lines.shape[0])
    if use_blobs:
        d, _ = btree.query(src.blobs @ R.T + t + src_off, distance_upper_bound=p.blob_distance)
        d = d[np.isfinite(d)]
        matched_blobs = int(d.size)
        residuals.append(d)
    # the lines' RMS says how well the surfaces agree; blob centres are only estimates
    # (beam-quantised bearings), so they give the RMS only when too few lines matched
    allr = residuals[0] if use_lines and matched_lines >= p.min_points else (
        next((r for r in residuals[::-1] if r.size), np.zeros(0)))
    rms = float(np.sqrt(np.mean(allr**2))) if allr.size else math.inf
    # information of the left increment: Hessians over the noise of each kind of match
    # (blob weights carry blob_weight, take it out again)
    rms_lines = float(np.sqrt(np.mean(residuals[0] ** 2))) if use_lines and residuals[0].size \
        else math.inf
    rms_blobs = float(np.sqrt(np.mean(residuals[-1] ** 2))) if use_blobs and residuals[-1].size \
        else math.inf
    info = np.zeros((3, 3))
    if math.isfinite(rms_lines):
        info += A_lines / max(rms_lines, 0.005) ** 2
    if math.isfinite(rms_blobs) and p.blob_weight > 0:
        info += A_blobs / p.blob_weight / max(rms_blobs, 0.01) ** 2
    return IcpResult(pose, rms, overlap, matched_lines, matched_blobs, it, converged, info)


def _blob_weights(src_ray: FloatArray, tgt: FloatArray, p: RegistrationParams,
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


def _with_moving(src: Cloud, tgt: Cloud, src_moving: Sequence[tuple[int, FloatArray]],
                 tgt_moving: Sequence[tuple[int, FloatArray]],
                 p: RegistrationParams) -> tuple[Cloud, Cloud]:
    """Add the moving legs of near-simultaneous scans, one blob group per time slot."""
    if not src_moving or not tgt_moving:
        return src, tgt
    t_tgt = np.array([st for st, _ in tgt_moving], dtype=np.int64)
    t_src = np.array([st for st, _ in src_moving], dtype=np.int64)
    k = np.clip(np.searchsorted(t_tgt, t_src), 1, t_tgt.size - 1) if t_tgt.size > 1 else (
        np.zeros(t_src.size, dtype=np.int64))
    if t_tgt.size > 1:
        k = np.where(np.abs(t_tgt[k - 1] - t_src) <= np.abs(t_tgt[k] - t_src), k - 1, k)
    close = np.abs(t_tgt[k] - t_src) <= p.sync_time * 1e9
    slots = np.flatnonzero(close)
    if slots.size > p.max_slots:
        slots = slots[np.linspace(0, slots.size - 1, p.max_slots).round().astype(np.int64)]
    sb, sg, tb, tg = [src.blobs], [_groups(src)], [tgt.blobs], [_groups(tgt)]
    for g, m in enumerate(slots.tolist(), start=1):
        a, b = src_moving[m][1], tgt_moving[int(k[m])][1]
        if len(a) and len(b):
            sb.append(a)
            sg.append(np.full(len(a), g, dtype=np.int64))
            tb.append(b)
            tg.append(np.full(len(b), g, dtype=np.int64))
    return (Cloud(src.lines, np.concatenate(sb), np.concatenate(sg), src.bearing_sd),
            Cloud(tgt.lines, np.concatenate(tb), np.concatenate(tg), tgt.bearing_sd))


def _groups(c: Cloud) -> IntArray:
    return np.zeros(c.blobs.shape[0], dtype=np.int64) if c.groups is None else c.groups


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
    moving: Mapping[str, Sequence[tuple[int, FloatArray]]] | None = None,
) -> Registration:
    """Register scanners from their static point clouds (and moving legs).

    Parameters
    ----------
    scanners : sequence of Scanner
        With their **initial** poses (the guess), in the fixed frame.
    clouds : mapping of str to (n_beams,) ndarray
        Scanner name → its per-beam static (background) ranges, ``+inf`` =
        none (split by :func:`split_cloud`).
    params : RegistrationParams, optional
    anchor : int
        Index of the scanner held fixed at its initial pose.
    moving : mapping of str to sequence of (stamp_ns, (k, 2) ndarray), optional
        Per scanner and scan, the centres of the moving legs it saw (scanner
        frame).  Two scanners' scans less than ``sync_time`` apart see the
        same legs; their centres are matched like static blobs, within that
        time slot only.  This links scanners that share no static structure
        (the hall's adjacent sides); [C] §3 integrates the moving points of
        all scanners the same way for tracking.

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
    split = {s.name: split_cloud(clouds[s.name], s, p) for s in scanners}
    clouds_of: dict[tuple[int, int], tuple[Cloud, Cloud]] = {}
    for i in range(n):
        for j in range(i + 1, n):
            src, tgt = split[scanners[j].name], split[scanners[i].name]
            if moving is not None:
                src, tgt = _with_moving(src, tgt, moving.get(scanners[j].name, ()),
                                        moving.get(scanners[i].name, ()), p)
            clouds_of[(i, j)] = (src, tgt)

    def run_pairs(poses: Sequence[ScannerPose]) -> list[PairResult]:
        out = []
        for (i, j), (src, tgt) in clouds_of.items():
            res = icp(src, tgt, relative(poses[i], poses[j]), p)
            reason = ""
            by_lines = res.matched_lines >= p.min_points and res.overlap >= p.min_overlap
            if not by_lines and res.matched_blobs < p.min_blobs:
                reason = (f"overlap too small ({res.matched_lines} matched points, "
                          f"{res.overlap:.1%} < min_overlap {p.min_overlap:.0%}; "
                          f"{res.matched_blobs} < min_blobs {p.min_blobs} matched blobs)")
            elif not res.converged:
                reason = f"ICP did not converge in {res.iterations} iterations"
            elif by_lines and res.rms > p.max_rms:
                reason = f"ICP RMS {res.rms:.3f} m > max_rms {p.max_rms} m"
            elif not by_lines and res.rms > p.max_blob_rms:
                reason = f"ICP RMS {res.rms:.3f} m of the blobs > max_blob_rms {p.max_blob_rms} m"
            out.append(PairResult(i, j, res.pose, res.rms, res.overlap, res.matched_lines,
                                  res.matched_blobs, res.iterations, res.converged,
                                  not reason, reason, information=res.information))
        return out

    # first pass from the initial guess; the second from the adjusted poses, so that a
    # pair too far off at first (opposite scanners 30 m apart with 10° of relative yaw
    # error: far points several metres off) is caught in the basin of the right minimum
    pairs = run_pairs([s.pose for s in scanners])
    final, pairs = _adjust(scanners, pairs, p, anchor)
    if p.second_pass:
        final, pairs = _adjust(scanners, run_pairs(final), p, anchor)
    out = tuple(s.with_pose(q, "registration") for s, q in zip(scanners, final, strict=True))
    return Registration(out, tuple(pairs), anchor)


def _adjust(scanners: Sequence[Scanner], pairs: list[PairResult], p: RegistrationParams,
            anchor: int) -> tuple[list[ScannerPose], list[PairResult]]:
    """Pose-graph adjustment over the accepted pairs (see :func:`register`, Notes)."""
    n = len(scanners)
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

    # each pair weighted by its ICP information, so that it counts in the directions its
    # matches constrain (walls across, legs along) and not in the others; normalised so
    # that the strongest pair weighs like sigma_xy
    roots: dict[tuple[int, int], FloatArray] = {}
    for pr in accepted:
        info = pr.information if pr.information is not None else np.zeros((3, 3))
        w, v = np.linalg.eigh(0.5 * (info + info.T))
        roots[(pr.i, pr.j)] = (v * np.sqrt(np.clip(w, 0.0, None))).T   # root.T @ root = info
    norm = max(max(float(np.abs(r).max()) for r in roots.values()), 1e-12)

    def weighted(v: FloatArray) -> FloatArray:
        out = np.empty(3 * len(accepted))
        for e, pr in enumerate(accepted):
            pred = relative(pose_of(v, pr.i), pose_of(v, pr.j))
            d = compose(pred, invert(pr.relative))
            delta = np.array([d.x, d.y, float(wrap_angle(d.yaw))])
            out[3 * e:3 * e + 3] = roots[(pr.i, pr.j)] @ delta / norm / p.sigma_xy
        return out

    # a pair that ICP locked into a wrong minimum (symmetric rooms) disagrees with the
    # others: solve with a robust loss and drop the worst pair while it is further than
    # outlier_sigmas from the solution (one at a time: one bad pair drags the others),
    # keeping every scanner linked to the anchor
    while True:
        sol = least_squares(residuals, x0, loss="cauchy", f_scale=3.0)
        if not sol.success or not np.all(np.isfinite(sol.x)):
            raise InputError(f"registration: the pose adjustment did not converge: "
                             f"{sol.message}")
        errs = []
        for e, pr in enumerate(accepted):
            exy, eyaw = _pose_error(pr.relative,
                                    relative(pose_of(sol.x, pr.i), pose_of(sol.x, pr.j)))
            errs.append((max(exy / p.sigma_xy, eyaw / p.sigma_yaw), e, exy, eyaw))
        dropped = False
        for score, e, exy, eyaw in sorted(errs, reverse=True):
            if score <= p.outlier_sigmas:
                break
            rest = [pr for k, pr in enumerate(accepted) if k != e]
            try:
                _check_connected(scanners, pairs, rest, anchor)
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
            break
    cost = weighted if p.use_information else residuals
    sol = least_squares(cost, sol.x)
    if not sol.success or not np.all(np.isfinite(sol.x)):
        raise InputError(f"registration: the pose adjustment did not converge: {sol.message}")
    final = [pose_of(sol.x, k) for k in range(n)]
    final = [q if k == anchor else ScannerPose(q.x, q.y, float(wrap_angle(q.yaw)))
             for k, q in enumerate(final)]
    done: list[PairResult] = []
    for pr in pairs:
        if pr.accepted:
            exy, eyaw = _pose_error(pr.relative, relative(final[pr.i], final[pr.j]))
            pr = dataclasses.replace(pr, residual_xy=exy, residual_yaw=eyaw)
        done.append(pr)
    return final, done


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
        so people walking through are filtered out, see :func:`background_ranges`).
    params : RegistrationParams, optional
    background : ReferenceParams, optional
        Background learning parameters (``learn_time`` is ignored: every scan
        is used).  Default :data:`REGISTRATION_BACKGROUND`: a surface must be
        seen in 30 % of the scans, so that the stance feet of walkers never
        enter the static points.
    anchor : int

    Raises
    ------
    InputError
        Too few scans to learn a background, and the errors of :func:`register`.
    """
    p = params if params is not None else RegistrationParams()
    scans = list(scans)
    model = ReferenceBackground(scanners, background if background is not None
                                else REGISTRATION_BACKGROUND)
    model.learn(scans)
    clouds: dict[str, FloatArray] = {}
    for s in scanners:
        if not model.ready(s.name):
            raise InputError(f"{where(topic=s.name)}too few scans to learn a background: 0")
        clouds[s.name] = model.background(s.name)
    by_name = {s.name: s for s in scanners}
    moving: dict[str, list[tuple[int, FloatArray]]] = {s.name: [] for s in scanners}
    previous: dict[str, FloatArray] = {}
    for scan in sorted(scans, key=lambda sc: sc.stamp_ns):
        name = scan.scanner.name
        fg = model.foreground(scan)
        blobs = split_cloud(scan.ranges, by_name[name], p, keep=fg).blobs
        before = previous.get(name)
        previous[name] = blobs
        if before is None or not len(blobs) or not len(before):
            continue
        # stance feet only: a leg whose centre stayed put since the scanner's previous
        # scan (a swing foot moves centimetres between two scans of two scanners)
        d, _ = cKDTree(before).query(blobs)
        still = blobs[d <= p.stance_distance]
        if len(still):
            moving[name].append((scan.stamp_ns, still))
    return register(scanners, clouds, p, anchor, moving)


def pose_error(estimate: ScannerPose, truth: ScannerPose) -> tuple[float, float]:
    """Translation (m) and absolute yaw (rad) error of ``estimate`` against ``truth``."""
    return math.hypot(estimate.x - truth.x, estimate.y - truth.y), abs(
        float(wrap_angle(estimate.yaw - truth.yaw)))


__all__ = [
    "Cloud",
    "IcpResult",
    "PairResult",
    "Registration",
    "RegistrationParams",
    "background_points",
    "icp",
    "pose_error",
    "register",
    "register_scans",
    "split_cloud",
]
