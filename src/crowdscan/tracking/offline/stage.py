"""The offline stage end to end: causal rows → one identity per person per visit.

1. The causal run's rows (:class:`~.rows.CausalRows`) are grouped into
   *tracklets*, one per causal track id, on the tracker's clock
   (:func:`~.rows.frame_clock`).
   A tracklet's last rows without any measurement (the tracker reports a
   track for ``report_coast`` after its last support) are dropped.
2. Tracklets in short contact are cut at their closest approach
   (:mod:`.contacts`): the *pieces*.
3. Every piece is smoothed (:func:`~.smoothing.smooth_segments`, RTS over
   the filtered Gaussians).
4. Links: tracklet ends → later starts, and the pieces around each contact
   straight on or crossed over, scored by the motion model; one global
   assignment decides (:mod:`.linking`).
5. The chains of linked pieces are the people: each takes the causal id of
   its first tracklet (a chain that starts at a cut gets a new id above
   every causal one).  The frames where a chain has no row — occlusions
   inside a tracklet and the gaps of its links — are filled with the
   smoothed estimate between the rows either side
   (:func:`~.smoothing.gap_rows`), flagged ``interpolated``.

Cost: ``O(N)`` for the smoothing and the gap rows (``N`` rows), ``O(N log
N)`` for the contact search, and the assignment over the pieces (thousands
in an hour of a busy hall, independent of ``N``).
"""

from __future__ import annotations

from dataclasses import dataclass
from time import process_time

import numpy as np
from scipy.spatial import cKDTree

from crowdscan.io.results import TrackTable
from crowdscan.tracking.offline.contacts import (
    Cuts,
    close_rows,
    cut_bounds,
    find_contacts,
    find_handovers,
    row_keys,
)
from crowdscan.tracking.offline.linking import Spans, States, assign, links
from crowdscan.tracking.offline.params import OfflineParams
from crowdscan.tracking.offline.rows import CausalRows, frame_clock, trailing_coast, unpack_cov
from crowdscan.tracking.offline.smoothing import gap_rows, smooth_segments
from crowdscan.types import BoolArray, FloatArray, IntArray


@dataclass(frozen=True)
class OfflineStats:
    """What the stage did (``TrackSummary.offline``; the benchmark's counts).

    Parameters
    ----------
    tracklets : int
        Causal track ids.
    cuts : int
        Cuts (at contacts and handovers).
    pieces : int
        Tracklets after the cuts.
    links : int
        Natural links taken (a tracklet continued by a later one).
    crossed : int
        Cuts relinked to another track's piece (swaps and handovers undone).
    people : int
        Identities written.
    interpolated : int
        Rows filled in.
    trimmed : int
        Rows dropped: the predictions that ended a track (``trim_coast``).
    seconds : float
        CPU seconds of the stage.
    """

    tracklets: int
    cuts: int
    pieces: int
    links: int
    crossed: int
    people: int
    interpolated: int
    trimmed: int
    seconds: float


@dataclass(frozen=True, eq=False)
class OfflineResult:
    """The stage's output.

    Parameters
    ----------
    tracks : TrackTable
        The rows of ``tracks.csv``, in time order then id order, with the
        ``interpolated`` flag.
    frame_count : (F,) ndarray of int
        People per frame (the ``fused`` rows of ``counts.csv``).
    stats : OfflineStats
    """

    tracks: TrackTable
    frame_count: IntArray
    stats: OfflineStats


@dataclass(frozen=True, eq=False)
class _Pieces:
    """The tracklets cut at the contacts; per-row time and piece."""

    bounds: IntArray        # (P + 1,)
    piece: IntArray         # (N,) piece of each row
    time: FloatArray        # (N,) seconds on the tracker's clock
    epoch: IntArray         # (F,) epoch of each frame
    clock: FloatArray       # (F,) seconds of each frame
    natural_start: IntArray  # pieces that start a tracklet
    natural_end: IntArray    # pieces that end one
    first_time: FloatArray   # (P,) time of each piece's first row
    last_time: FloatArray    # (P,) and of its last
    first_frame: IntArray    # (P,)
    last_frame: IntArray     # (P,)

    @property
    def first(self) -> IntArray:
        out: IntArray = self.bounds[:-1]
        return out

    @property
    def last(self) -> IntArray:
        out: IntArray = self.bounds[1:] - 1
        return out


def _pieces(rows: CausalRows, cuts: Cuts, clock: FloatArray, epoch: IntArray) -> _Pieces:
    bounds = cut_bounds(rows, cuts)
    n = bounds.size - 1
    piece = np.repeat(np.arange(n), np.diff(bounds))
    tracks = rows.track_starts()
    natural_start = np.flatnonzero(np.isin(bounds[:-1], tracks[:-1]))
    natural_end = np.flatnonzero(np.isin(bounds[1:], tracks[1:]))
    t = clock[rows.frame]
    return _Pieces(bounds, piece, t, epoch, clock, natural_start, natural_end,
                   t[bounds[:-1]], t[bounds[1:] - 1], rows.frame[bounds[:-1]],
                   rows.frame[bounds[1:] - 1])


def _link_rows(rows: CausalRows, cuts: Cuts, pieces: _Pieces) -> tuple[IntArray, IntArray]:
    """The row of every piece's end and start link state.

    A tracklet's own end and start; around a cut, the rows either side of
    its window — the last at or before its first frame, the first at or
    after its last — so that neither state is one a contact may have mixed
    up.
    """
    end_row, start_row = pieces.last.copy(), pieces.first.copy()
    if not len(cuts):
        return end_row, start_row
    key = row_keys(rows)
    nf = rows.stamp_ns.size + 1
    before = pieces.piece[np.searchsorted(key, cuts.track * nf + cuts.cut)]
    after = before + 1
    r1 = np.searchsorted(key, cuts.track * nf + cuts.first, side="right") - 1
    end_row[before] = np.maximum(r1, pieces.first[before])
    r2 = np.searchsorted(key, cuts.track * nf + cuts.last, side="left")
    start_row[after] = np.maximum(np.minimum(r2, pieces.last[after]), pieces.first[after])
    return end_row, start_row


def _states(rows: CausalRows, pieces: _Pieces, piece: IntArray, row: IntArray,
            mean: FloatArray, cov: FloatArray) -> States:
    frame = rows.frame[row]
    return States(piece, pieces.time[row], frame, pieces.epoch[frame], mean, cov)


def _links(rows: CausalRows, pieces: _Pieces, link_rows: tuple[IntArray, IntArray],
           smoothed: FloatArray, cov_at: FloatArray, want: IntArray, q: float,
           params: OfflineParams) -> IntArray:
    """Every piece's successor, or −1 (:mod:`.linking`)."""
    end_row, start_row = link_rows
    n = end_row.size
    every = np.arange(n)
    end_cov = unpack_cov(rows.cov[end_row])
    end_cov[pieces.natural_end, 2:, 2:] += params.end_speed_sigma**2 * np.eye(2)
    ends = _states(rows, pieces, every, end_row, rows.mean[end_row], end_cov)
    starts = _states(rows, pieces, every, start_row, smoothed[start_row],
                     cov_at[np.searchsorted(want, start_row)])
    track = rows.track_id[pieces.first]
    # the causal continuation across a cut: the next piece of the same track
    cont = np.flatnonzero(track[:-1] == track[1:])
    spans = Spans(pieces.first_frame, pieces.last_frame, pieces.first_time, pieces.last_time)
    candidates = links(ends, starts, spans, cont, q, params)
    return assign(n, candidates)


def _chain_ids(rows: CausalRows, pieces: _Pieces, succ: IntArray) -> IntArray:
    """The output id of every piece: its chain's (the first tracklet's causal id, or a new one)."""
    n = succ.size
    has_pred = np.zeros(n, bool)
    has_pred[succ[succ >= 0]] = True
    out = np.full(n, -1, np.int64)
    natural = np.zeros(n, bool)
    natural[pieces.natural_start] = True
    next_id = int(rows.track_id.max()) + 1 if len(rows) else 0
    # a loop over chains (people and their pieces, not rows)
    for head in np.flatnonzero(~has_pred).tolist():
        if natural[head]:
            ident = int(rows.track_id[pieces.first[head]])
        else:
            ident, next_id = next_id, next_id + 1
        p = head
        while p >= 0:
            out[p] = ident
            p = int(succ[p])
    return out


def _gaps(rows: CausalRows, pieces: _Pieces, succ: IntArray, max_fill: float
          ) -> tuple[IntArray, IntArray]:
    """(left row, right row) of every gap of a chain to fill: inside a piece, across its links."""
    f = rows.frame
    inner = np.flatnonzero((pieces.piece[:-1] == pieces.piece[1:]) & (f[1:] - f[:-1] > 1))
    linked = np.flatnonzero(succ >= 0)
    left = np.concatenate([inner, pieces.last[linked]])
    right = np.concatenate([inner + 1, pieces.first[succ[linked]]])
    fill = (f[right] - f[left] > 1) & (pieces.time[right] - pieces.time[left] <= max_fill)
    return left[fill], right[fill]


def _lead_in(rows: CausalRows, pieces: _Pieces, succ: IntArray, smoothed: FloatArray,
             lead_in: float, lead_life: float, clear: float
             ) -> tuple[IntArray, IntArray, FloatArray]:
    """Rows before each person's first: the smoothed start run back at its velocity.

    The causal tracker reports a person only once its track is confirmed; the
    frames up to ``lead_in`` seconds before a chain's first tracklet (in the
    same epoch; the tracklet lasting ``lead_life`` or more) get its start
    state moved back along its smoothed velocity.

    Returns
    -------
    frame, source : (K,) ndarrays of int
        Each new row's frame and the row it was run back from.
    mean : (K, 4) ndarray
    """
    # the confirmation delay is at a causal track's start: a chain that starts at a
    # cut has its causal track's earlier rows (another person's) before it
    has_pred = np.zeros(succ.size, bool)
    has_pred[succ[succ >= 0]] = True
    heads = pieces.natural_start[~has_pred[pieces.natural_start]]
    heads = heads[pieces.last_time[heads] - pieces.first_time[heads] >= lead_life]
    head = pieces.first[heads]
    if lead_in <= 0 or not head.size:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 4))
    f0 = rows.frame[head]
    t0 = pieces.time[head]
    # a clock that never runs back: epochs one after the other (a lead-in stays in its own)
    mono = pieces.clock + pieces.epoch * (float(pieces.clock.max(initial=0.0)) + 1e6)
    lo = np.searchsorted(mono, mono[f0] - lead_in, side="left")
    lo = np.maximum(lo, np.searchsorted(pieces.epoch, pieces.epoch[f0], side="left"))
    n = np.maximum(f0 - lo, 0)
    src = np.repeat(head, n)
    frame = np.repeat(lo, n) + np.arange(src.size) - np.repeat(np.cumsum(n) - n, n)
    dt = np.repeat(t0, n) - pieces.clock[frame]
    mean = smoothed[src].copy()
    mean[:, :2] -= dt[:, None] * mean[:, 2:]
    # no two people in one place: a lead-in ends where it would come within
    # ``clear`` of another track's row in the same frame (the frames before it go too)
    ok = _clear_of(rows, smoothed, frame, mean, rows.track_id[src], clear)
    run = np.repeat(np.arange(head.size), n)
    bad_last = np.full(head.size, -1, np.int64)
    np.maximum.at(bad_last, run[~ok], np.flatnonzero(~ok))
    keep = np.arange(src.size) > bad_last[run]
    return frame[keep], src[keep], mean[keep]


def _clear_of(rows: CausalRows, smoothed: FloatArray, frame: IntArray, xy: FloatArray,
              track: IntArray, clear: float) -> BoolArray:
    """Which points (frame, xy) are farther than ``clear`` from every row of another track."""
    if clear <= 0 or not frame.size or not len(rows):
        return np.ones(frame.size, bool)
    spacing = 2.0 * clear + 1.0
    tree = cKDTree(np.column_stack((smoothed[:, :2], rows.frame * spacing)))
    near = tree.query_ball_point(np.column_stack((xy[:, :2], frame * spacing)), clear)
    # a loop over the lead-in rows (a few per person), each a short list of neighbours
    return np.array([not np.any(rows.track_id[nb] != t) if nb else True
                     for nb, t in zip(near, track.tolist(), strict=True)], bool)


def _assemble(rows: CausalRows, pieces: _Pieces, ids: IntArray, smoothed: FloatArray,
              cov_at: FloatArray, want: IntArray, gaps: tuple[IntArray, IntArray], q: float,
              lead: tuple[IntArray, IntArray, FloatArray]) -> tuple[TrackTable, IntArray, int]:
    """The output rows: every causal row smoothed and relabelled, plus the gap and lead-in rows."""
    left, right = gaps
    n_gap = rows.frame[right] - rows.frame[left] - 1
    gl, gr = np.repeat(left, n_gap), np.repeat(right, n_gap)
    gframe = rows.frame[gl] + 1 + np.arange(gl.size) - np.repeat(np.cumsum(n_gap) - n_gap,
                                                                  n_gap)
    gmean = gap_rows(rows.mean[gl], unpack_cov(rows.cov[gl]), pieces.time[gl], smoothed[gr],
                     cov_at[np.searchsorted(want, gr)], pieces.time[gr],
                     pieces.clock[gframe], q)
    lframe, lsrc, lmean = lead
    frame = np.concatenate([rows.frame, gframe, lframe])
    ident = np.concatenate([ids[pieces.piece], ids[pieces.piece[gl]], ids[pieces.piece[lsrc]]])
    mean = np.concatenate([smoothed, gmean, lmean])
    ex = np.concatenate([rows.existence, np.minimum(rows.existence[gl], rows.existence[gr]),
                         rows.existence[lsrc]])
    flag = np.concatenate([np.zeros(len(rows), bool), np.ones(gl.size + lsrc.size, bool)])
    order = np.lexsort((ident, frame))
    frame, mean = frame[order], mean[order]
    table = TrackTable(rows.stamp_ns[frame], ident[order], mean[:, 0], mean[:, 1], mean[:, 2],
                       mean[:, 3], ex[order], interpolated=flag[order])
    return table, np.bincount(frame, minlength=rows.stamp_ns.size), int(gl.size + lsrc.size)


def run_offline(rows: CausalRows, params: OfflineParams, q: float,
                backward_tolerance: float = 0.1) -> OfflineResult:
    """Stitch, smooth and fill the causal rows of one recording (see the module docstring).

    Parameters
    ----------
    rows : CausalRows
        Every reported track-frame of the causal run
        (:meth:`~.rows.TrackletCollector.rows`).
    params : OfflineParams
    q : float
        The tracker's process noise, m² s⁻³ (``[tracker.motion] q``): the
        smoother's and the links' motion model is the filter's.
    backward_tolerance : float
        The tracker's ``[tracker.motion] backward_tolerance``, seconds: a
        larger jump back is a restart, whose tracks are not linked across.

    Returns
    -------
    OfflineResult
    """
    t0 = process_time()
    clock, epoch = frame_clock(rows.stamp_ns, backward_tolerance)
    coast = trailing_coast(rows, clock[rows.frame])
    if params.trim_coast and coast.any():
        rows = rows.select(~coast)
    close = close_rows(rows, max(params.contact_distance, params.handover_distance))
    cuts = Cuts.concat([
        find_contacts(rows, clock, close, params.contact_distance, params.bridge,
                      params.max_contact),
        find_handovers(rows, clock, epoch, close, params.handover_distance,
                       params.handover_window)])
    pieces = _pieces(rows, cuts, clock, epoch)
    link_rows = _link_rows(rows, cuts, pieces)
    inner = np.flatnonzero((pieces.piece[:-1] == pieces.piece[1:])
                           & (rows.frame[1:] - rows.frame[:-1] > 1)) + 1
    want = np.unique(np.concatenate([pieces.first, inner, link_rows[1]]))
    smoothed, cov_at = smooth_segments(rows.mean, rows.cov, pieces.time, pieces.bounds, q, want)
    succ = _links(rows, pieces, link_rows, smoothed, cov_at, want, q, params)
    ids = _chain_ids(rows, pieces, succ)
    table, count, filled = _assemble(rows, pieces, ids, smoothed, cov_at, want,
                                     _gaps(rows, pieces, succ, params.max_fill), q,
                                     _lead_in(rows, pieces, succ, smoothed, params.lead_in,
                                              params.lead_life, params.contact_distance))
    track = rows.track_id[pieces.first]
    linked = succ >= 0
    same = np.zeros(succ.size, bool)
    same[linked] = track[linked] == track[succ[linked]]
    natural = np.isin(np.arange(succ.size), pieces.natural_end) & linked
    stats = OfflineStats(
        tracklets=int(np.unique(rows.track_id).size), cuts=len(cuts),
        pieces=int(succ.size), links=int(np.count_nonzero(natural)),
        crossed=int(np.count_nonzero(linked & ~same & ~natural)),
        people=int(np.unique(ids).size),
        interpolated=filled, trimmed=int(np.count_nonzero(coast)) if params.trim_coast else 0,
        seconds=process_time() - t0)
    return OfflineResult(table, count, stats)
