"""The sparse accumulated image's cells: packed integer keys and their neighbour pairs.

A cell ``(ix, iy) = floor(xy / cell)`` is packed into one sortable int64 key,
``(ix + 2³⁰) · 2³¹ + (iy + 2³⁰)``, so that sorted keys sort like ``(ix, iy)``:
the occupied cells of rows ``ix − r … ix + r`` are one contiguous run of the
sorted keys, and :func:`key_pairs` finds every (query, occupied) pair within
Chebyshev distance ``r`` by binary searches — no tree, no image.
"""

from __future__ import annotations

import numpy as np

from crowdscan.errors import InputError
from crowdscan.types import FloatArray, IntArray

OFFSET = 1 << 30
"""Cell indices are offset by this before two of them are packed into one int64 key."""
SHIFT = 31
"""Bits of the column (``iy``) in a key."""
MASK = (1 << SHIFT) - 1
"""The column bits of a key."""
BAND_LIMIT = 4
""":func:`key_pairs` searches row by row when its bands hold more cells than this many
times the square neighbourhoods: a band costs ~10 ns per cell, the row search ~0.5 µs
per query and row whatever the layout (4: about where the band search stops being the
cheaper)."""


def pack(ij: IntArray) -> IntArray:
    """(N, 2) integer indices → sortable int64 keys (no range check)."""
    k = ij.astype(np.int64, copy=False) + OFFSET
    out: IntArray = (k[:, 0] << SHIFT) + k[:, 1]
    return out


def distinct_sorted(s: IntArray) -> IntArray:
    """Distinct values of the sorted ``s`` (``np.unique`` of sorted keys, by one comparison).

    numpy ≥ 2.3 answers ``np.unique`` with a hash table and a sort of the
    result, several times slower on the few hundred keys of one frame.
    """
    first = np.empty(s.size, dtype=bool)
    first[:1] = True
    np.not_equal(s[1:], s[:-1], out=first[1:])
    out: IntArray = s[first]
    return out


def run_counts(s: IntArray) -> tuple[IntArray, IntArray]:
    """Distinct values of the sorted ``s`` and how many times each occurs.

    The run lengths are the differences of :func:`run_bounds` (``np.diff``
    and ``np.unique`` cost more than the whole sort here).
    """
    bounds = run_bounds(s)
    starts = bounds[:-1]
    counts: IntArray = bounds[1:] - starts
    return s[starts], counts


def run_bounds(s: IntArray) -> IntArray:
    """Where each run of equal values of the sorted ``s`` starts, and ``s.size``.

    One ``nonzero`` of the comparison of neighbours padded with a boundary at
    both ends.
    """
    n = s.size
    edge = np.empty(n + 1, dtype=bool)
    edge[:1] = True
    edge[n:] = True
    np.not_equal(s[1:], s[:-1], out=edge[1:n])
    bounds: IntArray = edge.nonzero()[0]
    return bounds


def key_pairs(qkeys: IntArray, keys: IntArray, r: int) -> tuple[IntArray, IntArray, IntArray]:
    """All pairs (query cell, occupied cell) within Chebyshev distance ``r`` cells.

    Keys sort like ``(ix, iy)``, so the occupied cells of rows ``ix − r … ix + r``
    are one contiguous run of ``keys`` (the query's *band*): two binary
    searches per query find it, and the band's cells with ``|iy − iy_q| ≤ r``
    are the pairs — no tree to build.  When the bands hold many more cells
    than the square (cells lined up along ``y``: a wall left in the
    foreground), each of the ``2r + 1`` rows is searched on its own instead
    (:func:`row_pairs`); both give the same pairs in the same order per query.

    Parameters
    ----------
    qkeys : (Q,) ndarray of int64
        Query cells (packed keys).
    keys : (M,) ndarray of int64
        Occupied cells, sorted.
    r : int
        Half-width of the square neighbourhood, cells.

    Returns
    -------
    qi, cj : (P,) ndarray of int64
        Index into ``qkeys`` and into ``keys`` of every pair.  Each query's
        pairs appear in ascending ``cj`` (key order), so sums over a query's
        pairs (``np.bincount(qi, weights=…)``) add their terms in one fixed
        order whichever way the pairs were found.
    d2 : (P,) ndarray of int64
        Squared distance between the two cells, in cells².
    """
    pairs = band_pairs(qkeys >> SHIFT, qkeys & MASK, keys >> SHIFT, keys & MASK, r)
    if pairs is None:
        return row_pairs(qkeys, keys, r)
    qi, cj, dx, dyr = pairs
    dy = dyr - r
    d2: IntArray = dx * dx + dy * dy
    return qi, cj, d2


def band_pairs(qx: IntArray, qy: IntArray, rows: IntArray, cols: IntArray, r: int,
               row_start: tuple[IntArray, int] | None = None,
               ) -> tuple[IntArray, IntArray, IntArray, IntArray] | None:
    """The band search of :func:`key_pairs`; None when the bands are crowded.

    ``qx`` and ``qy`` are the query cells' ``ix`` and ``iy``, ``rows`` and
    ``cols`` the occupied cells' (all offset, as packed; the accumulator keeps
    the occupied cells' per window, and :meth:`Accumulator.pixel_intensity`
    has its queries' unpacked).  ``row_start``, when
    given, is ``(start, base)``: ``start[t]`` the number of cells in rows
    below ``base + t`` for ``t`` in ``0 … rows[-1] − base + 1``, which gives
    the bands' ends by one gather (indices clipped: rows beyond the table's
    ends start at 0 or at the end); else they are binary searches.  Returns
    ``qi, cj`` and each pair's ``dx`` and ``dy + r`` (in ``[0, 2r]``).
    """
    # array methods, not the np.* wrappers around them: this runs a few times
    # a frame on a few hundred cells, where a wrapper's microsecond counts
    q = qx.shape[0]
    # the band of rows ix − r … ix + r: from the first cell of row ix − r to
    # the first of row ix + r + 1 (one search call for both ends, whose rows are
    # one outer sum: two shifts and a concatenation cost three calls)
    if row_start is None:
        ends = rows.searchsorted(np.add.outer(np.array((-r, r + 1)), qx))
    else:
        start, base = row_start
        ends = start.take(np.add.outer(np.array((-(r + base), r + 1 - base)), qx), mode="clip")
    hi = ends[1]
    n = hi - ends[0]
    cs = n.cumsum()
    total = int(cs[-1]) if q else 0  # the cumsum's last, not one more reduction
    if total > BAND_LIMIT * (2 * r + 1) * q:
        return None
    qi = np.arange(q, dtype=np.int64).repeat(n)
    # query i's band starts at ends[i] = hi[i] − n[i], its pairs at cs[i] − n[i]
    cj = (hi - cs)[qi] + np.arange(total, dtype=np.int64)
    # dy + r: as unsigned, one comparison tests −r ≤ dy ≤ r
    dyr = cols[cj] - (qy - r)[qi]
    # indices, not a boolean mask: three arrays are cut by the same selection
    sel = (dyr.view(np.uint64) <= 2 * r).nonzero()[0]
    qi, cj = qi[sel], cj[sel]
    return qi, cj, rows[cj] - qx[qi], dyr[sel]


def row_pairs(qkeys: IntArray, keys: IntArray, r: int) -> tuple[IntArray, IntArray, IntArray]:
    """:func:`key_pairs` by two binary searches per query and row (any layout).

    Within one row the cells with ``|iy − iy_q| ≤ r`` are a contiguous run.
    Pairs come row by row, and within a row by query; per query that is
    ascending ``cj``, as :func:`key_pairs` promises.
    """
    rows = np.arange(-r, r + 1, dtype=np.int64)
    base = ((rows << SHIFT)[:, None] + qkeys[None, :]).ravel()
    lo = np.searchsorted(keys, base - r)
    n = np.searchsorted(keys, base + r, side="right") - lo
    total = int(n.sum())
    q = qkeys.shape[0]
    qi = np.repeat(np.tile(np.arange(q, dtype=np.int64), rows.size), n)
    dx = np.repeat(np.repeat(rows, q), n)
    cj = np.repeat(lo - (np.cumsum(n) - n), n) + np.arange(total, dtype=np.int64)
    # within one row the key difference is the iy difference
    dy = keys[cj] - qkeys[qi] - (dx << SHIFT)
    d2: IntArray = dx * dx + dy * dy
    return qi, cj, d2


def cell_keys(xy: FloatArray, cell: float) -> IntArray:
    """Pack the integer cells of ``xy`` into sortable int64 keys.

    Parameters
    ----------
    xy : (N, 2) ndarray
        World-frame points.
    cell : float
        Cell size.

    Returns
    -------
    (N,) ndarray of int64
        ``(ix + 2³⁰) · 2³¹ + (iy + 2³⁰)`` with ``ix = floor(x / cell)``.
    """
    return pack(cell_indices(xy, cell))


def cell_indices(xy: FloatArray, cell: float) -> IntArray:
    """(N, 2) integer cells ``floor(xy / cell)`` of :func:`cell_keys`, range-checked."""
    ij = np.floor(np.asarray(xy, dtype=np.float64) / cell)
    if ij.size and (np.abs(ij).max() >= OFFSET - 1):
        bad = int(np.argmax(np.abs(ij).max(axis=1)))
        raise InputError(f"point ({xy[bad, 0]:.6g}, {xy[bad, 1]:.6g}) is more than 2^30 "
                         f"cells of {cell} m from the origin")
    out: IntArray = ij.astype(np.int64)
    return out


def decode_keys(keys: IntArray) -> IntArray:
    """(M,) keys → (M, 2) integer cell indices (inverse of :func:`cell_keys`)."""
    out: IntArray = np.stack(((keys >> SHIFT) - OFFSET,
                              (keys & MASK) - OFFSET), axis=1)
    return out
