"""Zones: how many people were in each, frame by frame and per bin, and how long they stayed.

*Occupancy* of a zone in a frame is the number of rows (people) of that
frame inside its polygon; per time bin the maximum and the mean over the
bin's frames, and the person-seconds (Σ occupancy × the frame's time).

A *visit* is a run of one person's consecutive rows inside the zone; a
person outside for less than ``[analysis] visit_gap`` seconds between two
runs is still on the same visit.  ``entry`` / ``exit`` are the first and
last inside row's times and ``duration = exit − entry``; a visit is
*complete* when the person was seen outside the zone both before and after
it (not when it began with their first row or ended with their last: the
track began or ended inside, or the recording did).

Vectorised over the rows; the only loop is over the zones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdscan.analytics.samples import Bins, Samples, Timeline
from crowdscan.analytics.zones import Zone
from crowdscan.types import BoolArray, FloatArray, IntArray


@dataclass(frozen=True, eq=False)
class Occupancy:
    """Per zone: people in it in every frame, and per bin.

    Parameters
    ----------
    per_frame : (Z, F) int64
    bin_max : (Z, B) int64
    bin_mean : (Z, B) float64
        Mean over the frames in the bin (NaN for a bin without frames).
    person_seconds : (Z, B) float64
    """

    per_frame: IntArray
    bin_max: IntArray
    bin_mean: FloatArray
    person_seconds: FloatArray


@dataclass(frozen=True, eq=False)
class Visits:
    """Every visit of every zone, by zone, person and entry.

    Parameters
    ----------
    zone, person : (V,) int64
    entry, exit, duration : (V,) float64
        Seconds.
    complete : (V,) bool
    """

    zone: IntArray
    person: IntArray
    entry: FloatArray
    exit: FloatArray
    duration: FloatArray
    complete: BoolArray

    def __len__(self) -> int:
        return int(self.zone.shape[0])


def inside_zones(samples: Samples, zones: tuple[Zone, ...]) -> BoolArray:
    """(Z, N) whether each row lies in each zone."""
    xy = samples.xy
    return np.array([z.contains(xy) for z in zones], dtype=bool).reshape(len(zones), len(samples))


def occupancy(samples: Samples, inside: BoolArray, timeline: Timeline, bins: Bins) -> Occupancy:
    """Occupancy per frame and per bin of every zone (``inside`` from :func:`inside_zones`)."""
    n_z, n_f, n_b = inside.shape[0], len(timeline), len(bins)
    frame = timeline.frame_of(samples.time)
    per_frame = np.zeros((n_z, n_f), np.int64)
    zi, ri = np.nonzero(inside)
    np.add.at(per_frame, (zi, frame[ri]), 1)
    fbin = bins.index(timeline.times)
    frames_in_bin = np.bincount(fbin, minlength=n_b)
    bin_max = np.zeros((n_z, n_b), np.int64)
    total = np.zeros((n_z, n_b))
    ps = np.zeros((n_z, n_b))
    for z in range(n_z):
        np.maximum.at(bin_max[z], fbin, per_frame[z])
        total[z] = np.bincount(fbin, weights=per_frame[z], minlength=n_b)
        ps[z] = np.bincount(fbin, weights=per_frame[z] * timeline.dt, minlength=n_b)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(frames_in_bin > 0, total / np.maximum(frames_in_bin, 1), np.nan)
    return Occupancy(per_frame, bin_max, mean, ps)


def visits(samples: Samples, inside: BoolArray, visit_gap: float) -> Visits:
    """Every visit of every zone (module docstring)."""
    n = len(samples)
    parts: list[tuple[IntArray, IntArray, FloatArray, FloatArray, BoolArray]] = []
    first_row = np.r_[True, ~samples.same_next()] if n else np.zeros(0, bool)
    last_row = np.r_[~samples.same_next(), True] if n else np.zeros(0, bool)
    for z in range(inside.shape[0]):
        ins = inside[z]
        prev_in = np.r_[False, ins[:-1]] & ~first_row
        next_in = np.r_[ins[1:], False] & ~last_row
        starts = np.flatnonzero(ins & ~prev_in)
        stops = np.flatnonzero(ins & ~next_in)
        person = samples.person[starts]
        entry, exit_ = samples.time[starts], samples.time[stops]
        # runs of one person separated by less than visit_gap are one visit
        joins = np.r_[False, (person[1:] == person[:-1])
                      & (entry[1:] - exit_[:-1] < visit_gap)] if starts.size else \
            np.zeros(0, bool)
        head = np.flatnonzero(~joins)
        tail = np.r_[head[1:] - 1, starts.size - 1] if head.size else head
        complete = ~first_row[starts[head]] & ~last_row[stops[tail]]
        parts.append((np.full(head.size, z, np.int64), person[head], entry[head],
                      exit_[tail], complete))
    if not parts:
        z0 = np.zeros(0, np.int64)
        return Visits(z0, z0, np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, bool))
    zone, person, entry, exit_, complete = (np.concatenate(c) for c in zip(*parts, strict=True))
    return Visits(zone, person, entry, exit_, exit_ - entry, complete.astype(bool))
