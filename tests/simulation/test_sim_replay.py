"""ETH/UCY readers and the replay: exact at the data's sample times, entries and exits."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crowdscan.errors import InputError
from crowdscan.io.trajectories import read_trajectories
from crowdscan.simulation import simulate
from crowdscan.simulation.replay import data_root, replay_motion, transform
from crowdscan.simulation.scene import FloorParams, PeopleParams, Scene, SensorParams

STUDENTS03 = data_root() / "trajectories" / "students03" / "obsmat.txt"
STUDENTS01 = data_root() / "trajectories" / "students01" / "students001.txt"
needs_data = pytest.mark.skipif(not STUDENTS03.is_file(), reason="shared data not present")


def _obsmat(path: Path, rows: list[tuple[float, ...]]) -> Path:
    path.write_text("\n".join("  ".join(f"{v:.6e}" for v in r) for r in rows) + "\n")
    return path


def _scene(people: PeopleParams) -> Scene:
    return Scene("t", "legs", FloorParams(-30, 30, -30, 30), (SensorParams(x=0, y=-31,
                 yaw_deg=90),), people=people)


def test_obsmat_columns_and_time(tmp_path: Path) -> None:
    rows = [(1, 7, 1.0, 0, 2.0, 0.5, 0, 0.1), (11, 7, 1.2, 0, 2.04, 0.5, 0, 0.1),
            (11, 8, -3.0, 0, 4.0, 0, 0, 0), (21, 8, -3.0, 0, 4.5, 0, 0, 1.2)]
    tr = read_trajectories(_obsmat(tmp_path / "obsmat.txt", rows))
    assert tr.person_id.tolist() == [7, 7, 8, 8]
    np.testing.assert_allclose(tr.time, [0.0, 0.4, 0.4, 0.8])
    np.testing.assert_allclose(tr.y, [2.0, 2.04, 4.0, 4.5])  # the 5th column, not z
    assert tr.peak_count() == 2


def test_students001_layout(tmp_path: Path) -> None:
    p = tmp_path / "students001.txt"
    p.write_text("0.0\t1.0\t11.2\t3.7\n10.0\t1.0\t11.4\t3.8\n10.0\t2.0\t1.0\t1.0\n")
    tr = read_trajectories(p)
    np.testing.assert_allclose(tr.time, [0.0, 0.4, 0.4])
    np.testing.assert_allclose(tr.y, [3.7, 3.8, 1.0])


@pytest.mark.parametrize(("text", "match"), [
    ("1 2 3\n", r"bad\.txt: line 1: 3 columns; expected 8"),
    ("1 2 3 4\n11 2 3\n", r"bad\.txt: line 2: 3 columns, expected 4"),
    ("1 2 3 4\n11 2 x 4\n", r"bad\.txt: line 2: not a number"),
    ("1 2 3 4\n11 2 nan 4\n", r"bad\.txt: line 2: non-finite"),
    ("1.5 2 3 4\n", r"bad\.txt: line 1: frame 1.5 is not an integer"),
    ("", r"bad\.txt: no trajectory rows"),
])
def test_bad_trajectory_files(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / "bad.txt"
    p.write_text(text)
    with pytest.raises(InputError, match=match):
        read_trajectories(p)


def test_missing_trajectory_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        read_trajectories(tmp_path / "nope.txt")


@needs_data
@pytest.mark.parametrize(("scale", "rot"), [(1.0, 0.0), (1.6, 30.0)])
def test_replay_passes_through_the_data_at_its_sample_times(scale: float, rot: float) -> None:
    tr = read_trajectories(STUDENTS03)
    people = PeopleParams(source="replay", file=str(STUDENTS03), scale=scale,
                          rotation_deg=rot, offset=(1.0, -2.0), start=20.0)
    t, x, y = transform(tr, people)
    sample_times = np.unique(t[(t >= 0) & (t <= 30)])
    m = replay_motion(_scene(people), sample_times, tr)
    checked = 0
    for col, pid in enumerate(m.ids.tolist()):
        rows = np.flatnonzero((tr.person_id == pid) & (t >= 0) & (t <= 30))
        gi = np.searchsorted(sample_times, t[rows])
        np.testing.assert_allclose(m.pos[gi, col, 0], x[rows], atol=1e-9)
        np.testing.assert_allclose(m.pos[gi, col, 1], y[rows], atol=1e-9)
        assert m.present[gi, col].all()
        checked += rows.size
    assert checked > 500
    # walking speed is preserved when time is stretched like space (students walk ~1 m/s)
    speed = np.hypot(m.vel[..., 0], m.vel[..., 1])[m.present]
    assert 0.3 < np.median(speed) < 1.6


@needs_data
def test_entries_and_exits_as_in_the_data() -> None:
    tr = read_trajectories(STUDENTS03)
    people = PeopleParams(source="replay", file=str(STUDENTS03))
    t, _, _ = transform(tr, people)
    times = np.arange(0.0, 60.0, 0.1)
    m = replay_motion(_scene(people), times, tr)
    for col, pid in enumerate(m.ids.tolist()[:40]):
        ts = t[tr.person_id == pid]
        expect = (times >= ts.min()) & (times <= ts.max())
        assert (m.present[:, col] == expect).all()
    # nobody present before the data starts or after it ends
    counts = m.present.sum(axis=1)
    assert counts.max() <= tr.peak_count() + 2


@needs_data
def test_hall_preset_peak_count_and_students01() -> None:
    sim = simulate("hall", duration=3.0, seed=0)
    per_frame = [s.stop - s.start for _, s in sim.gt.frames()]
    assert 40 <= max(per_frame) <= 62
    tr = read_trajectories(STUDENTS01)
    assert tr.peak_count() > 50


@needs_data
def test_loop_repeats_the_data_with_new_ids() -> None:
    tr = read_trajectories(STUDENTS03)
    people = PeopleParams(source="replay", file=str(STUDENTS03), loop=True)
    span = tr.time.max() - tr.time.min() + 0.4
    times = np.array([10.0, 10.0 + span])
    m = replay_motion(_scene(people), times, tr)
    first = m.ids[m.present[0]]
    second = m.ids[m.present[1]]
    assert (second == first + 1000).all() and first.size > 5
    np.testing.assert_allclose(m.pos[1, m.present[1]], m.pos[0, m.present[0]], atol=1e-9)
