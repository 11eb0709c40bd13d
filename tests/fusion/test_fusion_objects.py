"""Fusion of scanners ([R] §6): cross-validation, extended objects, probabilities, N scanners."""

from __future__ import annotations

import numpy as np
import pytest
from fusion_scenes import frame_scans, lab_scanners

from crowdscan.errors import ConfigError
from crowdscan.fusion import FusionParams, fuse, objects_to_detections, segments_to_detections
from crowdscan.params import params_from_dict
from crowdscan.segmentation import FuzzyParams, ThresholdParams, segment_scan
from crowdscan.segmentation.threshold import segment_scan_threshold


def fused(people, n_scanners=2, seed=0, params=None, method="fuzzy"):
    params = FusionParams() if params is None else params
    scanners = lab_scanners(n_scanners)
    scans = frame_scans(scanners, people, seed=seed)
    if method == "fuzzy":
        segs = [segment_scan(s, FuzzyParams(), scanner_index=k) for k, s in enumerate(scans)]
    else:
        segs = [segment_scan_threshold(s, ThresholdParams(), scanner_index=k)
                for k, s in enumerate(scans)]
    return scanners, segs, fuse(segs, scanners, params)


def mass_near(result, xy, radius=0.25):
    return sum(o.probability for o in result.objects
               if np.hypot(*(o.center - np.asarray(xy))) < radius)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_one_person_seen_by_both(seed: int) -> None:
    _, _, r = fused([[4.0, 3.0]], seed=seed)
    assert r.count == pytest.approx(1.0, abs=0.05)
    assert r.single_view == 0 and len(r.pairs) >= 1
    assert set(r.pairs[:, 0]) == {0} and set(r.pairs[:, 2]) == {1}
    best = max(r.objects, key=lambda o: o.probability)
    # centre between bisector crossing and mean: within a few cm of the true centre
    assert np.hypot(*(best.center - [4.0, 3.0])) < 0.08
    assert 0.15 < best.axes[0] < 0.35 and 0.05 < best.axes[1] <= best.axes[0]
    for o in r.objects:  # every object names one segment of each scanner
        assert [k for k, _ in o.segments] == [0, 1]


def test_three_people_apart() -> None:
    people = [[2.0, 2.0], [5.0, 4.0], [6.0, 2.0]]
    for seed in range(3):
        _, _, r = fused(people, seed=seed)
        assert r.count == pytest.approx(3.0, abs=0.1)
        for xy in people:
            assert mass_near(r, xy) == pytest.approx(1.0, abs=0.1)


def test_occluded_person_kept_as_single_view() -> None:
    # (3.5, 3.5) stands right behind (3, 3) as seen from scanner 0 in the corner (0.15, 0.15)
    people = [[3.0, 3.0], [3.5, 3.5]]
    _, segs, r = fused(people)
    assert segs[0].count == pytest.approx(1.0, abs=0.05)  # scanner 0 sees one person
    assert r.count == pytest.approx(2.0, abs=0.1)
    assert r.single_view >= 1
    assert mass_near(r, people[1], 0.3) == pytest.approx(1.0, abs=0.1)
    # exactly [R] (no single-view objects): the hidden person cannot be fused
    _, _, r_plain = fused(people, params=FusionParams(single_view=False))
    assert r_plain.single_view == 0
    assert r_plain.count < r.count - 0.5


def test_three_scanners_merge_pairs() -> None:
    for seed in range(2):
        _, _, r3 = fused([[4.0, 3.0]], n_scanners=3, seed=seed)
        assert {int(k) for k in r3.pairs[:, 0]} | {int(k) for k in r3.pairs[:, 2]} == {0, 1, 2}
        assert r3.count == pytest.approx(1.0, abs=0.05)
        assert any(len({k for k, _ in o.segments}) == 3 for o in r3.objects)
    _, _, r4 = fused([[2.0, 2.0], [5.0, 4.0], [6.0, 2.0]], n_scanners=4)
    assert r4.count == pytest.approx(3.0, abs=0.15)


def test_one_scanner_and_empty_frames() -> None:
    scanners = lab_scanners(2)
    scans = frame_scans(scanners, [[4.0, 3.0]])
    seg = segment_scan(scans[0], FuzzyParams(), scanner_index=0)
    alone = fuse([seg], scanners, FusionParams())
    assert alone.count == pytest.approx(seg.count, abs=0.02)
    empty = frame_scans(scanners, np.zeros((0, 2)))
    segs = [segment_scan(s, FuzzyParams(), scanner_index=k) for k, s in enumerate(empty)]
    r = fuse(segs, scanners, FusionParams())
    assert r.count == 0.0 and len(r) == 0 and r.pairs.shape == (0, 4)
    assert len(objects_to_detections(r, 7)) == 0
    assert len(segments_to_detections(segs, scanners, 7)) == 0
    # a person that scanner 1 looks straight through is a false segment of scanner 0
    fake = segment_scan(scans[0], FuzzyParams(), scanner_index=0)
    r = fuse([fake, segs[1]], scanners, FusionParams())
    assert r.count == 0.0


def test_threshold_fusion_counts_objects() -> None:
    _, _, r = fused([[2.0, 2.0], [5.0, 4.0], [6.0, 2.0]], method="threshold")
    assert r.count == 3.0


def test_detections() -> None:
    scanners, segs, r = fused([[2.0, 2.0], [5.0, 4.0]])
    d = segments_to_detections(segs, scanners, 123, min_probability=0.05)
    want = sum(int((s.probability >= 0.05).sum()) for s in segs)
    assert len(d) == want and d.kind == "body" and d.stamp_ns == 123
    assert np.all((d.existence >= 0.05) & (d.existence <= 1.0))
    assert d.existence.sum() == pytest.approx(
        sum(s.probability[s.probability >= 0.05].sum() for s in segs))
    o = objects_to_detections(r, 123, min_probability=0.0)
    assert len(o) == len(r) and o.kind == "object"
    assert np.allclose(o.cov, np.transpose(o.cov, (0, 2, 1)))
    assert np.all(np.linalg.eigvalsh(o.cov) > 0)
    assert np.allclose(o.xy, [ob.center for ob in r.objects])


@pytest.mark.parametrize(("key", "value"), [
    ("tolerance", -0.1), ("min_probability", 2.0), ("length_min", 1.0), ("width_max", 0.0),
    ("delta_size", 0.0), ("max_center_shift", 0.0),
])
def test_bad_params(key: str, value: float) -> None:
    with pytest.raises(ConfigError, match=key):
        params_from_dict(FusionParams, {key: value}, "fusion")


def test_invariant_to_scanner_order_and_world_frame() -> None:
    import math

    from fusion_scenes import RES

    from crowdscan.types import Scan, Scanner, ScannerPose

    people = np.array([[2.0, 2.0], [3.0, 3.0], [3.5, 3.5], [5.0, 4.0], [4.4, 2.2]])
    scanners, segs, r = fused(people)
    swapped = fuse(segs[::-1], scanners, FusionParams())
    assert swapped.count == pytest.approx(r.count, abs=1e-9)
    # move the whole world (scanners and people) by a rigid transform: nothing changes
    yaw, t = 0.7, np.array([-3.0, 11.0])
    rot = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    moved = [Scanner(s.name, s.frame_id, s.angle_min, RES, s.n_beams, s.range_min, s.range_max,
                     ScannerPose(*(rot @ [s.pose.x, s.pose.y] + t), s.pose.yaw + yaw))
             for s in scanners]
    scans = [Scan(m, 0, seg.scan_ranges, 0) for m, seg in zip(moved, segs, strict=True)]
    segs2 = [segment_scan(s, FuzzyParams(), scanner_index=k) for k, s in enumerate(scans)]
    r2 = fuse(segs2, moved, FusionParams())
    assert r2.count == pytest.approx(r.count, abs=1e-9)
    assert np.allclose(r2.centers, r.centers @ rot.T + t, atol=1e-9)
    assert np.allclose(r2.axes, r.axes, atol=1e-9)
