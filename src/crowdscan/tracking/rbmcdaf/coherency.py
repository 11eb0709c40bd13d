"""Per-particle coherency: each particle's ``ln Z_coherency`` from the feet *it* gave its targets.

[C] eq. 16 scores a measurement by the coherency of the line from the
target's last foot to it.  Two hypotheses about who stepped where differ most
in that last foot, so each particle carries its own (``ParticleSet.anchor``)
and its coherency terms are computed from it.  The anchors of one target take
few distinct values over the particles, so the line integrals are evaluated
once per distinct (anchor, measurement) pair, and the particles with one
Gaussian row and one anchor per target are one sampling problem (a *class*).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from crowdscan.tracking.rbmcdaf.particles import classes
from crowdscan.types import FloatArray, IntArray

LogCoherency = Callable[[FloatArray, FloatArray], FloatArray]
"""``log_coherency(start (K, 2), end (K, 2)) -> (K,)``: ``ln Z_coherency`` of each line."""


def particle_coherency(anchor: FloatArray, z: FloatArray, base: FloatArray | None,
                       log_coherency: LogCoherency) -> FloatArray:
    """``base`` (T, M) plus each particle's ``ln Z_coherency`` from its own anchors: (P, T, M).

    ``anchor (P, T, 2)``, ``z (M, 2)``; where ``base`` is ``-inf`` (a pair
    outside the gate) the line is not evaluated.
    """
    lc, inv, _ = _anchor_lines(anchor, z, base, log_coherency)
    Pn, T = anchor.shape[0], anchor.shape[1]
    out: FloatArray = lc[inv.reshape(-1)].reshape(Pn, T, z.shape[0])
    if base is not None:
        out = out + np.asarray(base, dtype=np.float64)[None]
    return out


def coherency_rows(anchor: FloatArray, z: FloatArray, base: FloatArray | None,
                   log_coherency: LogCoherency, rows: IntArray
                   ) -> tuple[IntArray, IntArray, FloatArray]:
    """:func:`particle_coherency` once per distinct (Gaussian row, anchors) particle.

    ``rows (P,)``: each particle's distinct Gaussians.  Returns ``first (C,)``
    (one particle of each class), ``inverse (P,)`` (each particle's class) and
    the classes' terms ``(C, T, M)`` — particle ``p``'s are class
    ``inverse[p]``'s, bit for bit.
    """
    lc, inv, count = _anchor_lines(anchor, z, base, log_coherency)
    Pn, T = inv.shape
    # a class as mixed-radix digits: the row, then each target's anchor among
    # its own (the last target's digit the lowest)
    weight = [1] * T
    for t in range(T - 2, -1, -1):
        weight[t] = weight[t + 1] * int(count[t + 1])
    per_row = weight[0] * int(count[0])
    span = (int(rows.max()) + 1) * per_row
    if span < 2**62:
        label = rows * per_row + (inv - (np.cumsum(count) - count)) @ np.array(weight)
        first, inverse = classes(label, span)
    else:
        # (too many combinations for one integer: a class per particle)
        first = inverse = np.arange(Pn)
    out: FloatArray = lc.take(inv.take(first, axis=0).reshape(-1), axis=0).reshape(
        first.size, T, z.shape[0])
    if base is not None:
        out = out + np.asarray(base, dtype=np.float64)[None]
    return first, inverse, out


def _anchor_lines(anchor: FloatArray, z: FloatArray, base: FloatArray | None,
                  log_coherency: LogCoherency) -> tuple[FloatArray, IntArray, IntArray]:
    """The line integrals of :func:`particle_coherency` per distinct anchor.

    Returns ``lc (U, M)`` (``ln Z_coherency`` from each distinct anchor to each
    measurement; 0 where ``base`` is ``-inf``), ``inv (P, T)`` (each
    particle's anchor of each target, into ``lc``'s rows, which are sorted by
    target) and ``count (T,)`` (the distinct anchors of each target).  The
    distinct anchors are those of a per-target ``np.unique`` of ``x + iy``
    (sorted by target, ``x``, ``y``), found for all targets with one sort.
    """
    Pn, T = anchor.shape[0], anchor.shape[1]
    M = z.shape[0]
    key = (anchor[:, :, 0] + 1j * anchor[:, :, 1]).T.reshape(-1)     # (T·P,) target-major
    owner_all = np.repeat(np.arange(T), Pn)
    order = np.lexsort((key.imag, key.real, owner_all))
    ks, os_ = key.take(order), owner_all.take(order)
    new = np.empty(T * Pn, dtype=bool)
    new[0] = True
    np.not_equal(ks[1:], ks[:-1], out=new[1:])
    new[1:] |= os_[1:] != os_[:-1]
    uniq = np.stack([ks.real[new], ks.imag[new]], axis=1)            # (U, 2)
    slot = np.empty(T * Pn, dtype=np.int64)
    slot[order] = np.cumsum(new) - 1
    inv = slot.reshape(T, Pn).T                                      # (P, T) into uniq
    U = uniq.shape[0]
    start, end = np.repeat(uniq, M, axis=0), np.tile(z, (U, 1))      # (U·M, 2)
    need = None
    if base is not None:
        # a pair outside the gate has base −inf and stays −inf whatever its
        # coherency: only the gated pairs need the line integral
        owner = os_[new]                                                 # (U,) target
        need = np.isfinite(np.asarray(base, dtype=np.float64)[owner]).reshape(-1)
    if need is None or need.all():
        lc = np.asarray(log_coherency(start, end), dtype=np.float64).reshape(U, M)
    else:
        flat = np.zeros(U * M)
        if need.any():
            # the longest line of the full batch stays in it: every line is
            # padded to the batch's longest, and the padded length decides
            # how numpy sums a line's log intensities (so no bit changes)
            need[int(np.argmax(np.hypot(*(end - start).T)))] = True
            flat[need] = np.asarray(log_coherency(start[need], end[need]), dtype=np.float64)
        lc = flat.reshape(U, M)
    return lc, inv, np.bincount(os_[new], minlength=T)
