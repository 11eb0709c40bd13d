"""Registration: ICP + pose graph on a hand ray-cast hall; bad input; the register command."""

from __future__ import annotations

import math

import numpy as np
import pytest
from click.testing import CliRunner
from regsynth import hall, scanners_in_corners, scans

from crowdscan.cli import main
from crowdscan.errors import ConfigError, InputError
from crowdscan.geometry import relative
from crowdscan.io.bagwrite import write_recording
from crowdscan.io.scanners import load_scanners_toml, write_scanners_toml
from crowdscan.registration import (
    RegistrationParams,
    icp,
    pose_error,
    register,
    register_scans,
    split_cloud,
)
from crowdscan.types import Scan, Scanner, ScannerPose


@pytest.fixture(scope="module")
def recorded() -> tuple[list[Scanner], list[Scan]]:
    rng = np.random.default_rng(10)
    truth = scanners_in_corners()
    segs = hall()
    return truth, [s for sc in truth for s in scans(sc, segs, 15, rng)]


def _perturb(truth: list[Scanner], rng: np.random.Generator) -> list[Scanner]:
    out = [truth[0]]
    for sc in truth[1:]:
        ang = rng.uniform(0, 2 * np.pi)
        out.append(sc.with_pose(ScannerPose(sc.pose.x + 0.3 * math.cos(ang),
                                            sc.pose.y + 0.3 * math.sin(ang),
                                            sc.pose.yaw + math.radians(5) * rng.choice([-1, 1])),
                                "toml"))
    return out


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_registration_recovers_poses(recorded: tuple[list[Scanner], list[Scan]],
                                     seed: int) -> None:
    truth, all_scans = recorded
    initial = _perturb(truth, np.random.default_rng(seed))
    result = register_scans(initial, all_scans)
    assert result.anchor == 0
    for est, true in zip(result.scanners, truth, strict=True):
        exy, eyaw = pose_error(est.pose, true.pose)
        assert exy <= 0.02 and eyaw <= math.radians(0.2), (est.name, exy, math.degrees(eyaw))
        assert est.pose_source == "registration"
    assert result.scanners[0].pose == truth[0].pose
    accepted = [p for p in result.pairs if p.accepted]
    assert len(accepted) >= 3
    assert all(p.residual_xy < 0.05 for p in accepted)


def test_icp_exact_on_noise_free_points() -> None:
    # a U-shaped, well-constrained cloud: two walls
    t = np.linspace(0, 5, 200)
    pts = np.concatenate([np.stack((t, 0 * t), 1), np.stack((0 * t, t), 1),
                          np.stack((5 + 0 * t, t), 1)])
    move = ScannerPose(0.2, -0.1, math.radians(3))
    # source = pts seen from `move`: source = R^T (pts - t)
    c, s = math.cos(move.yaw), math.sin(move.yaw)
    src = (pts - [move.x, move.y]) @ np.array([[c, -s], [s, c]])
    res = icp(src, pts, ScannerPose())
    assert res.converged and res.rms < 1e-6 and res.overlap > 0.95 and res.matched_lines > 500
    exy, eyaw = pose_error(res.pose, move)
    assert exy < 1e-5 and eyaw < 1e-6


def test_too_small_overlap_is_refused() -> None:
    a = Scanner("/a", "a", -1.0, 0.01, 200, 0.05, 30.0, ScannerPose())
    b = Scanner("/b", "b", -1.0, 0.01, 200, 0.05, 30.0, ScannerPose(50.0, 0.0, 0.0))
    wall = np.full(200, 5.0)           # an arc of radius 5 around each scanner, 50 m apart
    other = np.full(200, 3.0)
    with pytest.raises(InputError, match=r"topic /b: cannot register: .*overlap too small"):
        register([a, b], {"/a": wall, "/b": other})
    with pytest.raises(InputError, match="no static points to register"):
        register([a, b], {"/a": wall})


def test_not_converging_is_refused(recorded: tuple[list[Scanner], list[Scan]]) -> None:
    truth, all_scans = recorded
    with pytest.raises(InputError, match="ICP did not converge in 2 iterations"):
        register_scans(_perturb(truth, np.random.default_rng(0)), all_scans,
                       RegistrationParams(iterations=2))
    with pytest.raises(InputError, match="too few scans to learn a background"):
        register_scans(truth, all_scans[:3])
    with pytest.raises(ConfigError, match=r"shrink = 0\.0"):
        RegistrationParams(shrink=0.0)


def test_single_scanner_and_relative_pose_identity() -> None:
    a = Scanner("/a", "a", -1.0, 0.01, 200, 0.05, 30.0, ScannerPose(1, 2, 3))
    res = register([a], {"/a": np.full(200, np.inf)})
    assert res.scanners[0].pose == a.pose and res.pairs == ()
    assert pose_error(relative(a.pose, a.pose), ScannerPose()) == (0.0, 0.0)


def test_register_command(tmp_path, recorded) -> None:  # type: ignore[no-untyped-def]
    truth, all_scans = recorded
    bag = tmp_path / "hall.mcap"
    write_recording(bag, truth, sorted(all_scans, key=lambda s: s.stamp_ns))
    initial = tmp_path / "initial.toml"
    write_scanners_toml(initial, _perturb(truth, np.random.default_rng(5)), "map")
    out = tmp_path / "registered.toml"
    res = CliRunner().invoke(main, ["register", str(bag), "--initial", str(initial),
                                    "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "/scan_0 ↔ /scan_1" in res.output and "resid" in res.output
    fixed, poses = load_scanners_toml(out)
    assert fixed == "map"
    for sc in truth:
        exy, eyaw = pose_error(poses[sc.name], sc.pose)
        assert exy <= 0.02 and eyaw <= math.radians(0.2)
    # pose file and recording disagree on the scanners
    bad = tmp_path / "bad.toml"
    write_scanners_toml(bad, truth[:3], "map")
    res = CliRunner().invoke(main, ["register", str(bag), "--initial", str(bad),
                                    "--out", str(tmp_path / "x.toml")])
    assert res.exit_code == 2
    assert "crowdscan: error:" in res.output and "/scan_3" in res.output
    assert not (tmp_path / "x.toml").exists()


def test_leg_centres_fitted_between_beams() -> None:
    # noise-free returns of a 5.5 cm leg in front of a far wall: the circle fit puts the
    # centre where it is, also when the leg sits off a beam (the mean of returns cannot)
    sc = Scanner("/a", "a", -math.pi / 2, math.radians(0.5), 361, 0.05, 30.0, ScannerPose())
    rho = RegistrationParams().blob_radius
    for centre in ([3.0, 0.013], [4.0, -0.6021], [2.5, 1.1037]):
        c = np.array(centre)
        d = np.stack((np.cos(sc.angles), np.sin(sc.angles)), 1)
        b = d @ c
        disc = b**2 - (c @ c - rho**2)
        r = np.where(disc > 0, b - np.sqrt(np.clip(disc, 0, None)), 20.0)
        blobs = split_cloud(r, sc).blobs
        assert blobs.shape == (1, 2)
        assert np.hypot(*(blobs[0] - c)) < 2e-3, (centre, blobs[0])
        off = split_cloud(r, sc, RegistrationParams(blob_fit=False)).blobs[0]
        assert np.hypot(*(off - c)) > np.hypot(*(blobs[0] - c))
