"""Register scanners: every pair's ICP, the pose graph, and a second pass from its poses."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from scipy.spatial import cKDTree

from crowdscan.background.reference import ReferenceBackground, ReferenceParams
from crowdscan.errors import InputError, where
from crowdscan.geometry import relative, wrap_angle
from crowdscan.registration.clouds import Cloud, split_cloud, with_moving_legs
from crowdscan.registration.icp import IcpResult, icp
from crowdscan.registration.params import RegistrationParams
from crowdscan.registration.posegraph import PairResult, adjust_poses
from crowdscan.types import FloatArray, Scan, Scanner, ScannerPose

REGISTRATION_BACKGROUND = ReferenceParams(support_fraction=0.3)
"""The background :func:`register_scans` learns: a surface seen in 30 % of the scans."""


@dataclass(frozen=True)
class Registration:
    """All poses and the per-pair evidence."""

    scanners: tuple[Scanner, ...]
    pairs: tuple[PairResult, ...]
    anchor: int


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
    Every pair's ICP from the initial guess, the pose graph
    (:func:`~crowdscan.registration.posegraph.adjust_poses`, SPEC.md §2.3),
    then (``second_pass``) every pair's ICP again from the adjusted poses and
    the pose graph again.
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
    clouds_of = _pair_clouds(scanners, clouds, moving, p)
    # first pass from the initial guess; the second from the adjusted poses, so that a
    # pair too far off at first (opposite scanners 30 m apart with 10° of relative yaw
    # error: far points several metres off) is caught in the basin of the right minimum
    pairs = _run_pairs(clouds_of, [s.pose for s in scanners], p)
    final, pairs = adjust_poses(scanners, pairs, p, anchor)
    if p.second_pass:
        final, pairs = adjust_poses(scanners, _run_pairs(clouds_of, final, p), p, anchor)
    out = tuple(s.with_pose(q, "registration") for s, q in zip(scanners, final, strict=True))
    return Registration(out, tuple(pairs), anchor)


def _pair_clouds(scanners: Sequence[Scanner], clouds: Mapping[str, FloatArray],
                 moving: Mapping[str, Sequence[tuple[int, FloatArray]]] | None,
                 p: RegistrationParams) -> dict[tuple[int, int], tuple[Cloud, Cloud]]:
    """Per pair ``(i, j)``, ``i < j``: the source (``j``'s) and target (``i``'s) cloud."""
    split = {s.name: split_cloud(clouds[s.name], s, p) for s in scanners}
    clouds_of: dict[tuple[int, int], tuple[Cloud, Cloud]] = {}
    for i in range(len(scanners)):
        for j in range(i + 1, len(scanners)):
            src, tgt = split[scanners[j].name], split[scanners[i].name]
            if moving is not None:
                src, tgt = with_moving_legs(src, tgt, moving.get(scanners[j].name, ()),
                                            moving.get(scanners[i].name, ()), p)
            clouds_of[(i, j)] = (src, tgt)
    return clouds_of


def _run_pairs(clouds_of: Mapping[tuple[int, int], tuple[Cloud, Cloud]],
               poses: Sequence[ScannerPose], p: RegistrationParams) -> list[PairResult]:
    """Every pair's ICP from the relative pose of ``poses``, accepted or not (and why)."""
    out = []
    for (i, j), (src, tgt) in clouds_of.items():
        res = icp(src, tgt, relative(poses[i], poses[j]), p)
        reason = _rejection(res, p)
        out.append(PairResult(i, j, res.pose, res.rms, res.overlap, res.matched_lines,
                              res.matched_blobs, res.iterations, res.converged,
                              not reason, reason, information=res.information))
    return out


def _rejection(res: IcpResult, p: RegistrationParams) -> str:
    """Why a pair's ICP result is not accepted ("" when it is)."""
    by_lines = res.matched_lines >= p.min_points and res.overlap >= p.min_overlap
    if not by_lines and res.matched_blobs < p.min_blobs:
        return (f"overlap too small ({res.matched_lines} matched points, "
                f"{res.overlap:.1%} < min_overlap {p.min_overlap:.0%}; "
                f"{res.matched_blobs} < min_blobs {p.min_blobs} matched blobs)")
    if not res.converged:
        return f"ICP did not converge in {res.iterations} iterations"
    if by_lines and res.rms > p.max_rms:
        return f"ICP RMS {res.rms:.3f} m > max_rms {p.max_rms} m"
    if not by_lines and res.rms > p.max_blob_rms:
        return f"ICP RMS {res.rms:.3f} m of the blobs > max_blob_rms {p.max_blob_rms} m"
    return ""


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
        so people walking through are filtered out, see :class:`ReferenceBackground`).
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
    return register(scanners, clouds, p, anchor, _stance_feet(model, scanners, scans, p))


def _stance_feet(model: ReferenceBackground, scanners: Sequence[Scanner], scans: list[Scan],
                 p: RegistrationParams) -> dict[str, list[tuple[int, FloatArray]]]:
    """Per scanner and scan, the foreground blobs that stayed put since its previous scan.

    Stance feet only: a leg whose centre stayed within ``stance_distance`` (a
    swing foot moves centimetres between two scans of two scanners).
    """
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
        d, _ = cKDTree(before).query(blobs)
        still = blobs[d <= p.stance_distance]
        if len(still):
            moving[name].append((scan.stamp_ns, still))
    return moving


def pose_error(estimate: ScannerPose, truth: ScannerPose) -> tuple[float, float]:
    """Translation (m) and absolute yaw (rad) error of ``estimate`` against ``truth``."""
    return math.hypot(estimate.x - truth.x, estimate.y - truth.y), abs(
        float(wrap_angle(estimate.yaw - truth.yaw)))
