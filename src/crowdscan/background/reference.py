"""Reference background: one background range per beam, learned once ([C] §3, SPEC.md §2.1).

[C] subtracts a background image taken while the floor is empty; [R] §3 names
the same idea as its first option.  Here the background of each beam is a high
percentile of its finite ranges over a learning window, which tolerates people
walking through the window (they only ever make a beam *shorter*).  A return is
foreground when it is shorter than the background by more than
``margin + range_factor · background``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from crowdscan.errors import InputError, where
from crowdscan.params import check
from crowdscan.types import NS_PER_S, BoolArray, FloatArray, Scan, Scanner


@dataclass(frozen=True)
class ReferenceParams:
    """Parameters of the reference background.

    Parameters
    ----------
    learn_time : float
        Seconds at the start of a stream used to learn the background (default
        5 s).  Scans in that window get no foreground (see :meth:`foreground`).
    min_scans : int
        Fewest scans per scanner to learn from (default 10); fewer → InputError.
    percentile : float
        Percentile of a beam's finite ranges taken as its background (default
        90).  People only shorten a beam, so any value well above the fraction
        of time a beam is occluded works; 90 biases the wall by ~1.3 σ of the
        range noise, far below ``margin``.
    inf_fraction : float
        A beam whose valid (non-NaN) learning returns are ``+inf`` ("no
        return") more often than this has background ``+inf`` (default 0.5):
        any finite return on it is foreground — unless its finite returns
        are consistent (see ``consistent_fraction``).
    consistent_fraction : float
        A mostly-``+inf`` beam keeps its finite background when at least this
        fraction of its valid returns lie within ``margin / 2`` of it (default
        0.05): a surface near the range limit that the scanner sees only now
        and then is still background, whereas people passing through an open
        beam return at ever different ranges.
    margin : float
        Constant part of the foreground margin, metres (default 0.08).
    range_factor : float
        Range-proportional part of the margin (default 0.01 = 1 cm per metre),
        for the range noise and beam divergence that grow with distance.
    """

    learn_time: float = 5.0
    min_scans: int = 10
    percentile: float = 90.0
    inf_fraction: float = 0.5
    consistent_fraction: float = 0.05
    margin: float = 0.08
    range_factor: float = 0.01

    def __post_init__(self) -> None:
        check(self.learn_time >= 0.0, f"learn_time = {self.learn_time} must be >= 0")
        check(self.min_scans >= 1, f"min_scans = {self.min_scans} must be >= 1")
        check(0.0 < self.percentile <= 100.0,
              f"percentile = {self.percentile} must be in (0, 100]")
        check(0.0 <= self.inf_fraction <= 1.0,
              f"inf_fraction = {self.inf_fraction} must be in [0, 1]")
        check(0.0 <= self.consistent_fraction <= 1.0,
              f"consistent_fraction = {self.consistent_fraction} must be in [0, 1]")
        check(self.margin >= 0.0, f"margin = {self.margin} must be >= 0")
        check(0.0 <= self.range_factor < 1.0,
              f"range_factor = {self.range_factor} must be in [0, 1)")


def background_ranges(ranges: FloatArray, params: ReferenceParams) -> FloatArray:
    """Per-beam background range of a stack of scans.

    Parameters
    ----------
    ranges : (n_scans, n_beams) ndarray
        REP 117 ranges (NaN invalid, +inf no return).
    params : ReferenceParams

    Returns
    -------
    (n_beams,) ndarray
        The median of the finite ranges within ``margin / 2`` of the
        ``percentile`` of each beam's finite ranges (the percentile finds the
        background surface behind the people; the median of its returns
        removes the percentile's bias of about +1.3 σ); ``+inf`` where the beam mostly saw
        no return, and also where it never had a valid return (nothing known:
        every later return there is foreground).

    Notes
    -----
    [C] §3 (background subtraction); SPEC.md §2.1.
    """
    r = np.asarray(ranges, dtype=np.float64)
    finite = np.isfinite(r)
    n_finite = finite.sum(axis=0)
    n_inf = np.isposinf(r).sum(axis=0)
    # NaN and inf sort to the end, so the finite values of each column come first
    ordered = np.sort(np.where(finite, r, np.inf), axis=0)
    k = np.ceil(params.percentile / 100.0 * n_finite).astype(np.int64) - 1
    k = np.clip(k, 0, max(r.shape[0] - 1, 0))
    bg = np.take_along_axis(ordered, k[None, :], axis=0)[0]
    # a column of +inf only: placeholder (it is ~seen and ends up +inf)
    bg = np.where(np.isfinite(bg), bg, 0.0)
    n_valid = n_inf + n_finite
    # the percentile sits ~1.3 σ behind the surface; the median of the returns near it
    # is unbiased (registration needs that) and still ignores the people in front
    seen = n_finite > 0
    near = finite & (np.abs(r - np.where(seen, bg, 0.0)[None, :]) <= params.margin / 2)
    count = near.sum(axis=0)
    mostly_inf = n_inf > params.inf_fraction * n_valid
    consistent = count >= params.consistent_fraction * n_valid
    none = ~seen | (mostly_inf & ~consistent)
    ordered = np.sort(np.where(near, r, np.inf), axis=0)
    lo = np.take_along_axis(ordered, np.maximum((count - 1) // 2, 0)[None, :], axis=0)[0]
    hi = np.take_along_axis(ordered, np.maximum(count // 2, 0)[None, :], axis=0)[0]
    out: FloatArray = np.where(none | (count == 0), np.inf, 0.5 * (lo + hi))
    return out


@dataclass
class _State:
    scanner: Scanner
    first_ns: int | None = None
    buffer: list[FloatArray] = field(default_factory=list)
    background: FloatArray | None = None
    # foreground iff range < threshold (NaN/inf compare False): one comparison per scan
    threshold: FloatArray | None = None


class ReferenceBackground:
    """Per-beam reference background for several scanners (SPEC.md §2.1).

    Learns online from the first ``learn_time`` seconds of each scanner's
    stream, or at once from separate (ideally empty) scans with :meth:`learn`.
    While a scanner is learning, :meth:`foreground` returns all False: the
    scans of the learning window cannot be judged retroactively in a stream.

    Parameters
    ----------
    scanners : sequence of Scanner
    params : ReferenceParams, optional
    """

    def __init__(self, scanners: Sequence[Scanner], params: ReferenceParams | None = None):
        self.params = params if params is not None else ReferenceParams()
        self._states: dict[str, _State] = {}
        for scanner in scanners:
            if scanner.name in self._states:
                raise InputError(f"{where(topic=scanner.name)}duplicate scanner name")
            self._states[scanner.name] = _State(scanner)

    # -- learning ---------------------------------------------------------
    def _state(self, scan: Scan) -> _State:
        try:
            state = self._states[scan.scanner.name]
        except KeyError:
            raise InputError(f"{where(topic=scan.scanner.name, index=scan.index)}"
                             f"scanner not known to the background model "
                             f"(known: {', '.join(self._states)})") from None
        if scan.ranges.shape[0] != state.scanner.n_beams:
            raise InputError(f"{where(topic=scan.scanner.name, index=scan.index)}"
                             f"{scan.ranges.shape[0]} beams, expected {state.scanner.n_beams}")
        return state

    def _fit(self, state: _State, stack: FloatArray, index: int | None) -> None:
        name = state.scanner.name
        if stack.shape[0] < self.params.min_scans:
            raise InputError(f"{where(topic=name)}too few scans to learn a background: "
                             f"{stack.shape[0]} < min_scans = {self.params.min_scans}")
        if np.isnan(stack).all():
            raise InputError(f"{where(topic=name, index=index)}all {stack.size} returns "
                             f"of the learning window are invalid (NaN)")
        bg = background_ranges(stack, self.params)
        bg.setflags(write=False)
        state.background = bg
        # inf − inf would be NaN (never foreground); a beam without background is +inf
        finite = np.isfinite(bg)
        safe = np.where(finite, bg, 0.0)
        margin = self.params.margin + self.params.range_factor * safe
        state.threshold = np.where(finite, safe - margin, np.inf)
        state.buffer = []

    def learn(self, scans: Iterable[Scan]) -> None:
        """Learn the background of every scanner seen in ``scans`` at once.

        Use an empty recording of the same scene (or any window where people
        occupy each beam less than ``100 − percentile`` % of the time).

        Raises
        ------
        InputError
            Fewer than ``min_scans`` scans of a scanner, all returns invalid, or
            an unknown scanner.
        """
        stacks: dict[str, list[FloatArray]] = {}
        for scan in scans:
            stacks.setdefault(self._state(scan).scanner.name, []).append(scan.ranges)
        if not stacks:
            raise InputError("too few scans to learn a background: no scans given")
        for name, rows in stacks.items():
            self._fit(self._states[name], np.stack(rows), None)

    def ready(self, scanner: str) -> bool:
        """True once ``scanner`` has a background."""
        state = self._states.get(scanner)
        return state is not None and state.background is not None

    def background(self, scanner: str) -> FloatArray:
        """(n_beams,) learned background ranges of ``scanner`` (``+inf`` = none).

        Raises
        ------
        InputError
            When the scanner has not learned yet.
        """
        state = self._states.get(scanner)
        if state is None or state.background is None:
            raise InputError(f"{where(topic=scanner)}no background learned yet")
        return state.background

    # -- classification ---------------------------------------------------
    def foreground(self, scan: Scan) -> BoolArray:
        """(n_beams,) True where ``scan`` is clearly shorter than the background.

        During the learning window the scan is stored and the result is all
        False; the model is fitted on the first scan that is ``learn_time``
        after the scanner's first scan (given ``min_scans``), and that scan is
        already judged by it.

        Raises
        ------
        InputError
            When the learning window holds only invalid returns.
        """
        state = self._state(scan)
        if state.threshold is None:
            if state.first_ns is None:
                state.first_ns = scan.stamp_ns
            state.buffer.append(scan.ranges)
            elapsed = (scan.stamp_ns - state.first_ns) / NS_PER_S
            if elapsed < self.params.learn_time or len(state.buffer) < self.params.min_scans:
                return np.zeros(scan.ranges.shape[0], dtype=np.bool_)
            self._fit(state, np.stack(state.buffer), scan.index)
        assert state.threshold is not None
        out: BoolArray = scan.ranges < state.threshold
        return out

    def static(self, scan: Scan) -> BoolArray:
        """(n_beams,) True for finite returns that are not foreground (all False while learning)."""
        state = self._state(scan)
        if state.threshold is None:
            return np.zeros(scan.ranges.shape[0], dtype=np.bool_)
        out: BoolArray = np.isfinite(scan.ranges) & ~(scan.ranges < state.threshold)
        return out
