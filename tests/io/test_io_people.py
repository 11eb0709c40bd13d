"""leg_tracker labels in a recording, and ``crowdscan evaluate --protocol leg_tracker``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from ros1_helpers import person_msg, scan_msg, store, write_ros1

from crowdscan.app import evaluate_leg_tracker
from crowdscan.cli import main
from crowdscan.errors import InputError
from crowdscan.io.people import read_people_truth
from crowdscan.io.results import TrackTable, write_tracks_csv
from crowdscan.io.rosbag import open_recording

S = 10**9
# header stamps run 100 s ahead of the receive times: frames must follow the scans'
# order in the bag, the tracks the stamps
OFFSET = 100 * S


def _bag(path: Path) -> Path:
    ts = store()
    msgs = [("/scan", S + k * S // 10, scan_msg(ts, OFFSET + S + k * S // 10, [2.0] * 10))
            for k in range(4)]
    msgs += [("/ground_truth_people_tracks", t, person_msg(ts, 7, x, 0.5)) for t, x in
             ((S - S // 20, 9.0),              # before the first scan: dropped
              (S + S // 20, 1.0),              # frame 0
              (S + 3 * S // 20, 1.1),          # frame 1 (frame 2: no label)
              (S + 7 * S // 20, 1.3))]         # after the last scan: frame 3
    return write_ros1(path / "labels.bag", msgs)


def _tracks(path: Path, rows: list[tuple[int, int, float, float]]) -> Path:
    a = np.array(rows, dtype=float)
    z = np.zeros(len(rows))
    table = TrackTable(a[:, 0].astype(np.int64), a[:, 1].astype(np.int64), a[:, 2], a[:, 3],
                       z, z, z + 1)
    out = path / "tracks.csv"
    write_tracks_csv(out, table)
    return out


def test_labels_follow_their_scan(tmp_path: Path) -> None:
    with open_recording(_bag(tmp_path)) as rec:
        truth = read_people_truth(rec)
    assert truth.frame.tolist() == [0, 1, 3]
    assert truth.person_id.tolist() == [7, 7, 7]
    assert truth.xy[:, 0].tolist() == pytest.approx([1.0, 1.1, 1.3])
    assert (truth.stamp_ns - truth.bag_ns).tolist() == [OFFSET] * 4


def test_protocol_on_a_recording(tmp_path: Path) -> None:
    bag = _bag(tmp_path)
    t0 = OFFSET + S
    # frame 0: 1 on the person (0.1 m); frame 1: 1 on (0.2 m); frame 2: no label, 1 is a
    # false positive; frame 3: 2 takes over (a switch, 0.0 m) and 1 drifts away (FP)
    tracks = _tracks(tmp_path, [(t0, 1, 1.1, 0.5), (t0 + S // 10, 1, 1.3, 0.5),
                                (t0 + 2 * S // 10, 1, 1.2, 0.5), (t0 + 3 * S // 10, 1, 3.0, 0.5),
                                (t0 + 3 * S // 10, 2, 1.3, 0.5)])
    m = evaluate_leg_tracker(bag, tracks)
    assert (m.valid, m.id_switches, m.misses, m.false_positives, m.objects, m.frames) == \
        (2, 1, 0, 2, 3, 4)
    assert m.motp == pytest.approx(0.1)
    for args in ([str(tracks), str(bag)], [str(bag), str(tracks)]):
        result = CliRunner().invoke(main, ["evaluate", "--protocol", "leg_tracker", *args,
                                           "--json"])
        assert result.exit_code == 0, result.output
        assert json.loads(result.stdout)["id_switches"] == 1


def test_protocol_bad_input(tmp_path: Path) -> None:
    bag = _bag(tmp_path)
    far = _tracks(tmp_path, [(OFFSET + 5 * S, 1, 1.0, 0.5)])
    with pytest.raises(InputError, match="another recording"):
        evaluate_leg_tracker(bag, far)
    with pytest.raises(InputError, match="/people: not in the recording"):
        evaluate_leg_tracker(bag, far, gt_topic="/people")
    result = CliRunner().invoke(main, ["evaluate", "--protocol", "leg_tracker", str(far),
                                       str(bag), "--start", "3"])
    assert result.exit_code == 2 and "--start" in result.output
    result = CliRunner().invoke(main, ["evaluate", str(far), str(bag), "--topic", "/scan"])
    assert result.exit_code == 2 and "for --protocol leg_tracker only" in result.output
