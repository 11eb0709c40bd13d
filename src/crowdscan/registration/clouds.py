"""The static points of a scanner, split for matching: extended surfaces and blob centres.

A scanner's static points (its reference background) are split into runs of
neighbouring beams: small round runs standing in front of the scene are
*blobs* — legs of people who stood still, poles — replaced by their estimated
centres (two scanners see a leg from different sides, so only its centre is
common); everything else is *line* points, matched point-to-line.  The
stance feet of walking people seen by two scanners at about the same time
join as blobs of their own time slot (:func:`with_moving_legs`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from crowdscan.registration.params import RegistrationParams
from crowdscan.types import BoolArray, FloatArray, IntArray, Scanner

GROUP_SPACING = 1.0e5
"""Metres between blob groups in the KD-tree: never a neighbour."""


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
        out: FloatArray = np.stack((g * GROUP_SPACING, np.zeros_like(g, dtype=np.float64)), 1)
        return out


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
    p = params if params is not None else RegistrationParams()
    r = np.asarray(background, dtype=np.float64)
    idx = np.flatnonzero(np.isfinite(r))
    if idx.size == 0:
        return Cloud(np.zeros((0, 2)), np.zeros((0, 2)))
    a = scanner.angles[idx]
    rr = r[idx]
    pts = np.stack((rr * np.cos(a), rr * np.sin(a)), axis=-1)
    starts, cluster, size, blob = _clusters(r, idx, rr, pts, p)
    centres = _pushed_centres(pts, starts, cluster, size, p.blob_radius)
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
        centres[fit] = fit_circles(pts[mine], np.repeat(np.arange(int(fit.sum())), size[fit]),
                                   sub_starts, centres[fit], p.blob_radius, p)
    bearing = abs(scanner.angle_increment) / math.sqrt(12.0)
    if keep is not None:
        return Cloud(np.zeros((0, 2)), centres[blob], bearing_sd=bearing)
    return Cloud(pts[~blob[cluster]], centres[blob], bearing_sd=bearing)


def _clusters(r: FloatArray, idx: IntArray, rr: FloatArray, pts: FloatArray,
              p: RegistrationParams) -> tuple[IntArray, IntArray, IntArray, BoolArray]:
    """The runs of :func:`split_cloud` and which of them are blobs.

    Returns each run's first return, the run of every return, each run's size
    and whether it is a blob (at most ``blob_extent`` wide, both neighbouring
    beams at least ``blob_depth`` farther or empty).
    """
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
    return starts, cluster, size, blob


def _pushed_centres(pts: FloatArray, starts: IntArray, cluster: IntArray, size: IntArray,
                    rho: float) -> FloatArray:
    """(runs, 2) each run's mean, pushed away from the scanner to a radius-``rho`` centre."""
    mean = np.add.reduceat(pts, starts, axis=0) / size[:, None]
    norm = np.maximum(np.hypot(*mean.T), 1e-9)
    # a return at lateral offset l from the centre's ray lies sqrt(ρ² − l²) in front of
    # the centre: push each blob's mean by the mean of that over its returns (l measured
    # from the blob's mean ray); a lone return hit at a uniform offset: E = πρ/4
    across = np.stack((-mean[:, 1], mean[:, 0]), 1) / norm[:, None]
    lat = np.einsum("ij,ij->i", pts - mean[cluster], across[cluster])
    depth = np.sqrt(np.clip(rho**2 - lat**2, 0.0, None))
    push = np.add.reduceat(depth, starts) / size
    push = np.where(size == 1, math.pi * rho / 4.0, push)
    out: FloatArray = mean * (1.0 + push / norm)[:, None]
    return out


def fit_circles(pts: FloatArray, cluster: IntArray, starts: IntArray, centres: FloatArray,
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


def with_moving_legs(src: Cloud, tgt: Cloud, src_moving: Sequence[tuple[int, FloatArray]],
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
    sb, sg, tb, tg = [src.blobs], [_group_of(src)], [tgt.blobs], [_group_of(tgt)]
    for g, m in enumerate(slots.tolist(), start=1):
        a, b = src_moving[m][1], tgt_moving[int(k[m])][1]
        if len(a) and len(b):
            sb.append(a)
            sg.append(np.full(len(a), g, dtype=np.int64))
            tb.append(b)
            tg.append(np.full(len(b), g, dtype=np.int64))
    return (Cloud(src.lines, np.concatenate(sb), np.concatenate(sg), src.bearing_sd),
            Cloud(tgt.lines, np.concatenate(tb), np.concatenate(tg), tgt.bearing_sd))


def _group_of(c: Cloud) -> IntArray:
    """The blob groups of ``c`` (all 0 when it has none)."""
    return np.zeros(c.blobs.shape[0], dtype=np.int64) if c.groups is None else c.groups

