"""Reference background: one background range per beam, learned once ([C] §3, SPEC.md §2.1).

[C] subtracts a background image taken while the floor is empty; [R] §3 names
the same idea as its first option.  Here the background of each beam is the
farthest range that recurs in a learning window (:func:`background_ranges`),
which tolerates people walking or standing in the window: they only ever make
a beam *shorter*.  A return is
foreground when it is shorter than the background by more than
``margin + range_factor · background``.

Where the background comes from (the three starts; docs/cli.md, "The
background"):

- a separate recording of the empty scene (:meth:`ReferenceBackground.learn`,
  ``--learn EMPTY``): [C]'s fixed reference, which only ever recedes;
- the whole recording, before it is processed
  (:meth:`ReferenceBackground.learn_whole`, the first pass of the commands on
  files): the farthest range that recurs in ``whole_support_fraction`` of
  evenly spread scans, then the receding rule replayed over those scans in time
  order, so a range that the beam sees past for ``recede_time`` is not
  background — a person who stands 20 s of a 60 s recording is seen past
  for the other 40 s;
- the stream itself (:meth:`ReferenceBackground.foreground` from the first
  scan, live scanners): a first background after ``bootstrap_time`` (the
  farthest recurring range so far), refitted every ``bootstrap_time`` until
  ``learn_time``.

The last two adapt as they go: the background recedes to a farther surface
seen for ``recede_time``, and *absorbs* a nearer one (a chair moved in, a
door closed) that returns at one range for ``absorb_time`` of scans without
the beam seeing past it (occlusions by nearer things neither count nor
restart).  People standing still for less than ``absorb_time`` stay
foreground; someone who stands still longer becomes background until they
leave (then the background recedes within ``recede_time``).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from crowdscan.background.ranges import background_ranges, scan_period
from crowdscan.background.recede import NO_CANDIDATE as _NO_CANDIDATE
from crowdscan.background.recede import NO_RETURN as _NO_RETURN
from crowdscan.background.recede import band, replay_recede
from crowdscan.background.sample import EvenSample
from crowdscan.background.states import scanner_state
from crowdscan.background.streamfit import StreamFit
from crowdscan.errors import InputError, where
from crowdscan.params import check
from crowdscan.types import NS_PER_S, BoolArray, FloatArray, IntArray, Scan, Scanner


@dataclass(frozen=True)
class ReferenceParams:
    """Parameters of the reference background.

    Parameters
    ----------
    learn_time : float
        Seconds at the start of a stream whose scans the background is
        learned from (default 10 s): fitted to all scans so far every
        ``bootstrap_time``, the last time at ``learn_time``.
    bootstrap_time : float
        Seconds at the start of a stream after which the first background is
        fitted and foreground is reported (default 1 s; at least
        ``min_scans`` scans; ``>= learn_time``: one fit at ``learn_time``,
        the stream blind until then).
    absorb_time : float
        A surface nearer than the background that returns at one range
        (± margin / 2 of the mean of its returns) for this many seconds'
        worth of scans becomes background (default 30 s; 0 = never).  Scans
        in which something nearer hides it neither count nor restart; a scan
        that sees past it (by more than ``margin``) restarts.  A person
        standing still for less stays foreground.  Only for backgrounds
        learned from the recording itself (the stream or
        :meth:`ReferenceBackground.learn_whole`); one learned from an empty
        recording (:meth:`ReferenceBackground.learn`) never absorbs.
    whole_support_fraction : float
        ``support_fraction`` of :meth:`ReferenceBackground.learn_whole`
        (default 0.025): over a whole recording a wall seen through a crowd
        5 % of the time must be background on every beam, and a binomial
        share of 5 % falls below 0.05 on half of them; the returns of people
        passing at ever other ranges stay far below 2.5 % in any 8 cm band.
    whole_majority : float
        In the first pass a range that a beam returns in more than this share
        of the scans (default 0.5) starts as its background instead of the
        farthest candidate, and recedes only if the beam sees past it for
        ``recede_time`` uninterrupted by it: a depth edge or a surface near
        the range limit whose returns toggle between two ranges every few
        scans keeps its nearer range, so it does not flicker as foreground,
        whereas someone who stood there most of the recording and left is
        seen past for long enough.
    whole_scans : int
        :meth:`ReferenceBackground.learn_whole` keeps at most this many scans
        per scanner, evenly spread over the recording (default 2000: every
        scan of 60 s at 30 Hz; 2000 × 1081 beams × 8 bytes = 17 MB).
    min_scans : int
        Fewest scans per scanner to learn from (default 10); fewer → InputError.
    support_fraction : float
        A range is a background candidate when at least this fraction of the
        beam's valid (non-NaN) learning returns lie within ``margin / 2`` of
        it (default 0.05); the background is the *farthest* candidate.  People
        only ever shorten a beam, so a wall seen through a dense crowd 5 % of
        the time still wins, and a surface near the range limit that returns
        only now and then is still background.
    min_support : int
        And at least this many returns (default 3), so that a single stray
        far return is never background.
    margin : float
        Constant part of the foreground margin, metres (default 0.08).
    range_factor : float
        Range-proportional part of the margin (default 0.003 = 3 mm per metre),
        for the range noise and beam divergence that grow with distance.
    recede_time : float
        The background may only ever *recede*: a beam that returns from beyond
        its background (by more than the margin), at one range (± margin / 2),
        in this many seconds' worth of scans takes that farther surface as
        its background (default 1 s; 0 = never adapt, [C]'s fixed reference).
        This repairs the beams on which someone stood during the whole
        learning window, without ever letting people become background:
        people only shorten a beam.  The count survives occlusions (shorter
        returns), restarts on a return beyond the background at another range
        and is cancelled by a return on the background itself (so a surface
        near the range limit that comes and goes keeps its background).  A
        run of no-returns (``+inf``) recedes the background to ``+inf``
        after ``recede_inf_time``.
    recede_inf_time : float
        Seconds of no-returns (uninterrupted by the background itself) that
        recede to ``+inf`` a background near the range limit (beyond
        ``limit_fraction · range_max``; default 5 s: such a wall drops out
        for a while now and then).  Nearer backgrounds take ``recede_time``.
    limit_fraction : float
        See ``recede_inf_time`` (default 0.9).
    """

    learn_time: float = 10.0
    bootstrap_time: float = 1.0
    absorb_time: float = 30.0
    whole_support_fraction: float = 0.025
    whole_majority: float = 0.5
    whole_scans: int = 2000
    min_scans: int = 10
    support_fraction: float = 0.05
    min_support: int = 3
    margin: float = 0.08
    range_factor: float = 0.003
    recede_time: float = 1.0
    recede_inf_time: float = 5.0
    limit_fraction: float = 0.9

    def __post_init__(self) -> None:
        check(self.learn_time >= 0.0, f"learn_time = {self.learn_time} must be >= 0")
        check(self.bootstrap_time >= 0.0,
              f"bootstrap_time = {self.bootstrap_time} must be >= 0")
        check(self.absorb_time >= 0.0, f"absorb_time = {self.absorb_time} must be >= 0")
        check(0.0 <= self.whole_support_fraction <= 1.0,
              f"whole_support_fraction = {self.whole_support_fraction} must be in [0, 1]")
        check(0.0 < self.whole_majority <= 1.0,
              f"whole_majority = {self.whole_majority} must be in (0, 1]")
        check(self.whole_scans >= max(self.min_scans, 2),
              f"whole_scans = {self.whole_scans} must be >= min_scans = {self.min_scans}")
        check(self.min_scans >= 1, f"min_scans = {self.min_scans} must be >= 1")
        check(0.0 <= self.support_fraction <= 1.0,
              f"support_fraction = {self.support_fraction} must be in [0, 1]")
        check(self.min_support >= 1, f"min_support = {self.min_support} must be >= 1")
        check(self.margin > 0.0, f"margin = {self.margin} must be > 0")
        check(0.0 <= self.range_factor < 1.0,
              f"range_factor = {self.range_factor} must be in [0, 1)")
        check(self.recede_time >= 0.0, f"recede_time = {self.recede_time} must be >= 0")
        check(self.recede_inf_time >= self.recede_time,
              f"recede_inf_time = {self.recede_inf_time} must be >= recede_time = "
              f"{self.recede_time}")
        check(0.0 < self.limit_fraction <= 1.0,
              f"limit_fraction = {self.limit_fraction} must be in (0, 1]")


#: a stream's learning scans are merged into its sorted returns every this many scans
MERGE_EVERY = 8
_MIN_REPLAY = 3
"""Fewest scans of the first pass's sample that recede a background (sparse samples)."""


@dataclass
class _State:
    scanner: Scanner
    first_ns: int | None = None
    # the scans learned from so far, until learn_time (sorted for the refits)
    learner: StreamFit | None = None
    # a stream that has its bootstrap background and still collects for the refit
    learning: bool = False
    next_fit: float = 0.0                    # seconds after first_ns
    period: float = 0.0
    background: FloatArray | None = None
    # foreground iff range < threshold (NaN/inf compare False): one comparison per scan
    threshold: FloatArray | None = None
    # receding: returns beyond `beyond` are counted towards candidate far surfaces
    beyond: FloatArray | None = None
    n_recede: int = 0
    n_recede_inf: int = 0
    n_absorb: int = 0
    near_limit: BoolArray | None = None


@dataclass
class _Block:
    """The receding state of a run of scanners' beams, concatenated in the model's order.

    One block per scanner (:meth:`ReferenceBackground.foreground`) and one of
    all scanners (:meth:`ReferenceBackground.foreground_frame`).  ``count`` and
    ``candidate`` are views of the model's arrays, so both kinds share them;
    the rest is gathered from the scanners' states, again when a background
    or the set of counting beams changed.
    """

    key: str | None                          # the scanner, or None for all
    names: tuple[str, ...]
    parts: tuple[slice, ...]                 # each scanner's beams within the block
    count: NDArray[np.int32]
    candidate: FloatArray
    near_count: NDArray[np.int32]            # absorbing: hits of a nearer candidate surface
    near_candidate: FloatArray
    threshold: FloatArray = field(default_factory=lambda: np.zeros(0))
    beyond: FloatArray = field(default_factory=lambda: np.zeros(0))
    near_limit: BoolArray = field(default_factory=lambda: np.zeros(0, np.bool_))
    n_recede: IntArray = field(default_factory=lambda: np.zeros(0, np.int64))
    n_recede_inf: IntArray = field(default_factory=lambda: np.zeros(0, np.int64))
    n_absorb: IntArray = field(default_factory=lambda: np.zeros(0, np.int64))
    n_min: int = 0                           # the smallest n_recede: no count below recedes
    absorb_min: int = 0                      # the smallest n_absorb (0: some scanner never)
    backgrounds: int = -1                    # the model's change counters it was built at
    memberships: int = -1
    # the beams with count > 0, ascending, and their threshold and beyond: the few that the
    # cancel test of each scan needs
    counting: IntArray = field(default_factory=lambda: np.zeros(0, np.int64))
    counting_threshold: FloatArray = field(default_factory=lambda: np.zeros(0))
    counting_beyond: FloatArray = field(default_factory=lambda: np.zeros(0))


class ReferenceBackground:
    """Per-beam reference background for several scanners (SPEC.md §2.1).

    Three starts (module docstring): :meth:`learn` from separate (ideally
    empty) scans, :meth:`learn_whole` from the whole recording before it is
    judged, or none — the stream learns by itself: :meth:`foreground` returns
    all False for a scanner's first ``bootstrap_time`` seconds (they cannot
    be judged retroactively in a stream), then judges every scan.
    :meth:`foreground_frame` judges one scan of every scanner in one pass
    (the pipeline's path once all have learned).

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
        # receding and absorbing counts of all beams of all scanners, one array each: the
        # blocks view them
        self._order = tuple(self._states)
        stops = np.cumsum([s.scanner.n_beams for s in self._states.values()]).tolist()
        self._parts = {name: slice(stop - s.scanner.n_beams, stop)
                       for (name, s), stop in zip(self._states.items(), stops, strict=True)}
        n = stops[-1] if stops else 0
        self._count = np.zeros(n, dtype=np.int32)
        self._candidate = np.full(n, _NO_CANDIDATE)
        self._near_count = np.zeros(n, dtype=np.int32)
        self._near_candidate = np.full(n, _NO_CANDIDATE)
        # absorbing nearer surfaces: for backgrounds learned from the recording itself
        self._absorbing = self.params.absorb_time > 0
        self._blocks: dict[str | None, _Block] = {}
        self._n_ready = 0
        self._n_learning = 0
        self._frame_scanners: tuple[Scanner, ...] = ()
        # bumped when a background changes / a beam starts or stops counting: blocks built
        # before are stale
        self._backgrounds = 0
        self._memberships = 0

    # -- learning ---------------------------------------------------------
    def _state(self, scan: Scan) -> _State:
        return scanner_state(self._states, scan)

    def _set_background(self, state: _State, bg: FloatArray) -> None:
        bg.setflags(write=False)
        state.background = bg
        state.threshold, state.beyond, state.near_limit = band(bg, self.params,
                                                               state.scanner.range_max)
        self._backgrounds += 1

    def _fit(self, state: _State, stack: FloatArray, index: int | None,
             stamps: Sequence[int] | IntArray = (), *, stride: int = 1,
             support_fraction: float | None = None, majority: float | None = None) -> None:
        """Fit ``state``'s background to ``stack``, scans ``stride`` apart."""
        self._check_window(state, stack.shape[0], stack.size,
                           bool(np.isnan(stack).all()), index)
        self._take_fit(state, background_ranges(stack, self.params, support_fraction, majority),
                       scan_period(state.scanner, stamps, stride))

    def _check_window(self, state: _State, n_scans: int, n_returns: int, all_nan: bool,
                      index: int | None) -> None:
        name = state.scanner.name
        if n_scans < self.params.min_scans:
            raise InputError(f"{where(topic=name)}too few scans to learn a background: "
                             f"{n_scans} < min_scans = {self.params.min_scans}")
        if all_nan:
            raise InputError(f"{where(topic=name, index=index)}all {n_returns} returns "
                             f"of the learning window are invalid (NaN)")

    def _take_fit(self, state: _State, bg: FloatArray, period: float) -> None:
        """``bg`` as ``state``'s fitted background, counts for scans ``period`` apart."""
        if state.threshold is None:
            self._n_ready += 1
        self._set_background(state, bg)
        state.period = period
        self._set_counts(state, state.period)

    def _set_counts(self, state: _State, period: float) -> None:
        """The recede / absorb counts of ``state`` at scan ``period``; its counting restarts."""
        p = self.params
        state.n_recede = max(1, round(p.recede_time / period)) if p.recede_time > 0 else 0
        state.n_recede_inf = max(state.n_recede, round(p.recede_inf_time / period))
        state.n_absorb = max(1, round(p.absorb_time / period)) if p.absorb_time > 0 else 0
        part = self._parts[state.scanner.name]
        self._count[part] = 0
        self._candidate[part] = _NO_CANDIDATE
        self._near_count[part] = 0
        self._near_candidate[part] = _NO_CANDIDATE
        self._memberships += 1
        self._backgrounds += 1      # the blocks' counts per beam are stale

    def learn(self, scans: Iterable[Scan]) -> None:
        """Learn the background of every scanner seen in ``scans`` at once.

        Use an empty recording of the same scene, or any window in which each
        beam sees its background at least ``support_fraction`` of the time.
        The empty scene is taken as the truth: the background recedes but
        never absorbs a nearer surface (``absorb_time`` does not apply).

        Raises
        ------
        InputError
            Fewer than ``min_scans`` scans of a scanner, all returns invalid, or
            an unknown scanner.
        """
        stacks: dict[str, list[FloatArray]] = {}
        stamps: dict[str, list[int]] = {}
        for scan in scans:
            name = self._state(scan).scanner.name
            stacks.setdefault(name, []).append(scan.ranges)
            stamps.setdefault(name, []).append(scan.stamp_ns)
        if not stacks:
            raise InputError("too few scans to learn a background: no scans given")
        self._absorbing = False
        for name, rows in stacks.items():
            self._finish_learning(self._states[name])
            self._fit(self._states[name], np.stack(rows), None, stamps[name])

    def learn_whole(self, scans: Iterable[Scan]) -> None:
        """The first pass over a whole recording: its background before it is judged.

        Parameters
        ----------
        scans : iterable of Scan
            Every scan of the recording (any scanners of the model), in time
            order; read once.  At most ``whole_scans`` of each scanner are
            kept, evenly spread over the recording (:class:`EvenSample`).

        Notes
        -----
        Per beam, :func:`background_ranges` of the sample (the farthest range
        that recurs in ``whole_support_fraction`` of the scans, or the one
        that recurs in more than ``whole_majority``), then the
        receding rule replayed over the sample in time order, with counts of
        ``recede_time`` / ``recede_inf_time`` at the sample's period (at
        least 3 scans): a range that the beam sees past for that long is not
        background.  So what recurs in a sustained share of the time and is
        never seen through is background — a wall seen 5 % of the time
        through a crowd — and a person standing still part of the
        recording is not, even where nothing is behind them; a person
        standing still through the whole recording is (nothing tells them
        from furniture).  The background then adapts as a stream's does
        (recedes, absorbs after ``absorb_time``).

        Raises
        ------
        InputError
            Fewer than ``min_scans`` scans of a scanner, all returns invalid,
            an unknown scanner.
        """
        samples: dict[str, EvenSample] = {}
        for scan in scans:
            name = self._state(scan).scanner.name
            if name not in samples:
                samples[name] = EvenSample(self.params.whole_scans)
            samples[name].push(scan.ranges, scan.stamp_ns)
        if not samples:
            raise InputError("too few scans to learn a background: no scans given")
        self._absorbing = self.params.absorb_time > 0
        for name, sample in samples.items():
            state = self._states[name]
            self._finish_learning(state)
            stack, stamps = sample.rows()
            self._fit(state, stack, None, stamps, stride=sample.stride,
                      support_fraction=self.params.whole_support_fraction,
                      majority=self.params.whole_majority)
            if state.n_recede:
                self._replay(state, stack, state.period * sample.stride)

    def _replay(self, state: _State, stack: FloatArray, period: float) -> None:
        """Recede ``state``'s background over the rows of ``stack``, ``period`` apart.

        :func:`~crowdscan.background.recede.replay_recede`: what :meth:`_recede`
        of each row in turn does, at once; the counts restart after.
        """
        self._set_counts(state, period)
        n_recede = max(state.n_recede, _MIN_REPLAY)
        bg = state.background
        assert bg is not None
        new = replay_recede(stack, bg, self.params, state.scanner.range_max, n_recede,
                            max(state.n_recede_inf, n_recede))
        if not np.array_equal(new, bg):
            self._set_background(state, new)
        self._set_counts(state, state.period)

    def _finish_learning(self, state: _State) -> None:
        state.learner = None
        if state.learning:
            state.learning = False
            self._n_learning -= 1

    def ready(self, scanner: str) -> bool:
        """True once ``scanner`` has a background."""
        state = self._states.get(scanner)
        return state is not None and state.background is not None

    def period(self, scanner: str) -> float:
        """The scan period of ``scanner`` the counts were set for, seconds (0 before learning)."""
        state = self._states.get(scanner)
        return state.period if state is not None else 0.0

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

        Without a background learned beforehand the stream learns: for a
        scanner's first ``bootstrap_time`` seconds (and ``min_scans`` scans)
        the scans are stored and the result is all False; then a first
        background is fitted to them, which already judges that scan, and
        fitted again to all scans so far every ``bootstrap_time`` until
        ``learn_time`` (see :meth:`_collect`).  Every judged scan recedes and
        absorbs.

        Raises
        ------
        InputError
            When the learning window holds only invalid returns.
        """
        state = self._states.get(scan.scanner.name)
        if state is None or scan.ranges.shape[0] != state.scanner.n_beams:
            state = self._state(scan)   # raises the InputError
        if (state.threshold is None or state.learning) and not self._collect(state, scan):
            return np.zeros(scan.ranges.shape[0], dtype=np.bool_)
        assert state.threshold is not None
        r = scan.ranges
        block = self._block(state.scanner.name)
        if state.n_recede:
            self._recede(block, r)
            block = self._block(state.scanner.name)
        out: BoolArray = r < state.threshold
        if self._absorbing and state.n_absorb:
            self._absorb(block, r, out)
        return out

    def _collect(self, state: _State, scan: Scan) -> bool:
        """Store a learning scan, fit when it is time; False while there is no background.

        The first fit comes after ``bootstrap_time``, then one every
        ``bootstrap_time`` until ``learn_time``, each to all scans so far and
        replayed (as :meth:`learn_whole`): a beam that people hid in the first
        second gets its background as soon as it shows.
        """
        if state.first_ns is None:
            state.first_ns = scan.stamp_ns
            # merged every MERGE_EVERY scans, the scanners at other scans (the same fits)
            k = self._order.index(state.scanner.name)
            state.learner = StreamFit(state.scanner.n_beams, self.params.margin, MERGE_EVERY,
                                      k * max(1, MERGE_EVERY // len(self._order)))
        learner = state.learner
        assert learner is not None
        learner.add(scan.ranges, scan.stamp_ns)
        elapsed = (scan.stamp_ns - state.first_ns) / NS_PER_S
        p = self.params
        boot = min(p.bootstrap_time, p.learn_time)
        if elapsed < boot or learner.n_scans < p.min_scans:
            return state.threshold is not None
        final = elapsed >= p.learn_time
        if not final and state.threshold is not None and elapsed < state.next_fit:
            return True
        stack = learner.rows()
        part = self._parts[state.scanner.name]
        before = state.background
        near = self._near_count[part].copy(), self._near_candidate[part].copy()
        self._check_window(state, stack.shape[0], stack.size, learner.all_nan(), scan.index)
        self._take_fit(state, learner.fit(p), scan_period(state.scanner, learner.stamps()))
        if state.n_recede:
            self._replay(state, stack, state.period)
        if before is not None:
            # absorbing goes on where the refit kept the background
            bg = state.background
            assert bg is not None
            with np.errstate(invalid="ignore"):          # inf − inf: compared as equal
                same = (np.abs(bg - before) <= p.margin / 2) | (bg == before)
            self._near_count[part][same] = near[0][same]
            self._near_candidate[part][same] = near[1][same]
        if final:
            self._finish_learning(state)
        else:
            # keep collecting for the next fit
            state.next_fit = elapsed + max(boot, state.period)
            if not state.learning:
                state.learning = True
                self._n_learning += 1
        return True

    def foreground_frame(self, scans: Sequence[Scan]) -> tuple[FloatArray, BoolArray,
                                                               tuple[slice, ...]] | None:
        """:meth:`foreground` of one scan of every scanner at once, or None.

        Parameters
        ----------
        scans : sequence of Scan
            One scan per scanner of the model, in the model's scanner order.

        Returns
        -------
        (ranges, foreground, parts) or None
            The scans' ranges concatenated (N,), their foreground (N,) — what
            :meth:`foreground` of each scan returns, in one fresh array — and
            the slice of each scan; ``None`` (and nothing done) unless every
            scanner has a background and ``scans`` is one scan of each, in
            order: then call :meth:`foreground` per scan.  Scanners still
            learning (until ``learn_time``) store their scan and refit first,
            as :meth:`foreground` does.

        Notes
        -----
        Beam by beam the same operations as :meth:`foreground` per scan (every
        beam's test involves only that beam), on the concatenated beams: one
        pass instead of one per scanner, whose numpy calls were the cost.
        """
        if not scans or self._n_ready < len(self._order):
            return None
        scanners = tuple(scan.scanner for scan in scans)
        if scanners != self._frame_scanners:
            if tuple(s.name for s in scanners) != self._order or any(
                    s.n_beams != self._states[s.name].scanner.n_beams for s in scanners):
                return None
            self._frame_scanners = scanners
        if self._n_learning:
            for scan in scans:
                state = self._states[scan.scanner.name]
                if state.learning:
                    self._collect(state, scan)
        r = np.concatenate([scan.ranges for scan in scans])
        block = self._block(None)
        if block.n_min:
            self._recede(block, r)
            block = self._block(None)   # rebuilt if a background receded
        fg = r < block.threshold
        if self._absorbing and block.absorb_min:
            self._absorb(block, r, fg)
        return r, fg, block.parts

    def _block(self, name: str | None) -> _Block:
        """The up-to-date block of scanner ``name`` (learned), or of all scanners (None)."""
        block = self._blocks.get(name)
        if block is None:
            part = self._parts[name] if name is not None else slice(0, self._count.shape[0])
            names = (name,) if name is not None else self._order
            parts = tuple(slice(self._parts[n].start - part.start,
                                self._parts[n].stop - part.start) for n in names)
            block = self._blocks[name] = _Block(name, names, parts, self._count[part],
                                                self._candidate[part], self._near_count[part],
                                                self._near_candidate[part])
        if block.backgrounds != self._backgrounds:
            states = [self._states[n] for n in block.names]
            if len(states) == 1:
                st = states[0]
                assert st.threshold is not None and st.beyond is not None
                assert st.near_limit is not None
                block.threshold, block.beyond, block.near_limit = (st.threshold, st.beyond,
                                                                   st.near_limit)
            else:
                block.threshold = np.concatenate([st.threshold for st in states])
                block.beyond = np.concatenate([st.beyond for st in states])
                block.near_limit = np.concatenate([st.near_limit for st in states])
            n = [st.scanner.n_beams for st in states]
            block.n_recede = np.repeat([st.n_recede for st in states], n)
            block.n_recede_inf = np.repeat([st.n_recede_inf for st in states], n)
            block.n_absorb = np.repeat([st.n_absorb for st in states], n)
            block.n_min = min(st.n_recede for st in states)
            block.absorb_min = min(st.n_absorb for st in states)
            block.backgrounds = self._backgrounds
            block.memberships = -1
        if block.memberships != self._memberships:
            block.counting = block.count.nonzero()[0]
            block.counting_threshold = block.threshold.take(block.counting)
            block.counting_beyond = block.beyond.take(block.counting)
            block.memberships = self._memberships
        return block

    def _recede(self, block: _Block, r: FloatArray) -> None:
        """Count returns beyond the background; adopt a farther surface seen long enough.

        Works on the few beams involved (index arrays, ``take``), not on whole
        scans, and skips what cannot change: a scan usually has a beam or two
        counting, fewer beyond, and those keep their candidate and stay far
        below the count that recedes.
        """
        regroup = False
        counting = block.counting
        if counting.size:
            # the background itself showing again cancels the count (range-limit flicker)
            rc = r.take(counting)
            back = (rc >= block.counting_threshold) & (rc <= block.counting_beyond)
            if back.any():
                block.count[counting[back]] = 0
                regroup = True
        far = (r > block.beyond).nonzero()[0]      # NaN compares False; +inf counts
        if far.size:
            rf = np.minimum(r.take(far), _NO_RETURN)     # +inf as a finite sentinel
            cf = block.candidate.take(far)
            same = np.abs(rf - cf) <= self.params.margin / 2
            before = block.count.take(far)
            regroup |= not before.all()                 # a beam starts counting
            cnt = np.where(same, before + 1, 1)
            block.count[far] = cnt
            if not same.all():
                block.candidate[far] = np.where(same, cf, rf)
            if cnt.max() >= block.n_min:                 # n_recede <= n_recede_inf
                slow = (rf == _NO_RETURN) & block.near_limit.take(far)
                done = cnt >= np.where(slow, block.n_recede_inf.take(far),
                                       block.n_recede.take(far))
                if done.any():
                    self._adopt(block, far[done])
                    regroup = True
        if regroup:
            self._memberships += 1
            # this block's own counting beams, at once (the others' are stale now)
            self._block(block.key)

    def _adopt(self, block: _Block, beams: IntArray) -> None:
        """Take the receding candidates of ``beams`` (ascending, block indices) as background."""
        c = block.candidate[beams]
        self._set_beams(block, beams, np.where(c == _NO_RETURN, np.inf, c))

    def _set_beams(self, block: _Block, beams: IntArray, new: FloatArray) -> None:
        """Background ``new`` on ``beams`` (ascending, block indices); their counting restarts."""
        block.count[beams] = 0
        block.candidate[beams] = _NO_CANDIDATE
        block.near_count[beams] = 0
        block.near_candidate[beams] = _NO_CANDIDATE
        for name, part in zip(block.names, block.parts, strict=True):   # per scanner
            mine = (beams >= part.start) & (beams < part.stop)
            if mine.any():
                state = self._states[name]
                assert state.background is not None
                bg = state.background.copy()
                bg[beams[mine] - part.start] = new[mine]
                self._set_background(state, bg)

    def _absorb(self, block: _Block, r: FloatArray, fg: BoolArray) -> None:
        """Count foreground returns at one range; adopt a nearer surface seen long enough.

        Per beam a candidate range (the mean of its hits) and their number: a
        foreground return within ``margin / 2`` of the candidate is a hit;
        one beyond it by more than ``margin`` (or on a beam without
        candidate) starts a new candidate; a non-foreground return that far
        beyond it (the beam sees past: the background, or farther) clears
        it; nearer returns (something in front), the noise band in between
        and NaN change nothing.  Beams whose hits reach ``n_absorb`` take the
        candidate as background and are no longer foreground in ``fg``.
        """
        m = self.params.margin
        cand, cnt = block.near_candidate, block.near_count
        # the beams counting that are not foreground now: do they see past their candidate?
        counting = np.flatnonzero(cnt)
        if counting.size:
            rc = r.take(counting)
            gone = counting[~fg.take(counting) & (rc > cand.take(counting) + m)]  # NaN: False
            if gone.size:
                cnt[gone] = 0
                cand[gone] = _NO_CANDIDATE
        f = np.flatnonzero(fg)                   # foreground returns are finite
        if not f.size:
            return
        rf, cf = r.take(f), cand.take(f)
        new = rf > cf + m                        # also every beam without candidate
        if new.any():
            cnt[f[new]] = 1
            cand[f[new]] = rf[new]
        hit = np.abs(rf - cf) <= m / 2
        if not hit.any():
            return
        h = f[hit]
        ch = cnt.take(h) + 1
        cnt[h] = ch
        cand[h] = cf[hit] + (rf[hit] - cf[hit]) / ch
        done = h[ch >= block.n_absorb.take(h)]
        if done.size:
            fg[done] = False
            self._set_beams(block, done, cand[done].copy())
            self._memberships += 1

    def static(self, scan: Scan) -> BoolArray:
        """(n_beams,) True for finite returns that are not foreground (all False while learning)."""
        state = self._state(scan)
        if state.threshold is None:
            return np.zeros(scan.ranges.shape[0], dtype=np.bool_)
        out: BoolArray = np.isfinite(scan.ranges) & ~(scan.ranges < state.threshold)
        return out
