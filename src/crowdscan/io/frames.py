"""Assemble the scans of unsynchronised scanners into frames.

The rule (SPEC §1: "the set of the latest scans of all scanners within one
period"; scanners are not synchronised):

1. **Period.**  The frame period ``T`` follows the fastest scanner:
   ``FrameParams.period_s`` when given, otherwise the smallest over scanners
   of the median stamp difference of its first ``warmup_scans`` scans (falling
   back to the smallest positive ``scan_time`` when no scanner has two scans
   yet, then to 0.1 s).
2. **Closing.**  A frame opens with the first scan after the previous frame.
   It closes when a scanner that is already in it delivers its next scan,
   provided the frame is by then older than ``repeat_fraction · T``; that
   scan opens the next frame.  Same-rate scanners in any phase therefore give
   exactly one frame per period, each with one scan of every scanner (the
   scanner that opened a frame closes it one period later), and the fastest
   scanner sets the cadence without being singled out, so a drop-out of any
   scanner, the fastest included, never stalls the stream.  Stamp jitter up
   to ``(1 - repeat_fraction) · T`` is tolerated.
3. **Content.**  A frame holds, for each scanner, the newest scan received in
   it, in the order of the recording's scanners.  Every scan is in at
   most one frame; when a scanner produced two scans in one frame the older
   is dropped and counted in :attr:`FrameAssembler.dropped`.  A scanner with
   no scan in the frame is absent — nothing waits for a silent scanner.
4. **Time.**  ``Frame.stamp_ns`` is the newest scan's stamp; each scan keeps
   its own.  ``Frame.index`` counts frames from 0.
5. **Early close (live).**  With :attr:`FrameAssembler.expected` set (``crowdscan
   live`` sets it to the scanners that are sending), a frame also closes as
   soon as it holds a scan of every expected scanner, instead of waiting for
   the next frame's first scan.  Same-rate scanners give the same frames as
   by rule 2 (the scan that would have closed the frame opens the next one
   either way); only the frame's emission comes earlier, by up to a period.

Memory is bounded: at most one scan per scanner plus the warm-up buffer.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from crowdscan.params import check
from crowdscan.types import NS_PER_S, Frame, Scan, Scanner


@dataclass(frozen=True)
class FrameParams:
    """How scans become frames.

    Parameters
    ----------
    period_s : float
        Frame period in seconds; ``0`` (default) estimates it from the
        fastest scanner's stamps.
    repeat_fraction : float
        A scanner's next scan closes the frame once the frame is older than
        ``repeat_fraction · period``; an earlier one replaces its previous scan
        (counted as dropped).  Default 0.5: consecutive stamps may come up to
        half a period early.
    warmup_scans : int
        Scans buffered per scanner to estimate the period (default 20).
    """

    period_s: float = 0.0
    repeat_fraction: float = 0.5
    warmup_scans: int = 20

    def __post_init__(self) -> None:
        check(math.isfinite(self.period_s) and self.period_s >= 0.0,
              f"frames.period_s = {self.period_s}: must be >= 0 (0 = estimate)")
        check(0.0 < self.repeat_fraction <= 1.0,
              f"frames.repeat_fraction = {self.repeat_fraction}: must be in (0, 1]")
        check(self.warmup_scans >= 2, f"frames.warmup_scans = {self.warmup_scans}: must be >= 2")


def estimate_period(scans: Sequence[Scan], scanners: Sequence[Scanner]) -> float:
    """The fastest scanner's period in seconds, from stamps (median difference) or scan_time.

    Parameters
    ----------
    scans : sequence of Scan
        A prefix of the stream.
    scanners : sequence of Scanner

    Returns
    -------
    float
        Seconds, > 0.
    """
    best = math.inf
    for s in scanners:
        stamps = np.array(sorted(x.stamp_ns for x in scans if x.scanner.name == s.name),
                          dtype=np.int64)
        diffs = np.diff(stamps)
        diffs = diffs[diffs > 0]
        if diffs.size:
            best = min(best, float(np.median(diffs)) / NS_PER_S)
    if math.isfinite(best):
        return best
    times = [s.scan_time for s in scanners if s.scan_time > 0.0]
    return min(times) if times else 0.1


class FrameAssembler:
    """Push scans in stamp order, get frames (the rule in the module docstring).

    Parameters
    ----------
    scanners : sequence of Scanner
        The recording's scanners (fixes the order of scans in a frame).
    params : FrameParams, optional

    Attributes
    ----------
    dropped : dict of str to int
        Per scanner, scans replaced by a newer one in the same frame.
    period_s : float or None
        The period in use (``None`` until estimated).
    expected : frozenset of str or None
        Rule 5: close a frame as soon as it holds a scan of each of these
        scanners (``None``, the default: rule 2 only).
    """

    def __init__(self, scanners: Sequence[Scanner], params: FrameParams | None = None) -> None:
        self.params = params or FrameParams()
        self.scanners = tuple(scanners)
        self._order = {s.name: i for i, s in enumerate(self.scanners)}
        self.dropped = {s.name: 0 for s in self.scanners}
        self.period_s: float | None = self.params.period_s or None
        self._warm: list[Scan] = []
        self._pending: dict[str, Scan] = {}
        self._open_ns = 0
        self._repeat_ns = 0
        self._count = 0
        self.expected: frozenset[str] | None = None
        if self.period_s is not None:
            self._set_period(self.period_s)

    def _set_period(self, period: float) -> None:
        self.period_s = period
        self._repeat_ns = max(1, round(period * self.params.repeat_fraction * NS_PER_S))

    def _emit(self) -> Frame:
        scans = tuple(sorted(self._pending.values(), key=lambda s: self._order[s.scanner.name]))
        self._pending = {}
        frame = Frame(max(s.stamp_ns for s in scans), scans, self._count)
        self._count += 1
        return frame

    def _add(self, scan: Scan) -> list[Frame]:
        out = []
        name = scan.scanner.name
        if name in self._pending and scan.stamp_ns > self._open_ns + self._repeat_ns:
            out.append(self._emit())
        if not self._pending:
            self._open_ns = scan.stamp_ns
        if name in self._pending:
            self.dropped[name] += 1
        self._pending[name] = scan
        if self.expected and self.expected <= self._pending.keys():
            out.append(self._emit())    # rule 5: every expected scanner is in
        return out

    def push(self, scan: Scan) -> list[Frame]:
        """Add the next scan; return the frames it completed (usually 0 or 1)."""
        if self.period_s is None:
            self._warm.append(scan)
            if len(self._warm) < self.params.warmup_scans * len(self.scanners):
                return []
            return self._drain_warmup()
        return self._add(scan)

    def close_complete(self) -> list[Frame]:
        """Rule 5 now (after :attr:`expected` changed): the open frame, if it is complete."""
        if self.expected and self._pending and self.expected <= self._pending.keys():
            return [self._emit()]
        return []

    def _drain_warmup(self) -> list[Frame]:
        self._set_period(estimate_period(self._warm, self.scanners))
        warm, self._warm = self._warm, []
        return [f for s in warm for f in self._add(s)]

    def flush(self) -> list[Frame]:
        """End of stream: the frames still open."""
        out = self._drain_warmup() if self.period_s is None and self._warm else []
        if self._pending:
            out.append(self._emit())
        return out


def assemble_frames(
    scans: Iterable[Scan], scanners: Sequence[Scanner], params: FrameParams | None = None
) -> Iterator[Frame]:
    """Stream frames from scans given in stamp order (the rule in the module docstring).

    Parameters
    ----------
    scans : iterable of Scan
        In stamp order (as :meth:`Recording.scans` yields them).
    scanners : sequence of Scanner
        The recording's scanners.
    params : FrameParams, optional

    Yields
    ------
    Frame
    """
    assembler = FrameAssembler(scanners, params)
    for scan in scans:
        yield from assembler.push(scan)
    yield from assembler.flush()
