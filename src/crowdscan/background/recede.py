"""The receding rule replayed over a stack of scans, vectorised over time (reference model).

:meth:`~crowdscan.background.reference.ReferenceBackground.learn_whole` and
every refit of a stream's background replay the receding rule
(:meth:`ReferenceBackground._recede`) over the scans they were fitted to, in
time order, from fresh counts.  Scan by scan that is a Python loop over up to
thousands of rows; here the same rule is evaluated on the whole stack at
once, beam by beam the same result.

Per beam the rule is a small state machine over its returns ``r`` (NaN and
returns nearer than the band change nothing): a return *beyond* the
background (``r > beyond``) counts towards a candidate range — one more when
within ``margin / 2`` of the candidate, else 1 with ``r`` the new candidate —
a return *on* it (``threshold <= r <= beyond``) resets the count (not the
candidate), and a count of ``n_recede`` (``n_recede_inf`` for no-returns on a
background near the range limit) makes the candidate the background, with
fresh counts from the next scan on.  A no-return is a candidate of its own
(``+inf`` as a finite sentinel), never within ``margin / 2`` of a finite one,
so a run of no-returns counts from 1 after any finite return beyond or return
on the background: where a beam has fewer than ``n_recede`` finite returns
beyond, its count of no-returns is a cumulative sum between such breaks (one
pass over the stack), and a background of ``+inf`` is final.  Only beams with
``n_recede`` finite returns beyond in a row (no return on the background nor
no-return between) can take a finite candidate; they are followed return by
return in Python (few: the beams that people hid when the background was
fitted), then judged again against their new background.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from crowdscan.types import BoolArray, FloatArray, IntArray

# candidate ranges of receding beams: none yet, and "no return" as a finite sentinel so
# that the comparisons stay free of inf − inf
NO_CANDIDATE = -1.0e12
NO_RETURN = 1.0e12


class BandRule(Protocol):
    """What :func:`band` and :func:`replay_recede` read of their parameters."""

    @property
    def margin(self) -> float: ...

    @property
    def range_factor(self) -> float: ...

    @property
    def limit_fraction(self) -> float: ...


def band(bg: FloatArray, params: BandRule, range_max: float
         ) -> tuple[FloatArray, FloatArray, BoolArray]:
    """The foreground threshold, the receding bound and the near-limit flag of ``bg``.

    Returns
    -------
    threshold, beyond : (n,) ndarray
        ``bg ∓ (margin + range_factor · bg)``; ``+inf`` where ``bg`` is (a
        return is foreground iff ``r < threshold``, beyond iff ``r > beyond``;
        inf − inf would be NaN).
    near_limit : (n,) bool ndarray
        ``bg > limit_fraction · range_max``.
    """
    finite = np.isfinite(bg)
    safe = np.where(finite, bg, 0.0)
    margin = params.margin + params.range_factor * safe
    near: BoolArray = bg > params.limit_fraction * range_max
    return np.where(finite, safe - margin, np.inf), np.where(finite, safe + margin, np.inf), near


def replay_recede(stack: FloatArray, bg: FloatArray, params: BandRule, range_max: float,
                  n_recede: int, n_recede_inf: int) -> FloatArray:
    """``bg`` after the receding rule over the rows of ``stack`` in order, from fresh counts.

    Parameters
    ----------
    stack : (n_scans, n_beams) ndarray
        REP 117 ranges, oldest first.
    bg : (n_beams,) ndarray
        The background at the first row (``+inf`` = none).
    params : BandRule
        ``margin``, ``range_factor``, ``limit_fraction``.
    range_max : float
        The scanner's.
    n_recede, n_recede_inf : int
        Returns at one range beyond that recede (``n_recede_inf`` for
        no-returns where the background is near the range limit).

    Returns
    -------
    (n_beams,) ndarray
        A new array; ``bg`` is not changed.
    """
    out = np.array(bg, dtype=np.float64)
    start = np.zeros(out.shape[0], dtype=np.int64)   # each beam's rows from here on count
    beams = np.flatnonzero(np.isfinite(out))        # +inf never recedes further
    rows = np.arange(stack.shape[0])[:, None]
    while beams.size:
        r = stack[:, beams]
        threshold, beyond, near = band(out[beams], params, range_max)
        far = r > beyond                              # NaN compares False; +inf is beyond
        on = (r >= threshold) & (r <= beyond)
        if start[beams].any():                        # after a recession: the rows after it
            live = rows >= start[beams][None, :]
            far &= live
            on &= live
        none = far & (r >= NO_RETURN)
        finite_far = far & ~none
        # a finite candidate needs n_recede finite returns beyond in a row (no return on
        # the background nor no-return between: they reset the count or the candidate)
        followed = finite_far.sum(axis=0) >= n_recede
        if followed.any():
            f = np.flatnonzero(followed)
            followed[f] = (_runs(finite_far[:, f], on[:, f] | none[:, f]) >= n_recede).any(axis=0)
        # the rest: a no-return's count is its place in its run between breaks
        need = np.where(near, n_recede_inf, n_recede)
        rest = np.flatnonzero(~followed & (none.sum(axis=0) >= need))
        if rest.size:
            count = _runs(none[:, rest], on[:, rest] | finite_far[:, rest])
            done = (count >= need[rest][None, :]).any(axis=0)
            out[beams[rest[done]]] = np.inf
        nxt = []
        for k in np.flatnonzero(followed).tolist():
            b = int(beams[k])
            at, value = _follow(r[:, k], int(start[b]), float(threshold[k]), float(beyond[k]),
                                bool(near[k]), params.margin / 2, n_recede, n_recede_inf)
            if at >= 0:
                out[b] = value
                start[b] = at + 1
                if np.isfinite(value):
                    nxt.append(b)
        beams = np.asarray(nxt, dtype=np.int64)
    return out


def _runs(hit: BoolArray, breaks: BoolArray) -> IntArray:
    """Per row and column, the ``hit`` rows since the column's last ``breaks`` row (0 off hits)."""
    run = np.cumsum(hit, axis=0, dtype=np.int32)
    out: IntArray = np.where(hit, run - np.maximum.accumulate(np.where(breaks, run, 0), axis=0),
                             0)
    return out


def _follow(col: FloatArray, start: int, threshold: float, beyond: float, near: bool,
            half: float, n_recede: int, n_recede_inf: int) -> tuple[int, float]:
    """One beam's returns from ``start`` until it recedes: (the row, the new background).

    ``(-1, nan)`` when it does not.  The rule of :func:`replay_recede`, return
    by return, on the rows that are beyond or on the background only.
    """
    tail = col[start:]
    events: IntArray = np.flatnonzero((tail > beyond) | ((tail >= threshold) & (tail <= beyond)))
    count, candidate = 0, NO_CANDIDATE
    for t, r in zip(events.tolist(), tail[events].tolist(), strict=True):
        if r <= beyond:
            count = 0
            continue
        rf = min(r, NO_RETURN)
        if abs(rf - candidate) <= half:
            count += 1
        else:
            count, candidate = 1, rf
        if count >= (n_recede_inf if rf == NO_RETURN and near else n_recede):
            return start + t, (np.inf if candidate == NO_RETURN else candidate)
    return -1, float("nan")
