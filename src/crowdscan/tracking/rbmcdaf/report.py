"""The association a group step reports: the joint hypothesis of most posterior mass.

Under the particles' mixture a joint hypothesis ``h`` has the mass
``Σ_r w_r Π_t π_rt(h_t)`` (``w_r`` the weight of distinct particle ``r``,
``π`` the sampler's unnormalised terms, [C] eq. 23) — summed here exactly
over every valid hypothesis (:func:`exact_mode`).  Reporting one particle's
draw, or the mode of the 100 draws, carries the sampling noise that decided
overrides.  Only when the enumeration would be too costly (many targets or
measurements, many distinct particles) is the mode of the sampled draws
reported instead (:func:`sampled_mode`).
"""

from __future__ import annotations

import itertools

import numpy as np

from crowdscan.tracking.rbmcdaf.sampler import gated_scores
from crowdscan.types import BoolArray, FloatArray, IntArray

EXACT_CAP = 4096
"""Most candidate joint hypotheses ``(M + 1)^T`` :func:`hypotheses` enumerates."""
EXACT_WORK = 4_000
"""Most (distinct row, gated hypothesis) terms :func:`exact_mode` evaluates (≈ 20 µs of
gathers at 4 targets; the pipeline's groups need at most a few hundred)."""
DIRECT_CODES = 4096
"""Up to this many joint hypotheses ``(M + 1)^T`` a hypothesis is one small integer
code (a bincount over the codes finds the sampled mode; the group step's copies)."""
_HYPOTHESES: dict[tuple[int, int], IntArray] = {}


def hypotheses(n_t: int, n_m: int) -> IntArray | None:
    """Every valid joint association of ``n_t`` targets to ``n_m`` measurements.

    ``(H, n_t)`` int, the choice column of each target (0 none, ``1 + m``
    measurement ``m``), no measurement twice; memoised.  ``None`` when there
    are more than :data:`EXACT_CAP` candidates to enumerate.
    """
    key = (n_t, n_m)
    out = _HYPOTHESES.get(key)
    if out is None:
        if (n_m + 1) ** n_t > EXACT_CAP:
            return None
        grid = np.array(list(itertools.product(range(n_m + 1), repeat=n_t)), dtype=np.int64)
        grid = grid.reshape(-1, n_t)
        ok = np.ones(grid.shape[0], dtype=bool)
        for a in range(n_t):
            for b in range(a + 1, n_t):
                ok &= (grid[:, a] == 0) | (grid[:, a] != grid[:, b])
        out = grid[ok]
        out.setflags(write=False)
        _HYPOTHESES[key] = out
    return out


def exact_mode(loglik: FloatArray, gate: BoolArray, inverse: IntArray, log_weight: FloatArray,
               log_extra: FloatArray | None, p_detect: FloatArray, clutter_density: float
               ) -> tuple[IntArray, float] | None:
    """The joint hypothesis of most posterior mass under the particles' mixture, exactly.

    ``loglik``, ``gate`` and a 3-D ``log_extra`` ``(U, T, M)`` per distinct row
    (particle ``p``'s is ``inverse[p]``), ``log_weight (P,)`` the particles'
    prior weights.  Returns the hypothesis (measurement per target, ``-1``
    none) and its share of the mass, or ``None`` when there are too many rows
    × hypotheses (above :data:`EXACT_WORK`).
    """
    U, T, M = loglik.shape
    hyp = hypotheses(T, M)
    if hyp is None:
        return None
    ext = np.empty((U, T, M + 1))
    ext[:, :, 0] = np.log1p(-p_detect)[None, :]
    ext[:, :, 1:] = gated_scores(loglik, gate, log_extra, p_detect, clutter_density)
    # only the hypotheses whose pairs some row allows can have mass
    some = np.logical_or.reduce(np.isfinite(ext), axis=0)
    hyp = hyp[some[np.arange(T)[None, :], hyp].all(axis=1)]
    if U * hyp.shape[0] > EXACT_WORK:
        return None
    logl = ext[:, np.arange(T)[None, :], hyp].sum(axis=2)              # (U, H)
    # a row's weight is its particles' (relative to the largest; never 0 for a
    # row that has particles, floored against underflow)
    wr = np.bincount(inverse, weights=np.exp(log_weight - log_weight.max()), minlength=U)
    total = np.log(np.maximum(wr, 1e-300))[:, None] + logl
    mass = np.exp(total - total.max()).sum(axis=0)
    k = int(mass.argmax())
    return hyp[k] - 1, float(mass[k] / mass.sum())


def sampled_mode(assoc: IntArray, log_weight: FloatArray, n_m: int) -> tuple[IntArray, float]:
    """The joint hypothesis with the most weight among the particles' draws, and that weight.

    ``assoc (P, T)`` the sampled associations, ``log_weight (P,)`` the
    particles' normalised posterior weights, ``n_m`` the measurements.  The
    estimate of :func:`exact_mode`'s mass with the noise of the draws.
    """
    n_t = assoc.shape[1]
    width = n_m + 1
    if width**n_t <= DIRECT_CODES:
        # few possible hypotheses: the weights summed per code directly (a
        # bincount adds them particle by particle, as on unique's inverse),
        # the first code of the largest mass decoded (argmax: the lowest, as
        # among unique's sorted codes)
        code = (assoc + 1) @ (width ** np.arange(n_t, dtype=np.int64))
        mass = np.bincount(code, weights=np.exp(log_weight))
        c = int(mass.argmax())
        best = np.array([(c // width**t) % width - 1 for t in range(n_t)], dtype=np.int64)
    elif n_t * np.log2(max(width, 2)) < 62:
        # each hypothesis as one integer: a 1-D unique is far cheaper than axis=0
        code = (assoc + 1) @ (width ** np.arange(n_t, dtype=np.int64))
        ucode, first, inv = np.unique(code, return_index=True, return_inverse=True)
        mass = np.bincount(inv.reshape(-1), weights=np.exp(log_weight), minlength=ucode.size)
        best = assoc[first[int(np.argmax(mass))]].astype(np.int64)
    else:
        uniq, inv = np.unique(assoc, axis=0, return_inverse=True)
        mass = np.bincount(inv.reshape(-1), weights=np.exp(log_weight), minlength=uniq.shape[0])
        best = uniq[int(np.argmax(mass))].astype(np.int64)
    return best, float(mass.max())
