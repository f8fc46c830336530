"""Tests of the update rules (I2NAC paper, sections 2.2-4), against independent dense derivations."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_i2nac.updates import (
    CRITICS,
    DivergenceError,
    critic_step_scale,
    diverged,
    implicit_eta,
    implicit_td_lambda_update,
    implicit_td_scale,
    normalized_td_lambda_update,
    normalized_td_scale,
    npg_update,
    obgd_td_lambda_update,
    td_error,
    td_lambda_update,
    theorem1_norms,
    trace_update,
)

ALPHA_BETA = [(0.1, 0.0), (0.1, 0.1), (0.05, 0.2), (0.5, 2.0), (1.0, 1.0), (0.01, 10.0)]


def random_problem(rng: np.random.Generator, n: int, scale: float = 1.0):
    e = rng.normal(size=n) * scale
    psi = rng.normal(size=n) * scale
    w = rng.normal(size=n)
    delta = float(rng.normal())
    return w, e, psi, delta


# --- eq. (6) / (7) / (8) / (9) ------------------------------------------------------------------------------


@pytest.mark.parametrize("alpha,beta", ALPHA_BETA)
@pytest.mark.parametrize("n", [1, 3, 7])
def test_npg_update_equals_dense_eq8_and_eq7(alpha: float, beta: float, n: int) -> None:
    rng = np.random.default_rng(1000 * n + int(100 * alpha) + int(10 * beta))
    for _ in range(5):
        w, e, psi, delta = random_problem(rng, n)
        w_before = w.copy()
        got = npg_update(w, e, psi, delta, alpha, beta)
        np.testing.assert_array_equal(w, w_before)  # pure: the argument is not written into

        m = np.eye(n) + beta * np.outer(e, e)
        residual = delta - float(np.sum(w * psi))
        # eq. (8): w + alpha (I + beta e e^T)^{-1} (delta - w.psi) e
        eq8 = w + alpha * np.linalg.solve(m, residual * e)
        # eq. (7) solved as a linear system in w_{t+1}: (I + beta e e^T) w' = (I + beta e e^T) w + alpha r e
        eq7 = np.linalg.solve(m, m @ w + alpha * residual * e)
        np.testing.assert_allclose(got, eq8, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(got, eq7, rtol=1e-12, atol=1e-12)
        # eq. (7) holds literally: w' = w + alpha r e + beta (w.e - w'.e) e
        rhs = w + alpha * residual * e + beta * (np.dot(w, e) - np.dot(got, e)) * e
        np.testing.assert_allclose(got, rhs, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("alpha", [0.01, 0.3, 2.0])
def test_beta_zero_is_explicit_eq6(alpha: float) -> None:
    rng = np.random.default_rng(7)
    w, e, psi, delta = random_problem(rng, 5)
    got = npg_update(w, e, psi, delta, alpha, 0.0)
    expected = np.empty(5)
    fw = sum(w[i] * psi[i] for i in range(5))
    for i in range(5):
        expected[i] = w[i] + alpha * (delta - fw) * e[i]
    np.testing.assert_allclose(got, expected, rtol=1e-14, atol=1e-14)


def test_npg_update_hand_numbers() -> None:
    # w = 0, e = psi = (1, 2, 2): |e|^2 = 9, delta = 1, alpha = 0.5, beta = 1 -> eta = 1/10
    w = np.zeros(3)
    e = np.array([1.0, 2.0, 2.0])
    np.testing.assert_allclose(npg_update(w, e, e, 1.0, 0.5, 1.0), [0.05, 0.1, 0.1], rtol=1e-14)
    np.testing.assert_allclose(npg_update(w, e, e, 1.0, 0.5, 0.0), [0.5, 1.0, 1.0], rtol=1e-14)
    # w = (1, 0, 0): w.psi = 1 = delta -> no change
    np.testing.assert_array_equal(npg_update(np.array([1.0, 0, 0]), e, e, 1.0, 0.5, 1.0), [1.0, 0.0, 0.0])


@pytest.mark.parametrize("batch", [(6,), (2, 3)])
def test_npg_update_batched_equals_loop(batch: tuple[int, ...]) -> None:
    rng = np.random.default_rng(11)
    n = 4
    w = rng.normal(size=(*batch, n))
    e = rng.normal(size=(*batch, n))
    psi = rng.normal(size=(*batch, n))
    delta = rng.normal(size=batch)
    alpha = rng.uniform(0.01, 0.5, size=batch)
    beta = alpha + rng.uniform(0.0, 1.0, size=batch)
    beta.reshape(-1)[0] = 0.0  # one learner runs NTD
    got = npg_update(w, e, psi, delta, alpha, beta)
    assert got.shape == (*batch, n)
    for idx in np.ndindex(*batch):
        one = npg_update(w[idx], e[idx], psi[idx], float(delta[idx]), float(alpha[idx]), float(beta[idx]))
        np.testing.assert_allclose(got[idx], one, rtol=1e-13, atol=1e-14)
        m = np.eye(n) + beta[idx] * np.outer(e[idx], e[idx])
        dense = w[idx] + alpha[idx] * np.linalg.solve(m, (delta[idx] - w[idx] @ psi[idx]) * e[idx])
        np.testing.assert_allclose(got[idx], dense, rtol=1e-12, atol=1e-12)

    # scalar alpha/beta broadcast over the batch
    got_scalar = npg_update(w, e, psi, delta, 0.2, 0.7)
    for idx in np.ndindex(*batch):
        one = npg_update(w[idx], e[idx], psi[idx], float(delta[idx]), 0.2, 0.7)
        np.testing.assert_allclose(got_scalar[idx], one, rtol=1e-13, atol=1e-14)


# --- fixed points ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("alpha,beta", ALPHA_BETA)
def test_fixed_point_algebraic(alpha: float, beta: float) -> None:
    rng = np.random.default_rng(21)
    n = 5
    for _ in range(5):
        w_star = rng.normal(size=n)
        e = rng.normal(size=n)
        psi = rng.normal(size=n)
        delta = float(np.dot(w_star, psi))  # the eq. (6) increment vanishes at w_star
        eq6 = w_star + alpha * (delta - np.dot(w_star, psi)) * e
        np.testing.assert_array_equal(eq6, w_star)
        m = np.eye(n) + beta * np.outer(e, e)
        eq7 = np.linalg.solve(m, m @ w_star + alpha * (delta - np.dot(w_star, psi)) * e)
        np.testing.assert_allclose(eq7, w_star, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(npg_update(w_star, e, psi, delta, alpha, beta), w_star, rtol=0, atol=1e-14)


@pytest.mark.parametrize("alpha,beta", [(0.05, 0.0), (0.05, 0.05), (0.05, 0.5), (0.5, 0.5), (2.0, 2.0)])
def test_fixed_point_iterative_realizable_regression(alpha: float, beta: float) -> None:
    """delta_i = w_true . psi_i, lambda = 0 (e = psi): NTD and I2NAC both converge to w_true."""
    rng = np.random.default_rng(5)
    n, m = 4, 12
    psis = rng.normal(size=(m, n))
    w_true = rng.normal(size=n)
    deltas = psis @ w_true
    if beta == 0.0:
        # NTD is only stable for alpha |psi|^2 < 2: this test's alpha satisfies it
        assert np.max(alpha * np.sum(psis**2, axis=1)) < 2.0
    w = np.zeros(n)
    for _ in range(3000):
        for i in range(m):
            w = npg_update(w, psis[i], psis[i], float(deltas[i]), alpha, beta)
    np.testing.assert_allclose(w, w_true, rtol=0, atol=1e-6)


def test_ntd_diverges_where_i2nac_converges() -> None:
    """Large |psi| (small sigma): NTD's iteration blows up, I2NAC with beta = alpha converges (Remark 1)."""
    rng = np.random.default_rng(6)
    n, m = 4, 12
    psis = rng.normal(size=(m, n)) * 10.0
    w_true = rng.normal(size=n)
    deltas = psis @ w_true
    alpha = 0.1  # alpha |psi|^2 ~ 40 >> 2
    w_ntd = np.zeros(n)
    w_imp = np.zeros(n)
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(30):
            for i in range(m):
                w_ntd = npg_update(w_ntd, psis[i], psis[i], float(deltas[i]), alpha, 0.0)
                w_imp = npg_update(w_imp, psis[i], psis[i], float(deltas[i]), alpha, alpha)
        assert bool(diverged(w_ntd, 1e6))
    for _ in range(3000):
        for i in range(m):
            w_imp = npg_update(w_imp, psis[i], psis[i], float(deltas[i]), alpha, alpha)
    np.testing.assert_allclose(w_imp, w_true, rtol=0, atol=1e-6)


# --- Theorem 1 / Remark 1 ----------------------------------------------------------------------------------


def dense_norms(e: np.ndarray, psi: np.ndarray, alpha: float, beta: float) -> tuple[float, float]:
    n = e.shape[0]
    explicit = np.linalg.norm(np.eye(n) - alpha * np.outer(e, psi), 2)
    big_e = np.eye(n) - beta / (1.0 + beta * np.dot(e, e)) * np.outer(e, e)
    implicit = np.linalg.norm(np.eye(n) - alpha * big_e @ np.outer(e, psi), 2)
    return float(explicit), float(implicit)


@pytest.mark.parametrize("scale", [1e-2, 1.0, 10.0, 1e2])
@pytest.mark.parametrize("n", [3, 4, 10])
def test_theorem1_norms_equal_dense_spectral_norms(scale: float, n: int) -> None:
    rng = np.random.default_rng(int(31 * n + scale * 100))
    for alpha, beta in ALPHA_BETA:
        for _ in range(4):
            e = rng.normal(size=n) * scale
            psi = rng.normal(size=n) * scale
            if rng.uniform() < 0.5:
                psi = e + 0.1 * scale * rng.normal(size=n)  # traces close to psi (small lambda)
            got = theorem1_norms(e, psi, alpha, beta)
            explicit, implicit = dense_norms(e, psi, alpha, beta)
            np.testing.assert_allclose(float(got.explicit), explicit, rtol=1e-8)
            np.testing.assert_allclose(float(got.implicit), implicit, rtol=1e-8)
            assert float(got.explicit) >= 1.0 and float(got.implicit) >= 1.0


def test_theorem1_norms_batched() -> None:
    rng = np.random.default_rng(41)
    batch, n = (2, 5), 6
    e = rng.normal(size=(*batch, n)) * rng.uniform(0.1, 20.0, size=(*batch, 1))
    psi = rng.normal(size=(*batch, n)) * rng.uniform(0.1, 20.0, size=(*batch, 1))
    alpha = rng.uniform(0.01, 1.0, size=batch)
    beta = alpha * rng.uniform(1.0, 3.0, size=batch)
    got = theorem1_norms(e, psi, alpha, beta)
    assert got.explicit.shape == batch and got.implicit.shape == batch
    for idx in np.ndindex(*batch):
        explicit, implicit = dense_norms(e[idx], psi[idx], float(alpha[idx]), float(beta[idx]))
        np.testing.assert_allclose(got.explicit[idx], explicit, rtol=1e-8)
        np.testing.assert_allclose(got.implicit[idx], implicit, rtol=1e-8)
    # scalar step sizes over a batch
    got_s = theorem1_norms(e, psi, 0.3, 0.6)
    for idx in np.ndindex(*batch):
        explicit, implicit = dense_norms(e[idx], psi[idx], 0.3, 0.6)
        np.testing.assert_allclose(got_s.explicit[idx], explicit, rtol=1e-8)
        np.testing.assert_allclose(got_s.implicit[idx], implicit, rtol=1e-8)


@pytest.mark.parametrize("scale", [0.1, 1.0, 3.0, 1e2])
def test_remark1_lambda_zero(scale: float) -> None:
    rng = np.random.default_rng(int(scale * 10) + 3)
    n = 5
    for alpha, beta in [(0.1, 0.1), (0.1, 0.5), (1.0, 1.0), (0.01, 0.02)]:
        for _ in range(4):
            psi = rng.normal(size=n) * scale
            got = theorem1_norms(psi, psi, alpha, beta)
            sq = float(np.dot(psi, psi))
            # eq. (13)
            np.testing.assert_allclose(float(got.explicit), max(1.0, abs(alpha * sq - 1.0)), rtol=1e-10)
            # eq. (14): exactly 1 because beta >= alpha
            np.testing.assert_allclose(float(got.implicit), 1.0, rtol=0, atol=1e-12)
            explicit, implicit = dense_norms(psi, psi, alpha, beta)
            np.testing.assert_allclose(explicit, max(1.0, abs(alpha * sq - 1.0)), rtol=1e-8)
            np.testing.assert_allclose(implicit, 1.0, rtol=0, atol=1e-10)


def test_remark1_large_psi_explicit_above_one_implicit_one() -> None:
    psi = np.array([100.0, -50.0, 20.0, 5.0])  # |psi|^2 = 12925
    alpha = 0.1
    got = theorem1_norms(psi, psi, alpha, alpha)
    np.testing.assert_allclose(float(got.explicit), alpha * 12925.0 - 1.0, rtol=1e-12)
    assert float(got.explicit) > 1000.0
    np.testing.assert_allclose(float(got.implicit), 1.0, rtol=0, atol=1e-12)
    explicit, implicit = dense_norms(psi, psi, alpha, alpha)
    assert explicit > 1000.0
    np.testing.assert_allclose(implicit, 1.0, rtol=0, atol=1e-9)


# --- traces, TD error, critic ------------------------------------------------------------------------------


def test_trace_update_hand_numbers() -> None:
    e_prev = np.array([1.0, -2.0, 4.0])
    psi = np.array([0.5, 0.5, -1.0])
    # gamma * lam = 0.25
    np.testing.assert_allclose(trace_update(e_prev, psi, 0.5, 0.5), [0.75, 0.0, 0.0], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(trace_update(e_prev, psi, 0.5, 0.0), psi)  # lambda = 0: e = psi
    # batched, per-learner gamma/lam
    traces = np.array([[1.0, 2.0], [4.0, 8.0]])
    feats = np.array([[1.0, 1.0], [0.0, 1.0]])
    got = trace_update(traces, feats, np.array([0.5, 1.0]), np.array([0.5, 0.25]))
    np.testing.assert_allclose(got, [[1.25, 1.5], [1.0, 3.0]], rtol=0, atol=1e-15)


def test_trace_is_discounted_sum_of_psi() -> None:
    """e_t = sum_tau (gamma lambda)^(t - tau) psi_tau (section 2.2)."""
    rng = np.random.default_rng(8)
    psis = rng.normal(size=(6, 3))
    e = np.zeros(3)
    for t in range(6):
        e = trace_update(e, psis[t], 0.9, 0.8)
    expected = sum(0.72 ** (5 - t) * psis[t] for t in range(6))
    np.testing.assert_allclose(e, expected, rtol=1e-13)


def test_td_error_hand_numbers() -> None:
    # r + gamma V' - V = 1 + 0.5 * 4 - 2 = 1
    assert td_error(1.0, 4.0, 2.0, 0.5, 1.0) == pytest.approx(1.0, abs=1e-15)
    # terminal: no bootstrap, 1 - 2 = -1
    assert td_error(1.0, 4.0, 2.0, 0.5, 0.0) == pytest.approx(-1.0, abs=1e-15)
    got = td_error(
        np.array([1.0, 1.0, 0.0]),
        np.array([4.0, 4.0, 10.0]),
        np.array([2.0, 2.0, 1.0]),
        0.5,
        np.array([1.0, 0.0, 1.0]),
    )
    np.testing.assert_allclose(got, [1.0, -1.0, 4.0], rtol=0, atol=1e-15)


def test_td_lambda_update_hand_numbers() -> None:
    v = np.array([1.0, 0.0, -1.0])
    z = np.array([2.0, 1.0, 0.5])
    # v + 0.1 * 2 * z
    np.testing.assert_allclose(td_lambda_update(v, z, 2.0, 0.1), [1.4, 0.2, -0.9], rtol=0, atol=1e-15)
    vb = np.array([[1.0, 0.0], [0.0, 1.0]])
    zb = np.array([[1.0, 1.0], [2.0, -2.0]])
    got = td_lambda_update(vb, zb, np.array([1.0, -0.5]), np.array([0.5, 0.25]))
    np.testing.assert_allclose(got, [[1.5, 0.5], [-0.25, 1.25]], rtol=0, atol=1e-15)


def test_td_lambda_episode_by_hand() -> None:
    """Two critic steps of TD(lambda) with gamma = lam = 0.5, worked out on paper."""
    phi = [np.array([1.0, 0.0]), np.array([0.0, 1.0]), np.array([1.0, 1.0])]
    rewards = [1.0, 2.0]
    gamma, lam, alpha_v = 0.5, 0.5, 0.5
    v = np.zeros(2)
    z = np.zeros(2)
    # step 0: z = (1, 0); delta = 1 + 0.5 * 0 - 0 = 1; v = (0.5, 0)
    # step 1 (s_2 terminal): z = 0.25 * (1, 0) + (0, 1) = (0.25, 1); V(s_1) = 0;
    #   delta = 2 + 0 - 0 = 2; v = (0.5, 0) + 0.5 * 2 * (0.25, 1) = (0.75, 1)
    nonterminal = [1.0, 0.0]
    for t in range(2):
        z = trace_update(z, phi[t], gamma, lam)
        delta = td_error(rewards[t], float(v @ phi[t + 1]), float(v @ phi[t]), gamma, nonterminal[t])
        v = td_lambda_update(v, z, delta, alpha_v)
    np.testing.assert_allclose(z, [0.25, 1.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(v, [0.75, 1.0], rtol=0, atol=1e-15)


# --- implicit and normalised critics ----------------------------------------------------------------------


def critic_problem(rng: np.random.Generator, n: int, phi_z_sign: float):
    """v, z, phi, phi_next, r with sign(phi^T z) = phi_z_sign (z = phi + 0.8 z_prev, z_prev resampled)."""
    while True:
        v, phi, phi_next, z_prev = rng.normal(size=(4, n))
        z = phi + 0.8 * z_prev
        if np.sign(phi @ z) == phi_z_sign:
            return v, z, phi, phi_next, float(rng.normal())


@pytest.mark.parametrize("alpha_v", [0.01, 0.3, 2.0])
@pytest.mark.parametrize("n", [1, 3, 8])
@pytest.mark.parametrize("nonterminal", [1.0, 0.0])
def test_implicit_td_equals_dense_solve(alpha_v: float, n: int, nonterminal: float) -> None:
    rng = np.random.default_rng(100 * n + int(10 * alpha_v) + int(nonterminal))
    gamma = 0.9
    for _ in range(5):
        v, z, phi, phi_next, r = critic_problem(rng, n, 1.0)
        v_before = v.copy()
        delta = td_error(r, phi_next @ v, phi @ v, gamma, nonterminal)
        got = implicit_td_lambda_update(v, z, phi, delta, alpha_v)
        np.testing.assert_array_equal(v, v_before)  # pure
        target = r + gamma * nonterminal * (phi_next @ v)  # the bootstrap target, at the old weights
        # (I + alpha_v z phi^T) v' = v + alpha_v target z
        dense = np.linalg.solve(np.eye(n) + alpha_v * np.outer(z, phi), v + alpha_v * target * z)
        np.testing.assert_allclose(got, dense, rtol=1e-12, atol=1e-12)
        # the implicit equation holds literally: V(s_t) taken at the new weights
        np.testing.assert_allclose(got, v + alpha_v * (target - got @ phi) * z, rtol=1e-12, atol=1e-12)
        # the TD error at the new weights is delta / (1 + alpha_v phi^T z): same sign, smaller
        new_delta = target - got @ phi
        np.testing.assert_allclose(new_delta, delta / (1.0 + alpha_v * (phi @ z)), rtol=1e-10, atol=1e-12)
        assert np.sign(new_delta) == np.sign(delta) and abs(new_delta) <= abs(delta)


def test_implicit_td_hand_numbers() -> None:
    # z = phi = (1, 2, 2): phi^T z = 9; alpha_v = 1/9 -> scale = (1/9) / 2; delta = 3
    phi = np.array([1.0, 2.0, 2.0])
    assert float(implicit_td_scale(phi, phi, 1.0 / 9.0)) == pytest.approx(1.0 / 18.0, rel=1e-15)
    np.testing.assert_allclose(implicit_td_lambda_update(np.zeros(3), phi, phi, 3.0, 1.0 / 9.0), phi / 6.0, rtol=1e-15)
    # phi^T z = -1 < 0: the explicit step, scale alpha_v
    z = np.array([1.0, -1.0, 0.0])  # phi^T z = 1 - 2 = -1
    assert float(implicit_td_scale(z, phi, 0.5)) == 0.5
    np.testing.assert_array_equal(implicit_td_lambda_update(np.ones(3), z, phi, 2.0, 0.5), [2.0, 0.0, 1.0])


@pytest.mark.parametrize("alpha_v", [0.1, 1.0])
def test_implicit_td_negative_and_singular_denominator(alpha_v: float) -> None:
    """phi^T z < 0: the exact implicit solution amplifies, blows up, then reverses; the update is TD(lambda)'s."""
    rng = np.random.default_rng(int(10 * alpha_v))
    n = 4
    v, z, phi, phi_next, r = critic_problem(rng, n, -1.0)
    gamma = 0.9
    delta = td_error(r, phi_next @ v, phi @ v, gamma, 1.0)
    target = r + gamma * (phi_next @ v)
    for denominator in (0.5, 1e-6, 0.0, -1e-6, -0.5):  # 1 + alpha_v phi^T z
        zd = z * (denominator - 1.0) / (alpha_v * (phi @ z))  # rescaled trace with that denominator
        np.testing.assert_allclose(1.0 + alpha_v * (phi @ zd), denominator, rtol=0, atol=1e-12)
        got = implicit_td_lambda_update(v, zd, phi, delta, alpha_v)
        np.testing.assert_array_equal(got, td_lambda_update(v, zd, delta, alpha_v))
        assert np.isfinite(got).all()
        assert float(implicit_td_scale(zd, phi, alpha_v)) == alpha_v
        m = np.eye(n) + alpha_v * np.outer(zd, phi)
        if denominator == 0.0:
            assert np.linalg.matrix_rank(m) == n - 1  # singular: no exact solution unless delta = 0
        else:
            exact = np.linalg.solve(m, v + alpha_v * target * zd)
            step = np.linalg.norm(exact - v) / np.linalg.norm(got - v)
            np.testing.assert_allclose(step, 1.0 / abs(denominator), rtol=1e-6)  # what the clip avoids
            assert np.sign(target - exact @ phi) == np.sign(delta) * np.sign(denominator)
    # continuous at phi^T z = 0, where both formulas give alpha_v
    for eps in (1e-12, -1e-12):
        zd = z * eps / (phi @ z)
        assert float(implicit_td_scale(zd, phi, alpha_v)) == pytest.approx(alpha_v, rel=1e-11)


def test_implicit_td_negative_phi_z_with_fourier_features() -> None:
    """An accumulating trace over cosine features: phi_t^T z_t < 0 after a jump to a state whose features are
    negatively correlated with the recent ones."""
    coefficients = np.arange(8)
    features = lambda x: np.cos(np.pi * coefficients * x)  # noqa: E731  (the 1-D Fourier basis, order 7)
    z = np.zeros(8)
    for x in [0.0] * 20 + [0.19]:  # 0.19: near the minimum of phi(x)^T phi(0), the Dirichlet kernel
        z = trace_update(z, features(x), 0.98, 0.9)
    phi = features(0.19)
    assert phi @ z < -1.0
    # with alpha_v = 1 the exact denominator 1 + phi^T z is negative; the update is TD(lambda)'s
    assert 1.0 + phi @ z < 0.0
    np.testing.assert_array_equal(implicit_td_lambda_update(np.zeros(8), z, phi, 1.0, 1.0), z)


@pytest.mark.parametrize("alpha_v", [0.01, 0.3, 2.0])
@pytest.mark.parametrize("n", [1, 3, 8])
def test_normalized_td_equals_dense_solve(alpha_v: float, n: int) -> None:
    rng = np.random.default_rng(200 * n + int(10 * alpha_v))
    for _ in range(5):
        v, z = rng.normal(size=(2, n)) * rng.uniform(0.1, 10.0)
        delta = float(rng.normal())
        got = normalized_td_lambda_update(v, z, delta, alpha_v)
        m = np.eye(n) + alpha_v * np.outer(z, z)
        # the implicit (proximal) equation (I + alpha_v z z^T) v' = (I + alpha_v z z^T) v + alpha_v delta z
        np.testing.assert_allclose(got, np.linalg.solve(m, m @ v + alpha_v * delta * z), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(got, v + alpha_v * delta * z / (1.0 + alpha_v * z @ z), rtol=1e-13, atol=1e-14)
    # hand numbers: z = (1, 2, 2), ||z||^2 = 9, alpha_v = 1/9 -> scale 1/18
    z = np.array([1.0, 2.0, 2.0])
    assert float(normalized_td_scale(z, 1.0 / 9.0)) == pytest.approx(1.0 / 18.0, rel=1e-15)
    np.testing.assert_allclose(normalized_td_lambda_update(np.zeros(3), z, 3.0, 1.0 / 9.0), z / 6.0, rtol=1e-15)


@pytest.mark.parametrize("batch", [(6,), (2, 3)])
def test_critic_updates_batched(batch: tuple[int, ...]) -> None:
    rng = np.random.default_rng(13)
    n = 5
    v, z, phi = rng.normal(size=(3, *batch, n))
    delta = rng.normal(size=batch)
    alpha_v = rng.uniform(0.01, 2.0, size=batch)
    signs = np.sign((phi * z).sum(-1))
    assert (signs > 0).any() and (signs < 0).any()  # both branches of the implicit step
    updates = {
        "td": lambda v, z, phi, d, a: td_lambda_update(v, z, d, a),
        "implicit": implicit_td_lambda_update,
        "normalized": lambda v, z, phi, d, a: normalized_td_lambda_update(v, z, d, a),
        "obgd": lambda v, z, phi, d, a: obgd_td_lambda_update(v, z, d, a),
    }
    assert tuple(updates) == CRITICS
    for name, update in updates.items():
        got = update(v, z, phi, delta, alpha_v)
        assert got.shape == (*batch, n)
        for idx in np.ndindex(*batch):
            one = update(v[idx], z[idx], phi[idx], float(delta[idx]), float(alpha_v[idx]))
            np.testing.assert_allclose(got[idx], one, rtol=1e-13, atol=1e-14)
        # every critic step is TD(lambda)'s with the critic's step size
        scale = critic_step_scale(name, z, phi, alpha_v, delta=delta)
        np.testing.assert_array_equal(got, td_lambda_update(v, z, delta, scale))
        # a scalar alpha_v broadcasts over the batch
        got_s = update(v, z, phi, delta, 0.3)
        for idx in np.ndindex(*batch):
            np.testing.assert_allclose(got_s[idx], update(v[idx], z[idx], phi[idx], float(delta[idx]), 0.3), rtol=1e-13)
    assert critic_step_scale("td", z, phi, 0.3) == 0.3
    with pytest.raises(ValueError, match="critic must be one of"):
        critic_step_scale("lstd", z, phi, 0.3)
    with pytest.raises(ValueError, match="needs the TD error"):
        critic_step_scale("obgd", z, phi, 0.3)
    # ObGD by hand: z = (1, -2, 2), ||z||_1 = 5, delta = 3, kappa 2, alpha_v 1: 1 / (1 * 2 * 3 * 5) = 1/30;
    # a small step is left as it is: alpha_v 0.01 -> 0.01 * 2 * 3 * 5 = 0.3 <= 1
    z3 = np.array([1.0, -2.0, 2.0])
    assert float(critic_step_scale("obgd", z3, z3, 1.0, delta=3.0)) == pytest.approx(1.0 / 30.0, rel=1e-15)
    assert float(critic_step_scale("obgd", z3, z3, 0.01, delta=3.0)) == 0.01
    assert float(critic_step_scale("obgd", z3, z3, 1.0, delta=0.5, kappa=1.0)) == pytest.approx(1.0 / 5.0, rel=1e-15)


def test_critic_steps_vanish_at_delta_zero() -> None:
    rng = np.random.default_rng(14)
    for sign in (1.0, -1.0):
        v, z, phi, _, _ = critic_problem(rng, 6, sign)
        for alpha_v in (0.01, 1.0, 100.0):
            np.testing.assert_array_equal(td_lambda_update(v, z, 0.0, alpha_v), v)
            np.testing.assert_array_equal(implicit_td_lambda_update(v, z, phi, 0.0, alpha_v), v)
            np.testing.assert_array_equal(normalized_td_lambda_update(v, z, 0.0, alpha_v), v)


class _MRP:
    """A random 6-state Markov reward process with 3 features of both signs; TD(lambda) in closed form."""

    def __init__(self, seed: int = 3, gamma: float = 0.9, lam: float = 0.7, steps: int = 20_000) -> None:
        rng = np.random.default_rng(seed)
        ns, n = 6, 3
        p = rng.uniform(size=(ns, ns)) ** 3
        p /= p.sum(1, keepdims=True)
        eigval, eigvec = np.linalg.eig(p.T)
        d = np.real(eigvec[:, np.argmin(np.abs(eigval - 1.0))])
        d /= d.sum()  # stationary distribution
        self.p, self.d, self.gamma, self.lam = p, d, gamma, lam
        self.features = rng.normal(size=(ns, n))
        self.rewards = rng.normal(size=(ns, ns))  # r(s, s'): not realizable by the features
        # stationary accumulating trace z_t = sum_k (gamma lam)^k phi(s_{t-k}):
        # E[z phi^T] = Phi^T D M Phi, E[z phi'^T] = Phi^T D M P Phi, E[z r] = Phi^T D M rbar, M = (I - gamma lam P)^-1
        phi_d = self.features.T @ np.diag(d)
        m = np.linalg.inv(np.eye(ns) - gamma * lam * p)
        self.c = phi_d @ m @ self.features
        self.g = phi_d @ m @ p @ self.features
        self.b = phi_d @ m @ (p * self.rewards).sum(1)
        self.a = self.c - gamma * self.g  # TD(lambda)'s A: the fixed point solves A v = b
        self.zz = (self.c + self.c.T - phi_d @ self.features) / (1.0 - (gamma * lam) ** 2)  # E[z z^T]
        # one long trajectory
        s = np.empty(steps + 1, dtype=int)
        s[0] = rng.choice(ns, p=d)
        cumulative = p.cumsum(1)
        for t, u in enumerate(rng.uniform(size=steps)):
            s[t + 1] = min(int(np.searchsorted(cumulative[s[t]], u)), ns - 1)
        self.states = s
        self.phi, self.phi_next = self.features[s[:-1]], self.features[s[1:]]
        self.z = np.empty_like(self.phi)
        z = np.zeros(n)
        for t in range(steps):
            z = trace_update(z, self.phi[t], gamma, lam)
            self.z[t] = z

    def sample_fixed_point(self, critic: str, alpha_v: float, rewards: np.ndarray) -> np.ndarray:
        """Fixed point of the critic's per-sample update averaged over the trajectory: E[scale delta z] = 0."""
        scale = critic_step_scale(critic, self.z, self.phi, alpha_v) * np.ones(len(self.z))
        weighted = scale[:, None] * self.z
        a = weighted.T @ (self.phi - self.gamma * self.phi_next)
        return np.linalg.solve(a, weighted.T @ rewards)


def test_critic_expected_updates_share_the_td_lambda_fixed_point() -> None:
    """On the MRP, TD(lambda), implicit TD and normalised TD in expectation all converge to A^-1 b."""
    mrp = _MRP()
    v_star = np.linalg.solve(mrp.a, mrp.b)
    assert np.linalg.norm(v_star) > 0.5
    # the closed forms agree with the trajectory's averages (a check of the MRP algebra)
    steps = len(mrp.z)
    np.testing.assert_allclose(mrp.z.T @ mrp.phi / steps, mrp.c, atol=0.03 * np.abs(mrp.c).max())
    np.testing.assert_allclose(mrp.z.T @ mrp.z / steps, mrp.zz, atol=0.03 * np.abs(mrp.zz).max())
    n, alpha_v, gamma = len(v_star), 0.1, mrp.gamma
    v_td = v_imp = v_norm = np.zeros(n)
    for _ in range(3000):
        v_td = v_td + alpha_v * (mrp.b - mrp.a @ v_td)
        # implicit: (I + alpha_v E[z phi^T]) v' = v + alpha_v E[(r + gamma phi'^T v) z]
        v_imp = np.linalg.solve(np.eye(n) + alpha_v * mrp.c, v_imp + alpha_v * (mrp.b + gamma * mrp.g @ v_imp))
        # normalised: (I + alpha_v E[z z^T]) (v' - v) = alpha_v E[delta z]
        v_norm = v_norm + alpha_v * np.linalg.solve(np.eye(n) + alpha_v * mrp.zz, mrp.b - mrp.a @ v_norm)
    for v in (v_td, v_imp, v_norm):
        np.testing.assert_allclose(v, v_star, rtol=0, atol=1e-10)


def test_critic_sample_updates_fixed_points() -> None:
    """Per sample, implicit and normalised TD reweight the samples by their step size: realizable values are
    still the fixed point of all three; otherwise their fixed point moves away from TD(lambda)'s by O(alpha_v)."""
    mrp = _MRP()
    assert ((mrp.phi * mrp.z).sum(-1) < 0).any()  # the implicit step's explicit branch is exercised
    # realizable: r = phi^T v_true - gamma phi'^T v_true, so delta = 0 at v_true on every transition
    v_true = np.array([0.5, -1.0, 2.0])
    realizable = mrp.phi @ v_true - mrp.gamma * mrp.phi_next @ v_true
    for critic in ("td", "implicit", "normalized"):  # (ObGD's step depends on delta: no linear fixed point)
        np.testing.assert_allclose(mrp.sample_fixed_point(critic, 0.1, realizable), v_true, rtol=0, atol=1e-12)
    # and the stochastic iteration of every critic step gets there
    v = {critic: np.zeros(3) for critic in CRITICS}
    for t in range(5000):
        for critic in CRITICS:
            delta = td_error(realizable[t], mrp.phi_next[t] @ v[critic], mrp.phi[t] @ v[critic], mrp.gamma, 1.0)
            scale = critic_step_scale(critic, mrp.z[t], mrp.phi[t], 0.05, delta=delta)
            v[critic] = td_lambda_update(v[critic], mrp.z[t], delta, scale)
    for critic in CRITICS:
        np.testing.assert_allclose(v[critic], v_true, rtol=0, atol=1e-9, err_msg=critic)

    # not realizable: a bias of order alpha_v
    rewards = mrp.rewards[mrp.states[:-1], mrp.states[1:]]
    v_td = mrp.sample_fixed_point("td", 0.1, rewards)
    np.testing.assert_allclose(mrp.sample_fixed_point("td", 1e-3, rewards), v_td, rtol=1e-12)  # TD: no bias
    for critic in ("implicit", "normalized"):
        bias = {a: np.linalg.norm(mrp.sample_fixed_point(critic, a, rewards) - v_td) for a in (0.1, 1e-2, 1e-3)}
        assert bias[0.1] > 0.5 * np.linalg.norm(v_td)
        assert 8.0 < bias[1e-2] / bias[1e-3] < 12.0  # linear in alpha_v


# --- eta, divergence ---------------------------------------------------------------------------------------


def test_implicit_eta() -> None:
    e = np.array([1.0, 2.0, 2.0])  # |e|^2 = 9
    assert float(implicit_eta(e, 0.0)) == 1.0
    assert float(implicit_eta(e, 1.0)) == pytest.approx(0.1, rel=1e-15)
    assert float(implicit_eta(e, 1.0 / 9.0)) == pytest.approx(0.5, rel=1e-15)
    eb = np.array([[1.0, 2.0, 2.0], [0.0, 0.0, 0.0], [3.0, 4.0, 0.0]])
    np.testing.assert_allclose(implicit_eta(eb, np.array([1.0, 5.0, 0.04])), [0.1, 1.0, 0.5], rtol=1e-15)
    # E_t e_t = eta_t e_t (proof of Theorem 1), with E_t built densely
    beta = 0.3
    big_e = np.eye(3) - beta / (1.0 + beta * 9.0) * np.outer(e, e)
    np.testing.assert_allclose(big_e @ e, float(implicit_eta(e, beta)) * e, rtol=1e-14)


def test_diverged() -> None:
    assert bool(diverged(np.array([np.nan, 0.0]), 10.0))
    assert bool(diverged(np.array([np.inf, 0.0]), 10.0))
    assert bool(diverged(np.array([-np.inf, 0.0]), 10.0))
    assert bool(diverged(np.array([6.0, 8.0]), 9.99))  # norm 10
    assert not bool(diverged(np.array([6.0, 8.0]), 10.0))  # at the threshold: not diverged
    assert not bool(diverged(np.array([6.0, 8.0]), 10.01))
    assert not bool(diverged(np.zeros(3), 0.0))
    mask = diverged(np.array([[3.0, 4.0], [np.nan, 1.0], [30.0, 40.0], [1.0, np.inf], [0.1, 0.1]]), 10.0)
    np.testing.assert_array_equal(mask, [False, True, True, True, False])
    # a norm that overflows to inf from finite entries counts as diverged
    with np.errstate(over="ignore"):
        assert bool(diverged(np.array([1e200, 1e200]), 1e300))


def test_divergence_error() -> None:
    assert issubclass(DivergenceError, ValueError)
    err = DivergenceError("theta", 12345, 67, float("nan"), 1e6)
    assert isinstance(err, ValueError)
    msg = str(err)
    assert "theta" in msg and "12345" in msg and "67" in msg
    assert (err.quantity, err.step, err.episode, err.threshold) == ("theta", 12345, 67, 1e6)
    with pytest.raises(ValueError, match=r"\|\|w\|\|.*step 3, episode 4"):
        raise DivergenceError("w", 3, 4, float("inf"), 100.0)
