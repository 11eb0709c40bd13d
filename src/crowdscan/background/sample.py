"""An evenly spread sample of a stream of scans in bounded memory (the first pass's input)."""

from __future__ import annotations

import numpy as np

from crowdscan.types import FloatArray, IntArray


class EvenSample:
    """Every ``stride``-th row of a stream, at most ``capacity`` rows, ``stride`` doubling.

    The length of the stream need not be known: when the buffer is full every
    other row is dropped and the stride doubles, so the rows kept are always
    evenly spread over the whole stream (``stride`` apart, the first row
    first) and there are between ``capacity / 2`` and ``capacity`` of them
    once the stream is longer than ``capacity``.  Memory: ``capacity`` rows.

    Parameters
    ----------
    capacity : int
        At least 2.
    """

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self.stride = 1
        self.seen = 0
        self._rows: list[FloatArray] = []
        self._stamps: list[int] = []

    def push(self, ranges: FloatArray, stamp_ns: int) -> None:
        """Offer the stream's next row (kept by reference, not copied)."""
        k = self.seen
        self.seen += 1
        if k % self.stride:
            return
        if len(self._rows) == self.capacity:
            del self._rows[1::2], self._stamps[1::2]
            self.stride *= 2
            if k % self.stride:
                return
        self._rows.append(ranges)
        self._stamps.append(stamp_ns)

    def rows(self) -> tuple[FloatArray, IntArray]:
        """The rows kept stacked (n, n_beams) and their stamps (n,), in stream order."""
        return np.stack(self._rows), np.asarray(self._stamps, dtype=np.int64)

    def __len__(self) -> int:
        return len(self._rows)
