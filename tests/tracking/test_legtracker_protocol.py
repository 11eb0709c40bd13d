"""leg_tracker's clear_mot.py protocol against hand-computed counts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crowdscan.errors import InputError
from crowdscan.evaluation.legtracker import FrameRows, clear_mot


def _rows(rows: list[tuple[int, int, float, float]]) -> FrameRows:
    a = np.array(rows, dtype=float).reshape(-1, 4)
    return FrameRows(a[:, 0].astype(np.int64), a[:, 1].astype(np.int64), a[:, 2:])


A, B = 1, 2
# people A at (0, 0) and B at (5, 0); tracks 10 … 13 (comments: the oracle per frame)
PEOPLE = _rows([
    (0, A, 0, 0), (0, B, 5, 0),      # 10-A valid (0.1), B missed, 12 FP
    (1, A, 0, 0), (1, B, 5, 0),      # 10-A kept, valid (0.2); 11-B new, valid (0.3)
    (2, A, 0, 0), (2, B, 5, 0),      # 10-B (0.1) and 11-A (0.5): two switches
    (3, A, 0, 0),                    # no track: A missed
    (4, A, 0, 0), (4, B, 5, 0),      # 10-B kept, valid (0.0); new 13 on A: a switch (0.3)
    (5, A, 0, 0),                    # 13-A kept (0.1) though 11 is nearer... 11 FP
    (6, B, 5, 0),                    # 10 exactly 0.75 m from B: no match; miss + FP
])
TRACKS = _rows([
    (0, 10, 0.1, 0), (0, 12, 9, 9),
    (1, 10, 0.2, 0), (1, 11, 5.3, 0),
    (2, 10, 4.9, 0), (2, 11, 0.5, 0),
    (4, 13, 0.3, 0), (4, 10, 5.0, 0),
    (5, 11, 0.05, 0), (5, 13, 0.1, 0),
    (6, 10, 5.75, 0),
])


def test_hand_computed_sequence() -> None:
    m = clear_mot(TRACKS, PEOPLE, 7)
    assert (m.valid, m.id_switches, m.misses, m.false_positives, m.objects, m.frames) == \
        (5, 3, 3, 3, 11, 7)
    assert m.valid + m.id_switches + m.misses == m.objects
    assert m.mota == pytest.approx(1 - 9 / 11)
    assert m.motp == pytest.approx((0.1 + 0.2 + 0.3 + 0.1 + 0.5 + 0.0 + 0.3 + 0.1) / 8)


def test_assignment_is_minimum_total_then_thresholded() -> None:
    # P1 (0, 0), P2 (1, 0); T1 at 0.6 / 0.4, T2 at 1.7 / 0.7: greedy nearest-first would
    # take T1-P2 and leave one match; the minimum total pairs T1-P1 and T2-P2
    people = _rows([(0, 1, 0, 0), (0, 2, 1, 0)])
    tracks = _rows([(0, 7, 0.6, 0), (0, 8, 1.7, 0)])
    m = clear_mot(tracks, people, 1)
    assert (m.valid, m.misses, m.false_positives) == (2, 0, 0)
    assert m.motp == pytest.approx(0.65)
    # not gated before the assignment (as clear_mot.py): T1 (0.1 m from P1, 0.9 from P2),
    # T2 (0.6 from P1, 1.6 from P2): the minimum total 0.9 + 0.6 takes T1-P2 (rejected,
    # ≥ 0.75) and T2-P1 — one match at 0.6, not T1-P1 at 0.1
    tracks = _rows([(0, 7, 0.1, 0), (0, 8, -0.6, 0)])
    m = clear_mot(tracks, people, 1)
    assert (m.valid, m.misses, m.false_positives) == (1, 1, 1)
    assert m.motp == pytest.approx(0.6)


def test_memory_outlives_absence() -> None:
    # 5-A, then A absent, then 6 on A: a switch (A's last match is 5); 5 back on A later:
    # also a switch (A's last match is now 6)
    people = _rows([(0, 1, 0, 0), (2, 1, 0, 0), (3, 1, 0, 0)])
    tracks = _rows([(0, 5, 0, 0), (2, 6, 0, 0), (3, 5, 0, 0)])
    m = clear_mot(tracks, people, 4)
    assert (m.valid, m.id_switches, m.misses, m.false_positives) == (1, 2, 0, 0)


def test_empty_and_bad_input() -> None:
    empty = _rows([])
    m = clear_mot(empty, empty, 3)
    assert (m.objects, m.frames) == (0, 3) and math.isnan(m.mota) and math.isnan(m.motp)
    assert m.as_dict()["mota"] is None
    with pytest.raises(InputError, match="frame index"):
        clear_mot(_rows([(5, 1, 0, 0)]), empty, 3)
    with pytest.raises(InputError, match="grouped"):
        _rows([(1, 1, 0, 0), (0, 1, 0, 0)])
    with pytest.raises(InputError, match="max_dist"):
        clear_mot(empty, empty, 1, max_dist=0.0)


def test_unseen_people_take_false_positives_one_each() -> None:
    # frame 0: FP 12 at (9, 9); frame 5: FP 11 beside A; frame 6: FP 10 at (5.75, 0)
    unseen = _rows([(0, 7, 9.2, 9), (0, 8, 9.3, 9),   # one unseen person takes 12
                    (5, 9, 0.0, 0.1),                  # 11 at (0.05, 0): taken
                    (6, 7, 7.0, 0)])                   # 1.25 m from 10: not
    m = clear_mot(TRACKS, PEOPLE, 7, unseen=unseen)
    plain = clear_mot(TRACKS, PEOPLE, 7)
    assert (m.valid, m.id_switches, m.misses, m.false_positives, m.mota) == \
        (plain.valid, plain.id_switches, plain.misses, plain.false_positives, plain.mota)
    assert m.on_unseen == 2
    assert m.mota_seen == pytest.approx(
        1 - (m.id_switches + m.misses + m.false_positives - 2) / m.objects)
    assert plain.on_unseen == 0 and math.isnan(plain.mota_seen)
    assert m.as_dict()["on_unseen"] == 2 and plain.as_dict()["mota_seen"] is None
    with pytest.raises(InputError, match="unseen people: frame index"):
        clear_mot(TRACKS, PEOPLE, 7, unseen=_rows([(7, 1, 0, 0)]))
