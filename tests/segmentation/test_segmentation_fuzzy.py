"""Oracles for Reuter's fuzzy segmentation (SPEC §3.2–§3.6)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crowdscan.errors import ConfigError
from crowdscan.params import params_from_dict
from crowdscan.segmentation import (
    FuzzyParams,
    connectedness,
    fuzzy_segmentation,
    path_strength,
    pedestrian_probability,
    spline_sigmoid,
)
from crowdscan.segmentation.fuzzy import node_widths

RES = math.radians(0.25)


def reference(mu: np.ndarray, pp_of, lo: int, hi: int, anc: float, out: list):
    """Plain recursion of [R] eq. 11, 19, 20 on returns lo..hi (inclusive)."""
    links = mu[lo:hi]
    s = float(links.min()) if links.size else 1.0
    pp = pp_of(lo, hi)
    out.append((lo, hi + 1, s, pp * s * anc))
    if hi == lo:
        return 1.0, pp
    k = lo + int(np.argmin(links))  # first of ties
    n1, p1 = reference(mu, pp_of, lo, k, anc * (1 - s), out)
    n2, p2 = reference(mu, pp_of, k + 1, hi, anc * (1 - s), out)
    return s + (1 - s) * (n1 + n2), s * pp + (1 - s) * (p1 + p2)


def run_equal_links(s: float, length: int) -> float:
    # a path whose links all have strength s: ranges jump so that μ_r = s exactly
    params = FuzzyParams(c=1.0)
    mu = np.full(length - 1, s)
    seg = fuzzy_from_mu(mu, params)
    return seg.n_segments[0]


def fuzzy_from_mu(mu: np.ndarray, params: FuzzyParams):
    """Segment returns whose connectedness is exactly ``mu`` (via monkeypatching-free trick)."""
    from crowdscan.segmentation import fuzzy

    original = fuzzy.connectedness
    fuzzy.connectedness = lambda *a, **k: np.asarray(mu, dtype=float)  # type: ignore[assignment]
    try:
        L = len(mu) + 1
        return fuzzy.fuzzy_segmentation(np.full(L, 3.0), np.arange(L) * RES, RES, params)
    finally:
        fuzzy.connectedness = original


@pytest.mark.parametrize("s", [0.9, 0.5, 0.2, 0.05, 1e-3])
@pytest.mark.parametrize("length", [1, 2, 3, 7, 20])
def test_equal_links_closed_form(s: float, length: int) -> None:
    want = (1 - (1 - s) ** length) / s  # [R] eq. 13
    assert run_equal_links(s, length) == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize("s", [0.3, 0.02])
def test_deep_chain(s: float) -> None:
    # 150 equal links: a chain 149 levels deep (the all-descendants code path)
    seg = fuzzy_from_mu(np.full(149, s), FuzzyParams())
    assert seg.n_segments[0] == pytest.approx((1 - (1 - s) ** 150) / s, rel=1e-9)
    assert seg.probability.sum() == pytest.approx(seg.count, rel=1e-9, abs=1e-12)
    assert len(seg) == 299 and seg.parent[1] == 0


def test_limits_of_n() -> None:
    assert run_equal_links(0.3, 1) == 1.0
    assert run_equal_links(1e-9, 12) == pytest.approx(12, rel=1e-6)
    seg = fuzzy_from_mu(np.zeros(9), FuzzyParams())  # all links zero: every return separate
    assert seg.n_segments[0] == pytest.approx(10.0)


def test_sigmoid_values() -> None:
    for alpha, delta in [(0.15, 0.1), (1.0, 0.5), (0.0, 0.01)]:
        assert spline_sigmoid(alpha, alpha, delta) == 0.5
        assert spline_sigmoid(alpha - delta, alpha, delta) == 0.0
        assert spline_sigmoid(alpha + delta, alpha, delta) == 1.0
        assert spline_sigmoid(alpha - 0.5 * delta, alpha, delta) == pytest.approx(0.125)
        assert spline_sigmoid(alpha + 0.5 * delta, alpha, delta) == pytest.approx(0.875)
    x = np.linspace(-1, 2, 301)
    assert np.all(np.diff(spline_sigmoid(x, 0.5, 0.3)) >= 0)


def test_connectedness_adjacent_equal_range_is_one() -> None:
    p = FuzzyParams()
    angles = np.deg2rad(-55 + 0.25 * np.arange(400))
    mu = connectedness(np.full(400, 4.2), angles, RES, p)
    assert np.all(mu == 1.0)
    # one missing beam: μ_φ = c; a jump of α: μ_r = 0.5
    mu = connectedness([3.0, 3.0, 3.0 + p.alpha], [0, 2 * RES, 3 * RES], RES, p)
    assert mu == pytest.approx([p.c, 0.5])
    assert path_strength(mu) == pytest.approx(min(p.c, 0.5))
    assert path_strength([]) == 1.0


def test_pedestrian_probability() -> None:
    p = FuzzyParams()
    w = np.array([0.0, p.l_min, 0.45, p.l_max, 2.0])
    got = pedestrian_probability(w, p.l_min, p.l_max, p.delta_l)
    assert got == pytest.approx([0.0, 0.5, 1.0, 0.5, 0.0])


def random_scan(rng: np.random.Generator, L: int):
    beams = np.sort(rng.choice(np.arange(3 * L + 2), size=L, replace=False))
    ranges = np.round(3 + np.cumsum(rng.choice([0, 0, 0.01, -0.02, 0.12, -0.3, 0.18], L)), 3)
    return beams, np.abs(ranges) + 0.5


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 60),
       st.floats(0.0, 1.0), st.floats(0.0, 0.3), st.floats(0.01, 0.3))
def test_against_plain_recursion(seed: int, L: int, c: float, alpha: float, delta: float) -> None:
    rng = np.random.default_rng(seed)
    beams, ranges = random_scan(rng, L)
    p = FuzzyParams(c=c, alpha=alpha, delta=delta, l_min=0.05, l_max=0.4, delta_l=0.05)
    angles = beams * RES
    seg = fuzzy_segmentation(ranges, angles, RES, p, beams=beams)
    mu = connectedness(ranges, angles, RES, p)

    def pp_of(lo: int, hi: int) -> float:
        w = node_widths(ranges, angles, np.array([lo]), np.array([hi + 1]), RES, True)
        return float(pedestrian_probability(w, p.l_min, p.l_max, p.delta_l)[0])

    nodes: list = []
    n_ref, nped_ref = reference(mu, pp_of, 0, L - 1, 1.0, nodes)
    assert seg.n_segments[0] == pytest.approx(n_ref, rel=1e-9)
    assert seg.count == pytest.approx(nped_ref, rel=1e-9, abs=1e-12)
    # Σ P(p_i) = n_ped(root) ([R] eq. 20)
    assert seg.probability.sum() == pytest.approx(seg.count, rel=1e-9, abs=1e-12)
    # every node we keep is a node of the full tree with the same s and P;
    # the nodes we omit all have P = 0
    ref = {(a, b): (s, P) for a, b, s, P in nodes}
    for a, b, s, P in zip(seg.start, seg.stop, seg.strength, seg.probability, strict=True):
        assert ref[(int(a), int(b))][0] == pytest.approx(s)
        assert ref[(int(a), int(b))][1] == pytest.approx(P, abs=1e-12)
    kept = set(zip(seg.start.tolist(), seg.stop.tolist(), strict=True))
    assert all(P == 0.0 for (a, b), (_, P) in ref.items() if (a, b) not in kept)
    # pre-order: parents before children, children nested in parents
    for i, par in enumerate(seg.parent):
        if par >= 0:
            assert par < i
            assert seg.start[par] <= seg.start[i] and seg.stop[i] <= seg.stop[par]
    assert (seg.parent < 0).sum() == 1 and seg.parent[0] == -1
    # n_ped of every node obeys eq. 19 with its children
    for i in range(len(seg)):
        kids = np.flatnonzero(seg.parent == i)
        if kids.size:
            s = seg.strength[i]
            want = s * seg.p_ped[i] + (1 - s) * seg.n_ped[kids].sum()
            assert seg.n_ped[i] == pytest.approx(want, rel=1e-9, abs=1e-12)


def test_bad_input_and_edges() -> None:
    p = FuzzyParams()
    empty = fuzzy_segmentation([], [], RES, p)
    assert empty.count == 0.0 and len(empty) == 0 and empty.n_returns == 0
    one = fuzzy_segmentation([3.0], [0.1], RES, p)
    assert len(one) == 1 and one.n_segments[0] == 1.0 and one.strength[0] == 1.0
    assert one.count == pytest.approx(one.p_ped[0])
    # all links zero (every return 1 m behind the last): L separate single returns
    far = fuzzy_segmentation(np.arange(6) + 2.0, np.arange(6) * RES, RES, p)
    assert far.n_segments[0] == pytest.approx(6.0)


@pytest.mark.parametrize(("key", "value"), [
    ("c", 1.5), ("c", -0.1), ("delta", 0.0), ("delta", -1.0), ("l_min", 0.8),
    ("delta_l", 0.0), ("alpha", float("nan")),
])
def test_params_rejected(key: str, value: float) -> None:
    with pytest.raises(ConfigError, match=key):
        params_from_dict(FuzzyParams, {key: value}, "fuzzy")


def test_two_people_shoulder_to_shoulder() -> None:
    # two ~0.5 m wide torsos 3 m away, side by side, one 17 cm behind the other
    p = FuzzyParams()
    angles = np.arange(-40, 40) * RES
    ranges = np.where(angles < 0.0, 3.0, 3.17)
    seg = fuzzy_segmentation(ranges, angles, RES, p)
    s = 1.0 - float(spline_sigmoid(0.17, p.alpha, p.delta))
    w = node_widths(ranges, angles, np.array([0, 0, 40]), np.array([80, 40, 80]), RES, True)
    pp = pedestrian_probability(w, p.l_min, p.l_max, p.delta_l)
    assert len(seg) == 3 and seg.strength[0] == pytest.approx(s)
    assert seg.count == pytest.approx(s * pp[0] + (1 - s) * (pp[1] + pp[2]))
    assert 1.5 < seg.count < 2.0


def _sliver_scan(n_front: int, n_sliver: int, gap_range: float = 6.0):
    """Ranges of one scan (0.25° beams): a wall at 8 m, a near object at 3 m over
    ``n_front`` beams and, right beside it, ``n_sliver`` returns at ``gap_range``."""
    ranges = np.full(200, 8.0)
    ranges[60:60 + n_front] = 3.0
    ranges[60 + n_front:60 + n_front + n_sliver] = gap_range
    return ranges


@pytest.mark.parametrize("n_sliver, low, high", [(1, 0.0, 0.2), (2, 0.8, 1.0), (4, 0.99, 1.0)])
def test_partial_view_sliver_behind_nearer_object(n_sliver, low, high):
    """A sliver hidden at one end by a nearer object is a partly seen person: from two
    returns on its probability is high; its share of [R]'s count is eq. 18's (tiny)."""
    from crowdscan.segmentation.fuzzy import hidden_ends

    ranges = _sliver_scan(40, n_sliver)
    beams = np.arange(100, 100 + n_sliver)
    r = ranges[beams]
    p = FuzzyParams()
    hidden = hidden_ends(ranges, beams, r, 1, p.occlusion_margin)
    # the two beams before each return are looked at: the first two are hidden
    assert hidden[:, 0].tolist() == [True] * min(2, n_sliver) + [False] * max(n_sliver - 2, 0)
    assert not hidden[:, 1].any()
    seg = fuzzy_segmentation(r, beams * RES, RES, p, beams=beams, hidden=hidden)
    assert low <= seg.probability[0] <= high
    plain = fuzzy_segmentation(r, beams * RES, RES, p, beams=beams)
    assert seg.count == pytest.approx(plain.count)
    assert seg.counted[0] == pytest.approx(plain.probability[0])
    assert plain.probability[0] < 0.1                   # [R]: narrower than l_min
    off = fuzzy_segmentation(r, beams * RES, RES, FuzzyParams(partial_view=False), beams=beams,
                             hidden=hidden)
    assert off.probability[0] == pytest.approx(plain.probability[0])


def test_partial_view_needs_a_nearer_neighbour():
    """The same sliver with a farther neighbour (the wall) on both sides is seen whole:
    eq. 18 as it is; an end at the edge of the field of view is hidden."""
    from crowdscan.segmentation.fuzzy import hidden_ends

    ranges = np.full(200, 8.0)
    ranges[100:103] = 6.0
    beams = np.arange(100, 103)
    hidden = hidden_ends(ranges, beams, ranges[beams], 1, 0.3)
    assert not hidden.any()
    edge = hidden_ends(ranges, np.arange(0, 3), ranges[:3], 1, 0.3)
    assert edge[0, 0] and not edge[0, 1]
    reverse = hidden_ends(ranges, np.arange(0, 3)[::-1].copy(), ranges[:3], -1, 0.3)
    assert reverse[2, 1] and not reverse[2, 0]


def test_partial_view_lower_bound_in_beams():
    """The lower inflection is 1.5 beam spacings at the node's range (or l_min, if
    smaller): the same number of returns at every resolution and range."""
    from crowdscan.segmentation.fuzzy import node_size_probability

    p = FuzzyParams()
    for res_deg, rng in ((0.25, 4.0), (0.5, 6.0), (0.17, 10.0)):
        res = math.radians(res_deg)
        b = rng * math.tan(res)
        width = np.array([1.0, 1.5, 2.0]) * b
        out = node_size_probability(width, np.full(3, rng), np.ones(3, bool), res, p)
        assert out[1] == pytest.approx(0.5 * (1.0 - spline_sigmoid(width[1], 0.75, 0.08)))
        assert out[0] < 0.2 and out[2] > 0.8
