"""Kalman filter against closed-form one-step results and the textbook matrix forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crowdscan.tracking import kalman


def _textbook(mean, cov, dt, q, z, R):
    A = np.eye(4)
    A[0, 2] = A[1, 3] = dt
    Q = q * np.block([[dt**3 / 3 * np.eye(2), dt**2 / 2 * np.eye(2)],
                      [dt**2 / 2 * np.eye(2), dt * np.eye(2)]])
    m = A @ mean
    P = A @ cov @ A.T + Q
    H = np.hstack([np.eye(2), np.zeros((2, 2))])
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    m2 = m + K @ (z - H @ m)
    P2 = (np.eye(4) - K @ H) @ P
    nu = z - H @ m
    ll = (-0.5 * nu @ np.linalg.solve(S, nu) - 0.5 * math.log(np.linalg.det(S))
          - math.log(2 * math.pi))
    return m, P, m2, P2, ll


def test_one_step_closed_form_scalar_case() -> None:
    # P = I, dt = 1, q = 0: P⁻ position block = 2, velocity 1, cross 1; R = I → S = 3 I,
    # K position gain = 2/3, velocity gain 1/3.
    mean = np.array([0.0, 0.0, 1.0, 0.0])
    m, P = kalman.predict(mean, np.eye(4), 1.0, 0.0)
    np.testing.assert_allclose(m, [1.0, 0.0, 1.0, 0.0])
    np.testing.assert_allclose(P[0, 0], 2.0)
    np.testing.assert_allclose(P[0, 2], 1.0)
    m2, P2 = kalman.update(m, P, np.array([4.0, 3.0]), np.eye(2))
    np.testing.assert_allclose(m2, [1 + 2 / 3 * 3, 2 / 3 * 3, 1 + 1 / 3 * 3, 1 / 3 * 3])
    np.testing.assert_allclose(P2[0, 0], 2 - 4 / 3)
    np.testing.assert_allclose(P2[2, 2], 1 - 1 / 3)
    ll = kalman.log_likelihood(m, P, np.array([4.0, 3.0]), np.eye(2))
    expected = -0.5 * (9 + 9) / 3 - 0.5 * math.log(9.0) - math.log(2 * math.pi)
    np.testing.assert_allclose(ll, expected)


def test_process_noise_closed_form() -> None:
    Q = kalman.process_noise(0.5, 2.0)
    np.testing.assert_allclose(Q[0, 0], 2.0 * 0.125 / 3)
    np.testing.assert_allclose(Q[0, 2], 2.0 * 0.25 / 2)
    np.testing.assert_allclose(Q[3, 3], 1.0)
    assert Q[0, 1] == 0.0 and Q[0, 3] == 0.0


def test_batched_matches_textbook_per_target() -> None:
    rng = np.random.default_rng(1)
    n = 7
    means = rng.normal(size=(n, 4))
    L = rng.normal(size=(n, 4, 4))
    covs = L @ np.swapaxes(L, -1, -2) + 0.1 * np.eye(4)
    z = rng.normal(size=(n, 2))
    Lr = rng.normal(size=(n, 2, 2))
    R = Lr @ np.swapaxes(Lr, -1, -2) + 0.05 * np.eye(2)
    dt = rng.uniform(0.01, 1.0, size=n)
    pm, pP = kalman.predict(means, covs, dt, 0.7)
    um, uP = kalman.update(pm, pP, z, R)
    ll = kalman.log_likelihood(pm, pP, z, R)
    for i in range(n):
        m, P, m2, P2, lli = _textbook(means[i], covs[i], dt[i], 0.7, z[i], R[i])
        np.testing.assert_allclose(pm[i], m, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(pP[i], P, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(um[i], m2, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(uP[i], P2, rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(ll[i], lli, rtol=1e-10)
    np.testing.assert_allclose(kalman.predictive_likelihood(pm, pP, z, R), np.exp(ll))


def test_lagged_update_is_the_update_with_h_of_the_past_position() -> None:
    # z measures x_pos - lag * x_vel: the textbook update with H = [I, -lag I]
    rng = np.random.default_rng(4)
    n, lag = 5, 0.12
    means = rng.normal(size=(n, 4))
    L = rng.normal(size=(n, 4, 4))
    covs = L @ np.swapaxes(L, -1, -2) + 0.1 * np.eye(4)
    z = rng.normal(size=(n, 2))
    R = np.broadcast_to(0.03 * np.eye(2), (n, 2, 2))
    um, uP = kalman.update_lagged(means, covs, z, R, lag)
    H = np.hstack([np.eye(2), -lag * np.eye(2)])
    for i in range(n):
        S = H @ covs[i] @ H.T + R[i]
        K = covs[i] @ H.T @ np.linalg.inv(S)
        np.testing.assert_allclose(um[i], means[i] + K @ (z[i] - H @ means[i]),
                                   rtol=1e-9, atol=1e-11)
        np.testing.assert_allclose(uP[i], (np.eye(4) - K @ H) @ covs[i], rtol=1e-8, atol=1e-10)


def test_two_batch_axes_pairs_and_no_mutation() -> None:
    rng = np.random.default_rng(2)
    means = rng.normal(size=(3, 5, 4))  # particles × targets
    covs = np.broadcast_to(np.eye(4), (3, 5, 4, 4)).copy()
    before = means.copy()
    pm, pP = kalman.predict(means, covs, 0.1, 1.0)
    assert pm.shape == (3, 5, 4) and pP.shape == (3, 5, 4, 4)
    np.testing.assert_array_equal(means, before)
    z = rng.normal(size=(6, 2))
    d2 = kalman.mahalanobis2(pm[..., None, :], pP[..., None, :, :], z, np.eye(2) * 0.01)
    assert d2.shape == (3, 5, 6)
    nu = z[None, None] - pm[..., None, 0:2]
    S = pP[0, 1, 0:2, 0:2] + 0.01 * np.eye(2)
    np.testing.assert_allclose(d2[0, 1, 4], nu[0, 1, 4] @ np.linalg.solve(S, nu[0, 1, 4]))


@pytest.mark.parametrize("dt", [0.0, 1e-3, 10.0])
def test_covariance_stays_symmetric_positive(dt: float) -> None:
    m, P = kalman.predict(np.zeros(4), np.eye(4) * 0.01, dt, 0.5)
    m, P = kalman.update(m, P, np.array([0.1, -0.1]), np.eye(2) * 0.01)
    np.testing.assert_allclose(P, P.T)
    assert np.all(np.linalg.eigvalsh(P) > 0)


def test_initial_covariance() -> None:
    P = kalman.initial_covariance(np.eye(2) * 0.04, 1.5)
    assert P.shape == (4, 4)
    np.testing.assert_allclose(np.diag(P), [0.04, 0.04, 1.5, 1.5])


def _batch_posterior(m0, P0, dts, q, zs, Rs):
    """Every state's posterior mean and covariance from the joint Gaussian (information form).

    The negative log posterior of ``X = [x_0 … x_{T−1}]`` is quadratic: the
    prior on ``x_0``, one term ``(x_{k+1} − A_k x_k)ᵀ Q_k⁻¹ (…)`` per step and
    one ``(z_k − H x_k)ᵀ R_k⁻¹ (…)`` per measurement (``None`` = none).  Its
    information matrix ``J`` and vector ``h`` give the mean ``J⁻¹ h`` and the
    marginal covariances, the diagonal blocks of ``J⁻¹``: the batch
    least-squares solution a smoother must reproduce.
    """
    T = len(zs)
    J = np.zeros((4 * T, 4 * T))
    h = np.zeros(4 * T)
    P0i = np.linalg.inv(P0)
    J[:4, :4] += P0i
    h[:4] += P0i @ m0
    H = np.hstack([np.eye(2), np.zeros((2, 2))])
    for k, dt in enumerate(dts):
        A = kalman.transition(dt)
        Qi = np.linalg.inv(kalman.process_noise(dt, q))
        # rows of the residual x_{k+1} − A x_k as a map from X
        G = np.zeros((4, 4 * T))
        G[:, 4 * k:4 * k + 4] = -A
        G[:, 4 * k + 4:4 * k + 8] = np.eye(4)
        J += G.T @ Qi @ G
    for k, (z, R) in enumerate(zip(zs, Rs, strict=True)):
        if z is None:
            continue
        Ri = np.linalg.inv(R)
        J[4 * k:4 * k + 4, 4 * k:4 * k + 4] += H.T @ Ri @ H
        h[4 * k:4 * k + 4] += H.T @ Ri @ z
    cov = np.linalg.inv(J)
    mean = cov @ h
    return (mean.reshape(T, 4),
            np.stack([cov[4 * k:4 * k + 4, 4 * k:4 * k + 4] for k in range(T)]))


def _filter(m0, P0, dts, q, zs, Rs):
    m, P = (kalman.update(m0, P0, zs[0], Rs[0]) if zs[0] is not None else (m0, P0))
    means, covs = [m], [P]
    for dt, z, R in zip(dts, zs[1:], Rs[1:], strict=True):
        m, P = kalman.predict(m, P, dt, q)
        if z is not None:
            m, P = kalman.update(m, P, z, R)
        means.append(m)
        covs.append(P)
    return np.stack(means), np.stack(covs)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rts_smoother_is_the_batch_least_squares_posterior(seed: int) -> None:
    # a small problem with uneven steps and two steps without a measurement
    # (an occlusion): the smoothed means and covariances are the joint
    # posterior's, to rounding
    rng = np.random.default_rng(seed)
    T = 7
    dts = rng.uniform(0.03, 0.6, T - 1)
    q = 0.3
    m0 = np.array([1.0, -2.0, 0.8, 0.3])
    L = rng.normal(size=(4, 4)) * 0.3
    P0 = L @ L.T + 0.2 * np.eye(4)
    Rs = []
    for _ in range(T):
        B = rng.normal(size=(2, 2)) * 0.1
        Rs.append(B @ B.T + 0.01 * np.eye(2))
    zs = [rng.normal(size=2) + np.array([1.0, -2.0]) for _ in range(T)]
    zs[3] = zs[4] = None
    filt_m, filt_P = _filter(m0, P0, dts, q, zs, Rs)
    sm, sP = kalman.rts_smooth(filt_m, filt_P, dts, q)
    bm, bP = _batch_posterior(m0, P0, dts, q, zs, Rs)
    np.testing.assert_allclose(sm, bm, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(sP, bP, rtol=1e-8, atol=1e-11)
    # the last step is the filtered one; the first differs from it (future data used)
    np.testing.assert_array_equal(sm[-1], filt_m[-1])
    assert np.abs(sm[0] - filt_m[0]).max() > 1e-3


def test_rts_smooth_batches_like_single_sequences_and_leaves_its_input() -> None:
    rng = np.random.default_rng(5)
    n, T = 3, 5
    means = rng.normal(size=(n, T, 4))
    L = rng.normal(size=(n, T, 4, 4))
    covs = L @ L.swapaxes(-1, -2) + 0.1 * np.eye(4)
    dts = rng.uniform(0.05, 0.2, (n, T - 1))
    before = means.copy()
    bm, bP = kalman.rts_smooth(means, covs, dts, 0.2)
    np.testing.assert_array_equal(means, before)
    for i in range(n):
        m1, P1 = kalman.rts_smooth(means[i], covs[i], dts[i], 0.2)
        np.testing.assert_allclose(bm[i], m1, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(bP[i], P1, rtol=1e-12, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(bP) > 0)


def test_rts_step_at_the_same_time_takes_the_next_smoothed_state() -> None:
    # dt = 0: no motion and no process noise between the steps, so the gain is I
    m = np.array([0.0, 1.0, 0.5, -0.5])
    P = np.diag([0.2, 0.3, 0.4, 0.5])
    nm = np.array([0.1, 1.2, 0.4, -0.4])
    nP = np.diag([0.1, 0.1, 0.2, 0.2])
    sm, sP = kalman.rts_step(m, P, nm, nP, 0.0, 0.1)
    np.testing.assert_allclose(sm, nm, atol=1e-15)
    np.testing.assert_allclose(sP, nP, atol=1e-15)
