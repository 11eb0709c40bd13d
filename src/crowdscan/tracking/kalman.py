"""Constant-velocity Kalman filter and RTS smoother, pure and stackable over leading batch axes.

Every function takes means ``(..., 4)`` and covariances ``(..., 4, 4)`` with any
number of leading batch axes (targets; particles × targets for RBMC-DAF) and
returns new arrays; nothing is modified in place.  The measurement is the
position ``y = H x + r`` with ``H = [I₂ 0]`` (SPEC.md §5.1), so the
innovation covariance is a 2 × 2 matrix whose inverse and determinant are
written out in closed form (faster than ``np.linalg`` on tiny matrices and
exactly vectorised).

State ``x = [x, y, vx, vy]``; model ``x_k = A x_{k-1} + w``, ``A = [[I, dt I],
[0, I]]``, ``w ~ N(0, Q)`` with the continuous white-noise-acceleration ``Q``
of spectral density ``q`` (m² s⁻³):

    Q = q [[dt³/3 I, dt²/2 I], [dt²/2 I, dt I]]

:func:`rts_step` / :func:`rts_smooth` run the Rauch–Tung–Striebel smoother
backwards over filtered Gaussians (the offline stage,
:mod:`crowdscan.tracking.offline`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from crowdscan.types import FloatArray

LOG_2PI = math.log(2.0 * math.pi)
_EYE4 = np.eye(4)
_EYE4.setflags(write=False)


def transition(dt: ArrayLike) -> FloatArray:
    """The constant-velocity transition ``A``.

    Parameters
    ----------
    dt : float or (...,) ndarray
        Time step(s) in seconds.

    Returns
    -------
    (..., 4, 4) ndarray
    """
    d = np.asarray(dt, dtype=np.float64)
    A = np.broadcast_to(np.eye(4), (*d.shape, 4, 4)).copy()
    A[..., 0, 2] = d
    A[..., 1, 3] = d
    return A


def process_noise(dt: ArrayLike, q: ArrayLike) -> FloatArray:
    """White-noise-acceleration process covariance ``Q(dt)``.

    Parameters
    ----------
    dt : float or (...,) ndarray
        Time step(s) in seconds.
    q : float or (...,) ndarray
        Acceleration spectral density, m² s⁻³ (broadcast with ``dt``).

    Returns
    -------
    (..., 4, 4) ndarray

    Notes
    -----
    SPEC.md §5.1; the discretisation of a continuous white acceleration
    (Bar-Shalom, *Estimation with Applications to Tracking*, §6.2.2).
    """
    d, qq = np.broadcast_arrays(np.asarray(dt, np.float64), np.asarray(q, np.float64))
    Q = np.zeros((*d.shape, 4, 4))
    pp = qq * d**3 / 3.0
    pv = qq * d**2 / 2.0
    vv = qq * d
    for i in (0, 1):
        Q[..., i, i] = pp
        Q[..., i, i + 2] = pv
        Q[..., i + 2, i] = pv
        Q[..., i + 2, i + 2] = vv
    return Q


def predict(mean: ArrayLike, cov: ArrayLike, dt: ArrayLike, q: ArrayLike
            ) -> tuple[FloatArray, FloatArray]:
    """Kalman prediction ``x⁻ = A x``, ``P⁻ = A P Aᵀ + Q``.

    Parameters
    ----------
    mean : (..., 4) ndarray
    cov : (..., 4, 4) ndarray
    dt : float or (...,) ndarray
        Time step(s), seconds; broadcast against the batch axes.
    q : float or (...,) ndarray
        Acceleration spectral density, m² s⁻³.

    Returns
    -------
    mean : (..., 4) ndarray
    cov : (..., 4, 4) ndarray

    Notes
    -----
    [C] eq. 19–20 (the analytic prediction of each particle's Gaussian).
    Written element-wise rather than as ``A @ P @ A.T`` so that a batch of
    thousands of targets costs a few array operations.
    """
    m = np.asarray(mean, dtype=np.float64)
    P = np.asarray(cov, dtype=np.float64)
    if isinstance(dt, float) and isinstance(q, float):
        # the common call (one time step for the batch) without the array checks
        return _predict_scalar(m, P, float(dt), float(q))
    d = np.asarray(dt, dtype=np.float64)
    if d.ndim == 0 and np.ndim(q) == 0:
        return _predict_scalar(m, P, float(d), float(q))  # type: ignore[arg-type]
    dm = d[..., None] if d.ndim else d
    out_m = m.copy()
    out_m[..., 0:2] = m[..., 0:2] + dm * m[..., 2:4]
    # A P Aᵀ with A = [[I, dI], [0, I]] in 2 × 2 blocks
    dP = d[..., None, None] if d.ndim else d
    Ppp, Ppv = P[..., 0:2, 0:2], P[..., 0:2, 2:4]
    Pvp, Pvv = P[..., 2:4, 0:2], P[..., 2:4, 2:4]
    out_P = np.empty(np.broadcast_shapes(P.shape, np.shape(dP)))
    out_P[..., 0:2, 0:2] = Ppp + dP * (Ppv + Pvp) + dP * dP * Pvv
    out_P[..., 0:2, 2:4] = Ppv + dP * Pvv
    out_P[..., 2:4, 0:2] = Pvp + dP * Pvv
    out_P[..., 2:4, 2:4] = Pvv
    out_P = out_P + process_noise(d, q)
    return out_m, out_P


class _Noise(NamedTuple):
    """One ``(dt, q)``'s cached constants (read-only; see :func:`_noise_entry`)."""

    entries: list[float]    # Q's 16 entries, row-major, for _predict_small
    Q: FloatArray           # the same as a (16,) array
    factor: FloatArray      # (16,) the second product's factor: d d on Ppp, d elsewhere
    zero: float             # the zero z with z · d = −0.0 (sign of d's opposite)


_Q_CACHE: dict[tuple[float, ...], _Noise] = {}


def _noise_entry(d: float, q: float) -> _Noise:
    """``process_noise(d, q)`` and :func:`_predict_scalar`'s factors, memoised.

    Most predictions of a run use a handful of ``(dt, q)`` pairs (the frame
    period's few jittered values, ``±foot_lead`` with ``q = 0``); building
    ``Q`` took a fifth of a small batch's prediction.
    """
    # the signs too where they matter: -0.0 == 0.0 as a key, but Q(-0.0) holds -0.0
    key = (d, q) if d and q else (d, q, math.copysign(1.0, d), math.copysign(1.0, q))
    entry = _Q_CACHE.get(key)
    if entry is None:
        if len(_Q_CACHE) > 4096:
            _Q_CACHE.clear()
        Q = process_noise(d, q).reshape(16)
        factor = np.full(16, d)
        factor[_PP] = d * d
        for a in (Q, factor):
            a.setflags(write=False)
        entry = _Q_CACHE[key] = _Noise(Q.tolist(), Q, factor,
                                       -0.0 if math.copysign(1.0, d) > 0 else 0.0)
    return entry


_PP = np.array([0, 1, 4, 5])          # flat (row-major) indices of the 2 × 2 blocks
_PV, _VP, _VV = _PP + 2, _PP + 8, _PP + 10
# column 16 of the zero-padded (K, 17) covariance is the zero z (z · d = −0.0)
_FIRST = np.full(16, 16)       # Ppv on the Ppp entries, z elsewhere
_FIRST[_PP] = _PV
_SECOND = np.full(16, 16)      # Pvp on the Ppp entries, z elsewhere
_SECOND[_PP] = _VP
_VEL = np.full(16, 16)         # Pvv on the Ppp, Ppv and Pvp entries, z on Pvv's
_VEL[np.concatenate((_PP, _PV, _VP))] = np.tile(_VV, 3)


def _predict_scalar(m: FloatArray, P: FloatArray, d: float, q: float
                    ) -> tuple[FloatArray, FloatArray]:
    """:func:`predict` with one ``dt`` and ``q`` for the whole batch.

    The same floating-point operations element by element as the general
    path (so bit-identical results), all 16 entries at once in one
    expression ``((A + B) d + P) + E f + Q`` on ``(K, 16)`` rows: on the
    ``Ppp`` entries ``A, B, E = Ppv, Pvp, Pvv`` and ``f = d d``; on the
    others ``f = d`` and ``E = Pvv`` (``Ppv`` and ``Pvp``) or ``E = z``
    (``Pvv``), and ``A = B = z``, a zero signed so that ``z · d = −0.0``,
    which added to any float leaves it unchanged (also ``±0.0``).  Each
    entry is thus the general path's ``Ppv + d Pvv``, ``Pvv`` and so on,
    at a dozen numpy calls; on strided 2 × 2 views every operation cost
    several times more.  The cost (~8 µs) hardly depends on the batch
    size; up to ``_SMALL_ROWS`` Gaussians :func:`_predict_small` is cheaper.
    """
    if P.size <= 16 * _SMALL_ROWS:
        return _predict_small(m, P, d, q)
    out_m = m.copy()
    out_m[..., 0:2] += d * m[..., 2:4]
    noise = _noise_entry(d, q)
    P16 = np.ascontiguousarray(P).reshape(-1, 16)
    padded = np.empty((P16.shape[0], 17))
    padded[:, :16] = P16
    padded[:, 16] = noise.zero
    # take along axis 1, not fancy indexing: a third of the cost per call
    out = padded.take(_FIRST, axis=1)
    out += padded.take(_SECOND, axis=1)
    out *= d
    out += P16
    second = padded.take(_VEL, axis=1)
    second *= noise.factor
    out += second
    out += noise.Q
    return out_m, out.reshape(P.shape)


# up to this many Gaussians a prediction in Python floats beats the ~15 numpy calls
_SMALL_ROWS = 4


def _predict_small(m: FloatArray, P: FloatArray, d: float, q: float
                   ) -> tuple[FloatArray, FloatArray]:
    """:func:`_predict_scalar` for a few rows, in Python floats.

    Python float arithmetic is IEEE double arithmetic, one rounding per
    operation, so each entry is the same expression in the same order as the
    array path — ``((Ppv + Pvp) d + Ppp) + (d d) Pvv + Q`` and so on — and
    the results are bit-identical (signs of zero included), at a third of
    the cost of the numpy calls for one or two Gaussians (RBMC-DAF predicts
    many small groups).
    """
    (q00, q01, q02, q03, q10, q11, q12, q13,
     q20, q21, q22, q23, q30, q31, q32, q33) = _noise_entry(d, q).entries
    dd = d * d
    # flat lists: numpy converts them faster than nested ones (no shape discovery)
    out_m: list[float] = []
    for x, y, vx, vy in m.reshape(-1, 4).tolist():
        out_m += (x + d * vx, y + d * vy, vx, vy)
    out_P: list[float] = []
    # row-major 4 × 4: a = Ppp, b = Ppv, c = Pvp, e = Pvv (2 × 2 blocks)
    for (a00, a01, b00, b01, a10, a11, b10, b11,
         c00, c01, e00, e01, c10, c11, e10, e11) in P.reshape(-1, 16).tolist():
        out_P += (((b00 + c00) * d + a00) + dd * e00 + q00,
                  ((b01 + c01) * d + a01) + dd * e01 + q01,
                  (b00 + d * e00) + q02, (b01 + d * e01) + q03,
                  ((b10 + c10) * d + a10) + dd * e10 + q10,
                  ((b11 + c11) * d + a11) + dd * e11 + q11,
                  (b10 + d * e10) + q12, (b11 + d * e11) + q13,
                  (c00 + d * e00) + q20, (c01 + d * e01) + q21, e00 + q22, e01 + q23,
                  (c10 + d * e10) + q30, (c11 + d * e11) + q31, e10 + q32, e11 + q33)
    return (np.array(out_m, dtype=np.float64).reshape(m.shape),
            np.array(out_P, dtype=np.float64).reshape(P.shape))


# up to this many 2 × 2 matrices inv2 works in Python floats
_SMALL_INV = 4
# the adjugate of [[a, b], [c, d]] is [[d, -b], [-c, a]]: its entries' flat indices and signs
_ADJ = np.array([3, 1, 2, 0])
_ADJ_SIGN = np.array([1.0, -1.0, -1.0, 1.0])


def inv2(S: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Closed-form inverse and determinant of stacked 2 × 2 matrices.

    Parameters
    ----------
    S : (..., 2, 2) ndarray

    Returns
    -------
    inv : (..., 2, 2) ndarray
    det : (...,) ndarray
    """
    if S.size <= 4 * _SMALL_INV:
        # a few matrices: the same IEEE expressions in Python floats (bit-identical)
        # cost half the ~10 numpy calls below
        dets: list[float] = []
        adj: list[float] = []
        for s00, s01, s10, s11 in S.reshape(-1, 4).tolist():
            t = s00 * s11 - s01 * s10
            dets.append(t)
            adj += (s11 / t, -s01 / t, -s10 / t, s00 / t)
        return (np.array(adj, dtype=np.float64).reshape(S.shape),
                np.array(dets, dtype=np.float64).reshape(S.shape[:-2]))
    a, b, c, d = S[..., 0, 0], S[..., 0, 1], S[..., 1, 0], S[..., 1, 1]
    det = a * d - b * c
    # the adjugate gathered in one take (negation by × −1 is exact) and divided
    # in one operation: the same quotients d/det, −b/det, −c/det, a/det as four
    # divisions into an empty array, at a third of the calls
    flat = S.reshape(*S.shape[:-2], 4)
    inv = flat.take(_ADJ, axis=-1)
    inv *= _ADJ_SIGN
    inv /= det[..., None]
    return inv.reshape(S.shape), det


def innovation(mean: ArrayLike, cov: ArrayLike, z: ArrayLike, R: ArrayLike
               ) -> tuple[FloatArray, FloatArray]:
    """Innovation ``ν = z − H x`` and its covariance ``S = H P Hᵀ + R``.

    Parameters
    ----------
    mean : (..., 4) ndarray
    cov : (..., 4, 4) ndarray
    z : (..., 2) ndarray
        Measurement(s), broadcast against the batch axes (e.g. means
        ``(N, 1, 4)`` against measurements ``(1, M, 2)`` gives all pairs).
    R : (..., 2, 2) ndarray
        Measurement noise covariance(s).

    Returns
    -------
    nu : (..., 2) ndarray
    S : (..., 2, 2) ndarray
    """
    m = np.asarray(mean, dtype=np.float64)
    P = np.asarray(cov, dtype=np.float64)
    nu = np.asarray(z, dtype=np.float64) - m[..., 0:2]
    S = P[..., 0:2, 0:2] + np.asarray(R, dtype=np.float64)
    return nu, S


def mahalanobis2_det(mean: ArrayLike, cov: ArrayLike, z: ArrayLike, R: ArrayLike
                     ) -> tuple[FloatArray, FloatArray]:
    """``νᵀ S⁻¹ ν`` and ``det S`` of measurement(s) against prediction(s).

    Shapes as in :func:`innovation`; both are of the broadcast batch shape
    ``(...)``.  A gate and the likelihood of the pairs inside it share them
    (:func:`mahalanobis2`, :func:`log_density`).
    """
    nu, S = innovation(mean, cov, z, R)
    Si, det = inv2(S)
    d2: FloatArray = np.einsum("...i,...ij,...j->...", nu, Si, nu)
    return d2, det


def mahalanobis2(mean: ArrayLike, cov: ArrayLike, z: ArrayLike, R: ArrayLike) -> FloatArray:
    """Squared Mahalanobis distance ``νᵀ S⁻¹ ν`` of measurement(s) to prediction(s).

    Shapes as in :func:`innovation`; returns the broadcast batch shape ``(...)``.
    Used for gating (a χ² with 2 degrees of freedom under the model).
    """
    return mahalanobis2_det(mean, cov, z, R)[0]


def log_likelihood(mean: ArrayLike, cov: ArrayLike, z: ArrayLike, R: ArrayLike) -> FloatArray:
    """Log predictive likelihood ``ln N(z; H x⁻, H P⁻ Hᵀ + R)``.

    Shapes as in :func:`innovation`; returns the broadcast batch shape ``(...)``.

    Notes
    -----
    ``Z_position`` of [C] eq. 15 (SPEC.md §5.2); the Gaussian factor of the
    Rao-Blackwellised predictive likelihood of [C] eq. 23.
    """
    return log_density(*mahalanobis2_det(mean, cov, z, R))


def log_density(d2: FloatArray, det: FloatArray) -> FloatArray:
    """``ln N`` of a 2-D Gaussian, ``−½ (d² + ln det S) − ln 2π``.

    Parameters
    ----------
    d2 : (...) ndarray
        Squared Mahalanobis distances ``νᵀ S⁻¹ ν``.
    det : (...) ndarray
        ``det S``.
    """
    out: FloatArray = -0.5 * (d2 + np.log(det)) - LOG_2PI
    return out


def predictive_likelihood(mean: ArrayLike, cov: ArrayLike, z: ArrayLike, R: ArrayLike
                          ) -> FloatArray:
    """``N(z; H x⁻, H P⁻ Hᵀ + R)``; ``exp`` of :func:`log_likelihood`."""
    return np.exp(log_likelihood(mean, cov, z, R))


# from this many Gaussians update copies its transposed operands first
_COPY_ROWS = 8


def update(mean: ArrayLike, cov: ArrayLike, z: ArrayLike, R: ArrayLike
           ) -> tuple[FloatArray, FloatArray]:
    """Kalman update with a position measurement.

    Parameters
    ----------
    mean : (..., 4) ndarray
        Predicted means.
    cov : (..., 4, 4) ndarray
        Predicted covariances.
    z : (..., 2) ndarray
        Measurements, one per batch element.
    R : (..., 2, 2) ndarray
        Their noise covariances.

    Returns
    -------
    mean : (..., 4) ndarray
    cov : (..., 4, 4) ndarray

    Notes
    -----
    ``K = P Hᵀ S⁻¹``, ``x⁺ = x⁻ + K ν``, ``P⁺ = (I − K H) P (I − K H)ᵀ + K R Kᵀ``
    (Joseph form, which stays symmetric positive definite in floating point).
    [C] §6.2 and the per-particle update of §6.3.2.
    """
    m = np.asarray(mean, dtype=np.float64)
    P = np.asarray(cov, dtype=np.float64)
    Rm = np.asarray(R, dtype=np.float64)
    # innovation() written out: the update is called for a few rows at a time,
    # where every call's overhead counts
    nu = np.asarray(z, dtype=np.float64) - m[..., 0:2]
    Si, _ = inv2(P[..., 0:2, 0:2] + Rm)
    K = P[..., :, 0:2] @ Si                                # P Hᵀ S⁻¹, (..., 4, 2)
    new_m = m + np.einsum("...ij,...j->...i", K, nu)
    # I − K H: the identity's first two columns minus K written straight into place
    IKH = np.empty((*K.shape[:-2], 4, 4))
    np.subtract(_EYE4[:, 0:2], K, out=IKH[..., :, 0:2])
    IKH[..., :, 2:4] = _EYE4[:, 2:4]
    IKHt, Kt = IKH.swapaxes(-1, -2), K.swapaxes(-1, -2)
    if K.size >= 8 * _COPY_ROWS:
        # matmul on a transposed (strided) operand costs more than a copy plus a
        # matmul on contiguous rows for a few dozen Gaussians; the products are the
        # same (the kernel's sums run in the same order whatever the layout)
        IKHt, Kt = IKHt.copy(), Kt.copy()
    joseph = IKH @ P @ IKHt
    joseph += K @ Rm @ Kt
    # symmetrised into a new array (adding a transposed view of itself in place
    # makes numpy copy the operand first)
    new_P = joseph + joseph.swapaxes(-1, -2)
    new_P *= 0.5
    return new_m, new_P


def update_lagged(mean: ArrayLike, cov: ArrayLike, z: ArrayLike, R: ArrayLike, lag: float
                  ) -> tuple[FloatArray, FloatArray]:
    """Kalman update with a measurement of where the position was ``lag`` seconds ago.

    Parameters
    ----------
    mean, cov, z, R
        As in :func:`update`; ``z`` measures ``H F(−lag) x``.
    lag : float
        Seconds (e.g. the tracker's ``foot_lead``: its state leads the body).

    Returns
    -------
    mean : (..., 4) ndarray
    cov : (..., 4, 4) ndarray

    Notes
    -----
    The update is done on ``F(−lag) x, F(−lag) P F(−lag)ᵀ`` with ``H = [I 0]``
    and mapped back by ``F(lag)``: a linear map without process noise, so
    exact (``F(lag) F(−lag) = I``).
    """
    m, P = predict(mean, cov, -lag, 0.0)
    m, P = update(m, P, z, R)
    return predict(m, P, lag, 0.0)


def rts_gain(mean: ArrayLike, cov: ArrayLike, dt: ArrayLike, q: ArrayLike
             ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The prediction of a filtered Gaussian and the RTS gain back to it.

    Parameters
    ----------
    mean : (..., 4) ndarray
        Filtered mean ``x_{k|k}``.
    cov : (..., 4, 4) ndarray
        Filtered covariance ``P_{k|k}``.
    dt : float or (...,) ndarray
        Seconds to the next step (>= 0).
    q : float or (...,) ndarray
        Acceleration spectral density, m² s⁻³.

    Returns
    -------
    pred_mean : (..., 4) ndarray
        ``x⁻ = A x_{k|k}``.
    pred_cov : (..., 4, 4) ndarray
        ``P⁻ = A P_{k|k} Aᵀ + Q``.
    gain : (..., 4, 4) ndarray
        ``C = P_{k|k} Aᵀ (P⁻)⁻¹``, from ``P⁻ Cᵀ = A P_{k|k}`` (both symmetric).

    Notes
    -----
    It depends on the filtered Gaussian alone, so the gains of a whole
    sequence are one batched call; :func:`rts_apply` then runs the backward
    recursion.
    """
    m = np.asarray(mean, dtype=np.float64)
    P = np.asarray(cov, dtype=np.float64)
    pred_m, pred_P = predict(m, P, dt, q)
    AP = transition(dt) @ P                                   # A P_{k|k}
    gain = np.asarray(np.linalg.solve(pred_P, AP), np.float64).swapaxes(-1, -2)  # (P⁻⁻¹ A P)ᵀ
    return pred_m, pred_P, gain


def rts_apply(mean: FloatArray, cov: FloatArray, pred_mean: FloatArray, pred_cov: FloatArray,
              gain: FloatArray, next_mean: FloatArray, next_cov: FloatArray
              ) -> tuple[FloatArray, FloatArray]:
    """One backward RTS step from the next step's smoothed Gaussian (see :func:`rts_step`).

    ``pred_mean, pred_cov, gain`` are :func:`rts_gain` of ``mean, cov``.
    """
    out_m = mean + np.einsum("...ij,...j->...i", gain, next_mean - pred_mean)
    out_P = cov + gain @ (next_cov - pred_cov) @ gain.swapaxes(-1, -2)
    out_P = 0.5 * (out_P + out_P.swapaxes(-1, -2))
    return out_m, out_P


def rts_step(mean: ArrayLike, cov: ArrayLike, next_mean: ArrayLike, next_cov: ArrayLike,
             dt: ArrayLike, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """One backward step of the Rauch–Tung–Striebel smoother.

    Parameters
    ----------
    mean : (..., 4) ndarray
        Filtered mean ``x_{k|k}`` (conditioned on the data up to step ``k``).
    cov : (..., 4, 4) ndarray
        Filtered covariance ``P_{k|k}``.
    next_mean : (..., 4) ndarray
        Smoothed mean of the next step, ``x_{k+1|N}``.
    next_cov : (..., 4, 4) ndarray
        Smoothed covariance of the next step, ``P_{k+1|N}``.
    dt : float or (...,) ndarray
        Seconds from step ``k`` to ``k + 1`` (>= 0; 0 = the same time).
    q : float or (...,) ndarray
        Acceleration spectral density of the model between them, m² s⁻³.

    Returns
    -------
    mean : (..., 4) ndarray
        ``x_{k|N}``.
    cov : (..., 4, 4) ndarray
        ``P_{k|N}``.

    Notes
    -----
    Rauch, Tung & Striebel (AIAA J. 1965); Särkkä, *Bayesian Filtering and
    Smoothing* (2013), Theorem 8.2: with the prediction ``x⁻ = A x_{k|k}``,
    ``P⁻ = A P_{k|k} Aᵀ + Q``, the gain ``C = P_{k|k} Aᵀ (P⁻)⁻¹`` and

        x_{k|N} = x_{k|k} + C (x_{k+1|N} − x⁻)
        P_{k|N} = P_{k|k} + C (P_{k+1|N} − P⁻) Cᵀ

    (:func:`rts_gain`, :func:`rts_apply`; the result is symmetrised).  Step
    ``k`` needs only the filtered Gaussian of ``k`` and the smoothed one of
    ``k + 1``, so a time without data (an occlusion) is smoothed by
    filtering it as a prediction.
    """
    m = np.asarray(mean, dtype=np.float64)
    P = np.asarray(cov, dtype=np.float64)
    pred_m, pred_P, gain = rts_gain(m, P, dt, q)
    return rts_apply(m, P, pred_m, pred_P, gain, np.asarray(next_mean, dtype=np.float64),
                     np.asarray(next_cov, dtype=np.float64))


def rts_smooth(mean: ArrayLike, cov: ArrayLike, dt: ArrayLike, q: ArrayLike
               ) -> tuple[FloatArray, FloatArray]:
    """Rauch–Tung–Striebel smoothing of filtered sequences of equal length.

    Parameters
    ----------
    mean : (..., T, 4) ndarray
        Filtered means, step by step.
    cov : (..., T, 4, 4) ndarray
        Filtered covariances.
    dt : (..., T - 1) ndarray
        Seconds between successive steps (>= 0), broadcast against the
        leading batch axes.
    q : float or (...,) ndarray
        Acceleration spectral density, m² s⁻³, broadcast against the
        leading batch axes.

    Returns
    -------
    mean : (..., T, 4) ndarray
        Smoothed means (the last step's equals the filtered one).
    cov : (..., T, 4, 4) ndarray

    Notes
    -----
    :func:`rts_step` from the last step back to the first: ``T − 1`` calls,
    each batched over the leading axes.  Ragged sequences (tracklets of
    different lengths) call :func:`rts_step` on the rows still active at
    each step instead (:mod:`crowdscan.tracking.offline.smoothing`).
    """
    m = np.array(mean, dtype=np.float64)
    P = np.array(cov, dtype=np.float64)
    T = m.shape[-2]
    d = np.broadcast_to(np.asarray(dt, dtype=np.float64), (*m.shape[:-2], max(T - 1, 0)))
    qq = np.asarray(q, dtype=np.float64)
    for k in range(T - 2, -1, -1):
        m[..., k, :], P[..., k, :, :] = rts_step(m[..., k, :], P[..., k, :, :],
                                                 m[..., k + 1, :], P[..., k + 1, :, :],
                                                 d[..., k], qq)
    return m, P


def initial_covariance(pos_var: ArrayLike, vel_var: float) -> FloatArray:
    """A birth covariance: position block from the measurement, velocity ``vel_var I``.

    Parameters
    ----------
    pos_var : (..., 2, 2) ndarray
        Position covariance of the birth measurement(s).
    vel_var : float
        Prior velocity variance, (m/s)².

    Returns
    -------
    (..., 4, 4) ndarray
    """
    Pp = np.asarray(pos_var, dtype=np.float64)
    P = np.zeros((*Pp.shape[:-2], 4, 4))
    P[..., 0:2, 0:2] = Pp
    P[..., 2, 2] = vel_var
    P[..., 3, 3] = vel_var
    return P
