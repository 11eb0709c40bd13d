"""The accumulated image's packed cell keys and their neighbour-pair searches."""

from __future__ import annotations

import numpy as np
import pytest

from crowdscan.legs import cells
from crowdscan.legs.cells import cell_keys, decode_keys, key_pairs, row_pairs


def test_keys_round_trip() -> None:
    rng = np.random.default_rng(8)
    xy = rng.uniform(-1e5, 1e5, (1000, 2))
    ij = np.floor(xy / 0.01).astype(np.int64)
    assert np.array_equal(decode_keys(cell_keys(xy, 0.01)), ij)
    # keys sort like (ix, iy) pairs
    order = np.argsort(cell_keys(xy, 0.01))
    assert np.array_equal(ij[order], ij[np.lexsort((ij[:, 1], ij[:, 0]))])


def test_key_pairs_equal_brute_force() -> None:
    rng = np.random.default_rng(9)
    ij = rng.integers(-20, 20, (300, 2))
    keys = np.unique(cell_keys((ij + 0.5) * 0.02, 0.02))
    q = keys[rng.choice(keys.size, 40, replace=False)]
    qi, cj, d2 = key_pairs(q, keys, 3)
    got = set(zip(qi.tolist(), cj.tolist(), d2.tolist(), strict=True))
    a, b = decode_keys(q), decode_keys(keys)
    diff = a[:, None, :] - b[None, :, :]
    want = {(i, j, int((diff[i, j] ** 2).sum()))
            for i, j in zip(*np.nonzero(np.abs(diff).max(axis=2) <= 3), strict=True)}
    assert got == want


@pytest.mark.parametrize(("nx", "ny", "n", "by_rows"), [(40, 80, 100, False), (4, 600, 400, True)])
def test_key_pairs_band_and_row_searches_agree(nx: int, ny: int, n: int, by_rows: bool,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """Band search (sparse cells) and row search (cells lined up along y) agree.

    Both give the same pairs, and each query's pairs in ascending ``cj``: what
    makes the per-query sums add their terms in one order.
    """
    rng = np.random.default_rng(10)
    ij = np.stack((rng.integers(0, nx, n), rng.integers(0, ny, n)), axis=1)
    keys = np.unique(cell_keys((ij + 0.5) * 0.02, 0.02))
    q = np.concatenate((keys[rng.choice(keys.size, 30, replace=False)],
                        cell_keys(np.array([[0.5, 0.5], [-3.0, 1.0]]), 0.02)))
    calls = []
    monkeypatch.setattr(cells, "row_pairs", lambda *a: calls.append(1) or row_pairs(*a))
    for r in (0, 2, 6):
        got = key_pairs(q, keys, r)
        want = row_pairs(q, keys, r)
        for qi, cj, d2 in (got, want):
            order = np.lexsort((cj, qi))
            assert np.array_equal(order, np.argsort(qi, kind="stable"))  # cj ascending per query
            assert set(zip(qi.tolist(), cj.tolist(), d2.tolist(), strict=True)) == set(
                zip(want[0].tolist(), want[1].tolist(), want[2].tolist(), strict=True))
    assert len(calls) == (3 if by_rows else 0)  # the path meant was taken
