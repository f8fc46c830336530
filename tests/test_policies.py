"""Tests of the I2NAC policy: compatible features psi = grad log pi (eq. 1-2), network, spaces."""

from __future__ import annotations

import math

import numpy as np
import pytest
import reference as ref
import torch as th
from gymnasium import spaces

from sb3_i2nac.policies import ACTIVATIONS, DEFAULT_NET_ARCH, I2NACPolicy, MlpLayout, mlp_backward, mlp_forward

PI = math.pi


def paper_spaces() -> tuple[spaces.Box, spaces.Box]:
    obs = spaces.Box(np.array([-PI, -15.0]), np.array([PI, 15.0]), dtype=np.float64)
    return obs, spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)


def make_policy(case: str) -> I2NACPolicy:
    th.manual_seed(0)
    if case == "paper":
        return I2NACPolicy(*paper_spaces())
    if case == "box3":
        obs = spaces.Box(np.array([-PI, -np.inf, -1.0, -2.0]), np.array([PI, np.inf, 1.0, 2.0]), dtype=np.float64)
        return I2NACPolicy(obs, spaces.Box(-2.0, 2.0, (3,), dtype=np.float32), net_arch=[8, 6], activation_fn="tanh")
    if case.startswith("discrete"):
        activation = case.split("-")[1]
        obs = spaces.Box(-1.0, 1.0, (3,), dtype=np.float64)
        return I2NACPolicy(obs, spaces.Discrete(4), net_arch=[7, 5], activation_fn=activation)
    raise AssertionError(case)


def random_obs(policy: I2NACPolicy, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    low = np.where(np.isfinite(policy.observation_space.low), policy.observation_space.low, -3.0)
    high = np.where(np.isfinite(policy.observation_space.high), policy.observation_space.high, 3.0)
    size = (policy.obs_dim,) if n is None else (n, policy.obs_dim)
    return rng.uniform(low, high, size=size)


def random_noise(policy: I2NACPolicy, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    if policy.is_discrete:
        return rng.uniform(size=() if n is None else (n,))
    return rng.normal(size=(policy.action_dim,) if n is None else (n, policy.action_dim))


def random_theta(policy: I2NACPolicy, rng: np.random.Generator) -> np.ndarray:
    theta = policy.theta.detach().numpy().copy()
    return theta + rng.normal(scale=0.5, size=theta.shape)


def finite_difference_psi(policy: I2NACPolicy, theta: np.ndarray, obs: np.ndarray, action, h: float = 1e-6):
    grad = np.empty_like(theta)
    for i in range(theta.shape[0]):
        step = np.zeros_like(theta)
        step[i] = h
        grad[i] = (policy.log_prob(theta + step, obs, action) - policy.log_prob(theta - step, obs, action)) / (2 * h)
    return grad


CASES = ["paper", "box3", "discrete-relu", "discrete-sigmoid"]


@pytest.mark.parametrize("case", CASES)
def test_psi_equals_finite_differences_of_log_pi(case: str) -> None:
    policy = make_policy(case)
    rng = np.random.default_rng(CASES.index(case))
    for trial in range(3):
        theta = random_theta(policy, rng)
        obs = random_obs(policy, rng)
        noise = random_noise(policy, rng)
        if trial == 2 and not policy.is_discrete:
            noise = np.full(policy.action_dim, 4.0)  # a sample far outside [-1, 1]: psi of the unclipped action
        action, psi, _ = policy.sample_and_psi(theta, obs, noise)
        assert psi.shape == (policy.num_params,)
        if policy.is_discrete:
            assert int(action) == action and 0 <= int(action) < 4
        fd = finite_difference_psi(policy, theta, obs, action)
        np.testing.assert_allclose(psi, fd, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("case", CASES)
def test_psi_equals_torch_autograd(case: str) -> None:
    """The kernels' hand-derived psi against torch autograd of log pi written independently in torch
    (tests/reference.py, the pre-kernel formulas)."""
    policy = make_policy(case)
    rng = np.random.default_rng(10 + CASES.index(case))
    n = 5
    theta = random_theta(policy, rng)
    obs = random_obs(policy, rng, n)
    noise = random_noise(policy, rng, n)
    action, psi, params = policy.sample_and_psi(theta, obs, noise)
    assert psi.shape == (n, policy.num_params)
    # the distribution and log pi agree with the reference's (the kernel's sigmoid is 1 / (1 + exp(-x))
    # and its sums run in another order: equal to rounding)
    for p, p_ref in zip(params, ref.distribution_params(policy, theta, obs), strict=True):
        np.testing.assert_allclose(p, p_ref.numpy(), rtol=1e-12, atol=1e-14)
    logp_ref = ref.log_prob(policy, theta, obs, action).numpy()
    np.testing.assert_allclose(policy.log_prob(theta, obs, action), logp_ref, rtol=1e-12, atol=1e-12)
    if not policy.is_discrete:  # the sample is mean + std * noise
        np.testing.assert_allclose(action, params[0] + params[1] * noise, rtol=1e-15, atol=1e-15)
    action_t = th.as_tensor(action)
    for b in range(n):
        theta_t = th.tensor(theta, dtype=th.float64, requires_grad=True)
        logp = ref.log_prob(policy, theta_t, obs[b], action_t[b])
        (grad,) = th.autograd.grad(logp, theta_t)
        np.testing.assert_allclose(psi[b], grad.numpy(), rtol=1e-12, atol=1e-12)
    # per-sample theta (the population engine's layout): one backward gives every row
    thetas = theta + rng.normal(scale=0.1, size=(n, policy.num_params))
    action_rows, psi_rows, _ = policy.sample_and_psi(thetas, obs, noise)
    theta_b = th.tensor(thetas, dtype=th.float64, requires_grad=True)
    logp = ref.log_prob(policy, theta_b, obs, action_rows)
    assert logp.shape == (n,)
    (grad_b,) = th.autograd.grad(logp.sum(), theta_b)
    np.testing.assert_allclose(psi_rows, grad_b.numpy(), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("case", CASES)
def test_batched_psi_equals_row_by_row(case: str) -> None:
    policy = make_policy(case)
    rng = np.random.default_rng(20 + CASES.index(case))
    n = 5
    theta = random_theta(policy, rng)
    obs = random_obs(policy, rng, n)
    noise = random_noise(policy, rng, n)
    action, psi, params = policy.sample_and_psi(theta, obs, noise)
    for b in range(n):
        a_b, psi_b, params_b = policy.sample_and_psi(theta, obs[b], noise[b])
        np.testing.assert_allclose(action[b], a_b, rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(psi[b], psi_b, rtol=1e-12, atol=1e-13)
        for p, p_b in zip(params, params_b, strict=True):
            np.testing.assert_allclose(p[b], p_b, rtol=1e-14, atol=1e-15)
    # per-sample theta (the population engine's layout) gives the same numbers
    action_b, psi_b, _ = policy.sample_and_psi(np.tile(theta, (n, 1)), obs, noise)
    np.testing.assert_allclose(action_b, action, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(psi_b, psi, rtol=1e-12, atol=1e-13)
    # any leading batch shape: (2, 3) rows are the same as 6 rows
    obs6, noise6 = random_obs(policy, rng, 6), random_noise(policy, rng, 6)
    action6, psi6, _ = policy.sample_and_psi(theta, obs6, noise6)
    action23, psi23, _ = policy.sample_and_psi(theta, obs6.reshape(2, 3, -1), noise6.reshape(2, 3, *noise6.shape[1:]))
    assert psi23.shape == (2, 3, policy.num_params)
    np.testing.assert_array_equal(action23.reshape(action6.shape), action6)
    np.testing.assert_array_equal(psi23.reshape(6, -1), psi6)


# --- the flat-parameter MLP: mlp_forward / mlp_backward -------------------------------------------------------


@pytest.mark.parametrize("layer_norm", [False, True])
@pytest.mark.parametrize("activation", ACTIVATIONS)
@pytest.mark.parametrize("sizes", [(3, 2), (4, 6, 5, 3), (2, 7, 4), (3, 10, 2)])
def test_mlp_forward_and_backward_equal_torch_reference(
    sizes: tuple[int, ...], activation: str, layer_norm: bool
) -> None:
    """mlp_forward against the torch reference's forward pass (torch's own layer_norm with ``layer_norm``);
    mlp_backward(grad_out) against torch autograd of ``grad_out . output`` (a vector-Jacobian product), for
    shared and per-sample theta and a 2-D batch. (3, 10, 2) is the paper's network (its unrolled kernels)."""
    layout = MlpLayout(sizes, activation, layer_norm)
    rng = np.random.default_rng(sum(sizes) + ACTIVATIONS.index(activation))
    batch = (2, 3)
    theta = rng.normal(size=layout.num_params)
    thetas = rng.normal(size=(*batch, layout.num_params))
    x = rng.normal(size=(*batch, sizes[0]))
    grad_out = rng.normal(size=(*batch, sizes[-1]))
    for th_arg in (theta, thetas):
        x_before, g_before, theta_before = x.copy(), grad_out.copy(), th_arg.copy()
        out, inputs = mlp_forward(layout, th_arg, x)
        assert out.shape == (*batch, sizes[-1])
        assert [h.shape for h in inputs] == [(*batch, n) for n in sizes[:-1]]
        theta_t = th.tensor(np.broadcast_to(th_arg, (*batch, layout.num_params)), requires_grad=True)
        out_ref, inputs_ref = ref.mlp_forward(sizes, activation, theta_t, x, layer_norm)
        np.testing.assert_allclose(out, out_ref.detach().numpy(), rtol=1e-12, atol=1e-13)
        for h, h_ref in zip(inputs, inputs_ref, strict=True):
            np.testing.assert_allclose(h, h_ref.detach().numpy(), rtol=1e-12, atol=1e-13)
        psi = mlp_backward(layout, th_arg, inputs, grad_out)
        assert psi.shape == (*batch, layout.num_params)
        (grad,) = th.autograd.grad((out_ref * th.as_tensor(grad_out)).sum(), theta_t)
        np.testing.assert_allclose(psi, grad.numpy(), rtol=1e-12, atol=1e-12)
        # one sample, unbatched
        one = th_arg if th_arg.ndim == 1 else th_arg[1, 2]
        out_1, inputs_1 = mlp_forward(layout, one, x[1, 2])
        np.testing.assert_allclose(out_1, out[1, 2], rtol=1e-15, atol=1e-15)
        np.testing.assert_allclose(
            mlp_backward(layout, one, inputs_1, grad_out[1, 2]), psi[1, 2], rtol=1e-15, atol=1e-15
        )
        # pure: nothing written into the arguments
        np.testing.assert_array_equal(x, x_before)
        np.testing.assert_array_equal(grad_out, g_before)
        np.testing.assert_array_equal(th_arg, theta_before)


# --- the paper's network, by hand --------------------------------------------------------------------------


def hand_forward_paper(theta: np.ndarray, obs: np.ndarray) -> tuple[float, float]:
    """The paper's net by hand: input (cos q, sin q, qdot), 10 sigmoid units, mean tanh, std sigmoid+0.01."""
    x = np.array([math.cos(obs[0]), math.sin(obs[0]), obs[1]])
    w1 = theta[:30].reshape(10, 3)
    b1 = theta[30:40]
    w2 = theta[40:60].reshape(2, 10)
    b2 = theta[60:62]
    hidden = 1.0 / (1.0 + np.exp(-(w1 @ x + b1)))
    out = w2 @ hidden + b2
    return math.tanh(out[0]), 1.0 / (1.0 + math.exp(-out[1])) + 0.01


def test_default_network_is_the_papers() -> None:
    policy = make_policy("paper")
    assert policy.net_arch == list(DEFAULT_NET_ARCH) == [10]
    assert policy.layout.sizes == (3, 10, 2)
    assert policy.layout.activation == "sigmoid"
    assert policy.activation_fn == "sigmoid"
    assert policy.sigma0 == 0.01
    assert policy.num_params == 3 * 10 + 10 + 10 * 2 + 2 == 62
    assert policy.theta.dtype == th.float64 and not policy.theta.requires_grad
    rng = np.random.default_rng(30)
    for _ in range(20):
        theta = random_theta(policy, rng) * 3.0
        obs = random_obs(policy, rng)
        mean, std, unit = policy.distribution_params(theta, obs)
        assert 0.01 < float(std[0]) < 1.01
        assert -1.0 <= float(mean[0]) <= 1.0
        np.testing.assert_allclose(float(std[0]), float(unit[0]) + 0.01, rtol=1e-15)
        hand_mean, hand_std = hand_forward_paper(theta, obs)
        np.testing.assert_allclose(float(mean[0]), hand_mean, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(float(std[0]), hand_std, rtol=1e-12)
        a = float(rng.normal())
        hand_logp = -math.log(hand_std) - 0.5 * ((a - hand_mean) / hand_std) ** 2 - 0.5 * math.log(2 * PI)
        np.testing.assert_allclose(float(policy.log_prob(theta, obs, np.array([a]))), hand_logp, rtol=1e-12)


def test_net_arch_none_is_the_default_network() -> None:
    """SB3 passes ``net_arch=None`` for "the default": the paper's one hidden layer of 10 units."""
    th.manual_seed(0)
    policy = I2NACPolicy(*paper_spaces(), net_arch=None)
    assert policy.net_arch == [10]
    assert policy.layout.sizes == (3, 10, 2)
    assert policy.num_params == 62
    assert policy._get_constructor_parameters()["net_arch"] == [10]  # saved as the explicit default
    default = make_policy("paper")  # net_arch left out, the same seed
    assert default.layout == policy.layout
    assert th.equal(default.theta, policy.theta)
    # other SB3 spaces too (Pendulum-v1-like observation, no angle dimension)
    obs = spaces.Box(np.array([-1.0, -1.0, -8.0]), np.array([1.0, 1.0, 8.0]), dtype=np.float64)
    assert I2NACPolicy(obs, spaces.Discrete(3), net_arch=None).layout.sizes == (3, 10, 3)


def test_initial_theta_layout_and_keys() -> None:
    """Hidden weights in U(-1/sqrt(fan_in), 1/sqrt(fan_in)), output weights that times init_scale, biases 0;
    one row per key, each row a function of its key only."""
    obs = spaces.Box(-1.0, 1.0, (4,), dtype=np.float64)
    policy = I2NACPolicy(obs, spaces.Box(-1.0, 1.0, (2,), dtype=np.float32), net_arch=[30, 20], init_scale=0.5)
    keys = np.arange(6, dtype=np.uint64).reshape(2, 3) * np.uint64(1_000_003)
    thetas = policy.initial_theta(keys).numpy()
    assert thetas.shape == (2, 3, policy.num_params)
    np.testing.assert_array_equal(policy.initial_theta(keys[1:, 1:2]).numpy()[0, 0], thetas[1, 1])
    assert len({row.tobytes() for row in thetas.reshape(6, -1)}) == 6  # distinct keys, distinct draws
    start = 0
    sizes = policy.layout.sizes
    for layer, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        bound = (0.5 if layer == len(sizes) - 2 else 1.0) / math.sqrt(n_in)
        weights = thetas[..., start : start + n_in * n_out]
        biases = thetas[..., start + n_in * n_out : start + n_in * n_out + n_out]
        assert np.all(np.abs(weights) <= bound)
        assert np.abs(weights).max() > 0.9 * bound  # fills the range (6 x 600 or more draws per hidden layer)
        np.testing.assert_array_equal(biases, 0.0)
        start += n_in * n_out + n_out
    assert start == policy.num_params
    # no keys: one draw from torch's global generator (SB3's set_random_seed), shape (P,)
    th.manual_seed(5)
    first = policy.initial_theta()
    th.manual_seed(5)
    assert first.shape == (policy.num_params,) and first.dtype == th.float64
    assert th.equal(policy.initial_theta(), first)


def test_psi_stays_finite_when_units_saturate() -> None:
    policy = make_policy("paper")
    rng = np.random.default_rng(31)
    theta = random_theta(policy, rng) * 1e3
    mean, std, _ = policy.distribution_params(theta, np.array([0.3, 5.0]))
    assert 0.01 <= float(std[0]) <= 1.01 and -1.0 <= float(mean[0]) <= 1.0
    _, psi, _ = policy.sample_and_psi(theta, np.array([0.3, 5.0]), np.array([1.0]))
    assert np.all(np.isfinite(psi))


def test_remark1_gaussian_eligibility_of_output_bias() -> None:
    """The output-bias entries of psi are Remark 1's psi_mu and psi_sigma times the squash slopes."""
    policy = make_policy("paper")
    rng = np.random.default_rng(32)
    theta = random_theta(policy, rng)
    obs = np.array([1.0, -3.0])
    action, psi, (mean, std, unit) = policy.sample_and_psi(theta, obs, np.array([0.7]))
    mu, sigma, u, a = float(mean[0]), float(std[0]), float(unit[0]), float(action[0])
    psi_mu = (a - mu) / sigma**2
    psi_sigma = ((a - mu) ** 2 - sigma**2) / sigma**3
    np.testing.assert_allclose(psi[60], psi_mu * (1.0 - mu**2), rtol=1e-12)
    np.testing.assert_allclose(psi[61], psi_sigma * u * (1.0 - u), rtol=1e-12)


# --- angle embedding ---------------------------------------------------------------------------------------


def test_angle_embedding_paper_spaces() -> None:
    policy = make_policy("paper")
    assert policy.angle_dims == (0,)
    assert policy.input_dim == 3
    q, qdot = 0.8, -4.0
    np.testing.assert_allclose(policy.network_input(np.array([q, qdot])), [math.cos(q), math.sin(q), qdot], rtol=1e-15)
    batch = np.array([[q, qdot], [-2.0, 7.0]])
    expected = np.array([[math.cos(q), math.sin(q), qdot], [math.cos(-2.0), math.sin(-2.0), 7.0]])
    np.testing.assert_allclose(policy.network_input(batch), expected, rtol=1e-15)


def test_angle_embedding_float32_paper_space() -> None:
    """The env's own float32 space (bounds -pi, pi rounded to float32) is still detected as an angle."""
    high = np.array([PI, 15.0], dtype=np.float32)
    policy = I2NACPolicy(spaces.Box(-high, high, dtype=np.float32), spaces.Box(-1.0, 1.0, (1,), dtype=np.float32))
    assert policy.angle_dims == (0,)
    assert policy.layout.sizes == (3, 10, 2)


def test_angle_embedding_pendulum_v1_and_explicit() -> None:
    obs = spaces.Box(np.array([-1.0, -1.0, -8.0]), np.array([1.0, 1.0, 8.0]), dtype=np.float64)
    act = spaces.Box(-2.0, 2.0, (1,), dtype=np.float32)
    policy = I2NACPolicy(obs, act)
    assert policy.angle_dims == ()
    assert policy.layout.sizes == (3, 10, 2)
    x = np.array([0.5, -0.5, 3.0])
    np.testing.assert_array_equal(policy.network_input(x), x)
    explicit = I2NACPolicy(obs, act, angle_dims=[2])
    assert explicit.angle_dims == (2,)
    np.testing.assert_allclose(explicit.network_input(x), [math.cos(3.0), math.sin(3.0), 0.5, -0.5], rtol=1e-15)
    with pytest.raises(ValueError, match="angle_dims"):
        I2NACPolicy(obs, act, angle_dims=[5])
    with pytest.raises(ValueError, match="angle_dims"):
        I2NACPolicy(obs, act, angle_dims=[-1])
    with pytest.raises(ValueError, match="angle_dims"):
        I2NACPolicy(obs, act, angle_dims="all")


# --- actions -----------------------------------------------------------------------------------------------


def test_to_env_action_rescales_and_clips() -> None:
    obs = spaces.Box(-1.0, 1.0, (2,), dtype=np.float64)
    policy = I2NACPolicy(obs, spaces.Box(-2.0, 2.0, (1,), dtype=np.float32))
    np.testing.assert_allclose(policy.to_env_action(np.array([0.5])), [1.0])
    np.testing.assert_allclose(policy.to_env_action(np.array([3.0])), [2.0])
    np.testing.assert_allclose(policy.to_env_action(np.array([-3.0])), [-2.0])
    np.testing.assert_allclose(policy.to_env_action(np.array([-1.0])), [-2.0])
    asym = I2NACPolicy(
        obs, spaces.Box(np.array([0.0, -1.0], dtype=np.float32), np.array([10.0, 3.0], dtype=np.float32))
    )
    np.testing.assert_allclose(asym.to_env_action(np.array([0.0, 0.5])), [5.0, 2.0])
    np.testing.assert_allclose(asym.to_env_action(np.array([[-1.0, 1.0], [2.0, -7.0]])), [[0.0, 3.0], [10.0, -1.0]])
    unbounded = I2NACPolicy(obs, spaces.Box(-np.inf, np.inf, (1,), dtype=np.float32))
    np.testing.assert_allclose(unbounded.to_env_action(np.array([7.5])), [7.5])
    discrete = I2NACPolicy(obs, spaces.Discrete(3))
    assert discrete.to_env_action(np.int64(2)) == 2


def test_deterministic_predict_box_is_scaled_mean() -> None:
    obs_space, _ = paper_spaces()
    th.manual_seed(1)
    policy = I2NACPolicy(obs_space, spaces.Box(-2.0, 2.0, (1,), dtype=np.float32))
    rng = np.random.default_rng(40)
    policy.theta.data = th.as_tensor(random_theta(policy, rng) * 3.0)
    theta = policy.theta.detach().numpy()
    obs = np.array([[0.4, 3.0], [-2.5, -11.0], [3.0, 0.0]])
    actions, _ = policy.predict(obs, deterministic=True)
    assert actions.shape == (3, 1)
    obs32 = obs.astype(np.float32).astype(np.float64)  # SB3 feeds float32 observations
    for b in range(3):
        mean, _ = hand_forward_paper(theta, obs32[b])
        np.testing.assert_allclose(actions[b, 0], 2.0 * mean, rtol=1e-6, atol=1e-6)
    single, _ = policy.predict(obs[0], deterministic=True)
    np.testing.assert_allclose(single, actions[0], rtol=1e-6)
    again, _ = policy.predict(obs, deterministic=True)
    np.testing.assert_array_equal(again, actions)


def test_deterministic_predict_discrete_is_argmax() -> None:
    policy = make_policy("discrete-sigmoid")
    rng = np.random.default_rng(41)
    policy.theta.data = th.as_tensor(random_theta(policy, rng) * 4.0)
    theta = policy.theta.detach().numpy()
    obs = rng.uniform(-1, 1, size=(6, 3))
    actions, _ = policy.predict(obs, deterministic=True)
    obs32 = obs.astype(np.float32).astype(np.float64)
    for b in range(6):
        (probs,) = policy.distribution_params(theta, obs32[b])
        np.testing.assert_allclose(probs.sum(), 1.0, rtol=1e-14)
        assert int(actions[b]) == int(np.argmax(probs))
        # log pi of every action is the log of a softmax over the logits (independent of probs above)
        logps = np.array([policy.log_prob(theta, obs32[b], np.int64(k)) for k in range(4)])
        np.testing.assert_allclose(np.exp(logps).sum(), 1.0, rtol=1e-12)
        assert int(actions[b]) == int(np.argmax(logps))


@pytest.mark.parametrize("case", ["paper", "box3", "discrete-sigmoid"])
@pytest.mark.parametrize("deterministic", [True, False])
def test_predict_equals_sb3s_predict_through_torch(case: str, deterministic: bool) -> None:
    """I2NACPolicy.predict keeps the observations in numpy; SB3's BasePolicy.predict goes through torch tensors
    and _predict. Same actions, dtypes and shapes (one and several observations, float32 and float64), and the
    same torch noise when sampling."""
    from stable_baselines3.common.policies import BasePolicy

    policy = make_policy(case)
    rng = np.random.default_rng(43)
    policy.theta.data = th.as_tensor(random_theta(policy, rng) * 3.0)
    high = policy.observation_space.high.clip(-5, 5)
    for shape in (policy.observation_space.shape, (7, *policy.observation_space.shape)):
        for dtype in (np.float32, np.float64):
            obs = rng.uniform(-1.5 * high, 1.5 * high, size=shape).astype(dtype)  # some out of the Box
            th.manual_seed(5)
            ours, state = policy.predict(obs, deterministic=deterministic)
            th.manual_seed(5)
            sb3s, _ = BasePolicy.predict(policy, obs, deterministic=deterministic)
            assert state is None and ours.dtype == sb3s.dtype and ours.shape == sb3s.shape
            np.testing.assert_array_equal(ours, sb3s)
            if not policy.is_discrete:
                assert np.all(np.abs(ours) <= policy.action_space.high)  # clipped to the Box
    with pytest.raises(ValueError, match="tuple"):  # SB3's check for a gym (obs, info) pair still applies
        policy.predict((np.zeros(policy.observation_space.shape), {}))
    with pytest.raises(ValueError):  # and its shape check
        policy.predict(np.zeros((3, 7)))


def test_discrete_inverse_cdf_sampling() -> None:
    policy = make_policy("discrete-relu")
    rng = np.random.default_rng(42)
    theta = random_theta(policy, rng) * 2.0
    obs = np.array([0.2, -0.7, 0.5])
    (probs,) = policy.distribution_params(theta, obs)
    cdf = np.cumsum(probs)
    assert np.all(probs > 1e-4)
    cases = [
        (0.0, 0),
        (cdf[0] - 1e-9, 0),
        (cdf[0] + 1e-9, 1),
        (cdf[1] - 1e-9, 1),
        (cdf[1] + 1e-9, 2),
        (cdf[2] - 1e-9, 2),
        (cdf[2] + 1e-9, 3),
        (1.0 - 1e-12, 3),
    ]
    for u, expected in cases:
        action, psi, _ = policy.sample_and_psi(theta, obs, np.array(u))
        assert int(action) == expected, (u, expected)
        # psi of the output bias layer is onehot(a) - p
        onehot = np.eye(4)[expected]
        np.testing.assert_allclose(psi[-4:], onehot - probs, rtol=1e-12, atol=1e-15)
    noise = np.array([u for u, _ in cases])
    obs_b = np.tile(obs, (len(cases), 1))
    actions, _, _ = policy.sample_and_psi(theta, obs_b, noise)
    np.testing.assert_array_equal(actions, [e for _, e in cases])
    assert actions.dtype == np.int64


def test_predict_values_is_linear_in_fourier_features() -> None:
    policy = make_policy("paper")
    rng = np.random.default_rng(43)
    assert policy.value_basis.num_features == 64
    policy.value_weights.data = th.as_tensor(rng.normal(size=64))
    obs = np.array([[0.0, 0.0], [-PI, -15.0]])
    values = policy.predict_values(th.as_tensor(obs)).numpy()
    assert values.shape == (2, 1)
    v = policy.value_weights.detach().numpy()
    mid = np.array([math.cos(PI * (i + j) / 2) for i in range(8) for j in range(8)])
    np.testing.assert_allclose(values[:, 0], [mid @ v, v.sum()], rtol=1e-12)


def test_policy_save_load_round_trip(tmp_path) -> None:
    """SB3's BasePolicy.save / load: constructor parameters must be accepted back by the constructor."""
    obs = spaces.Box(np.array([-np.inf, -1.0]), np.array([np.inf, 1.0]), dtype=np.float64)
    policy = I2NACPolicy(obs, spaces.Box(-2.0, 2.0, (1,), dtype=np.float32), net_arch=[4], sigma0=0.05)
    rng = np.random.default_rng(44)
    policy.theta.data = th.as_tensor(random_theta(policy, rng))
    policy.value_weights.data = th.as_tensor(rng.normal(size=policy.value_basis.num_features))
    policy.value_basis.update_statistics(rng.normal(2.0, 3.0, size=(50, 2)))
    path = tmp_path / "policy.pt"
    policy.save(str(path))
    loaded = I2NACPolicy.load(str(path))
    assert loaded.layout == policy.layout and loaded.sigma0 == 0.05
    assert th.equal(loaded.theta, policy.theta)
    assert th.equal(loaded.value_weights, policy.value_weights)
    probe = np.array([[5.0, 0.3], [-1.0, -0.2]])
    np.testing.assert_array_equal(loaded.value_basis.features(probe), policy.value_basis.features(probe))


def test_unbounded_action_space_builds_without_runtime_warning() -> None:
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        policy = I2NACPolicy(spaces.Box(-1.0, 1.0, (2,), dtype=np.float64), spaces.Box(-np.inf, np.inf, (1,)))
    np.testing.assert_array_equal(policy.to_env_action(np.array([7.5])), [7.5])


# --- bad inputs --------------------------------------------------------------------------------------------


def test_bad_spaces_and_arguments_raise() -> None:
    obs, act = paper_spaces()
    with pytest.raises(ValueError, match="observation"):
        I2NACPolicy(spaces.Dict({"x": obs}), act)
    with pytest.raises(ValueError, match="1-D Box"):
        I2NACPolicy(spaces.Box(-1.0, 1.0, (2, 2), dtype=np.float64), act)
    with pytest.raises(ValueError, match="action"):
        I2NACPolicy(obs, spaces.MultiDiscrete([2, 3]))
    with pytest.raises(ValueError, match="action"):
        I2NACPolicy(obs, spaces.Box(-1.0, 1.0, (2, 2), dtype=np.float32))
    for sigma0 in (0.0, -0.01, float("nan")):
        with pytest.raises(ValueError, match="sigma0"):
            I2NACPolicy(obs, act, sigma0=sigma0)
    with pytest.raises(ValueError, match="activation_fn"):
        I2NACPolicy(obs, act, activation_fn="elu")
    with pytest.raises(ValueError, match="net_arch"):
        I2NACPolicy(obs, act, net_arch=[10, 0])
    with pytest.raises(ValueError, match="use_sde"):
        I2NACPolicy(obs, act, use_sde=True)
    with pytest.raises(ValueError, match="fourier_order"):
        I2NACPolicy(obs, act, fourier_order=-1)


def test_expected_clipped_action_equals_the_integral_of_the_clipped_gaussian() -> None:
    """E[clip(a, -1, 1)], a ~ N(mu, sigma^2), against a numerical integral of the clipped density (an independent
    computation: trapezoid rule on a fine grid of the standard normal), and clip(mu) as sigma -> 0."""
    from sb3_i2nac.policies import expected_clipped_action

    mu = np.array([-2.0, -0.9, 0.0, 0.3, 0.95, 1.0, 3.0])
    sd = np.array([0.3, 1.0, 0.7, 0.05, 0.8, 0.5, 2.0])
    z = np.linspace(-12.0, 12.0, 400_001)
    density = np.exp(-0.5 * z * z) / math.sqrt(2 * math.pi)
    integral = [np.trapezoid(np.clip(m + s * z, -1.0, 1.0) * density, z) for m, s in zip(mu, sd, strict=True)]
    np.testing.assert_allclose(expected_clipped_action(mu, sd), integral, rtol=0, atol=1e-9)
    np.testing.assert_allclose(expected_clipped_action(mu, np.full(mu.shape, 1e-9)), np.clip(mu, -1, 1), atol=1e-12)


def test_deterministic_action_expected_is_the_mean_of_the_clipped_gaussian_in_env_units() -> None:
    from sb3_i2nac.policies import expected_clipped_action

    obs_space = spaces.Box(-np.ones(3), np.ones(3), dtype=np.float64)
    act_space = spaces.Box(np.array([-2.0, 0.0], np.float32), np.array([2.0, 1.0], np.float32), dtype=np.float32)
    kwargs = dict(net_arch=[8], init_scale=3.0, sigma0=0.5)
    mean_policy = I2NACPolicy(obs_space, act_space, **kwargs)
    policy = I2NACPolicy(obs_space, act_space, deterministic_action="expected", **kwargs)
    policy.theta.data.copy_(mean_policy.theta.data)
    obs = np.random.default_rng(0).uniform(-1, 1, size=(5, 3))
    mu, sd, _ = policy.distribution_params(policy.theta.detach().numpy(), obs)
    center, half = np.array([0.0, 0.5]), np.array([2.0, 0.5])
    expected = (center + half * expected_clipped_action(mu, sd)).astype(np.float32)
    np.testing.assert_array_equal(policy.predict(obs, deterministic=True)[0], expected)
    clipped_mean = np.clip((center + half * mu).astype(np.float32), act_space.low, act_space.high)
    np.testing.assert_array_equal(mean_policy.predict(obs, deterministic=True)[0], clipped_mean)
    assert not np.allclose(expected, mean_policy.predict(obs, deterministic=True)[0])  # sigma is wide here
    assert policy._get_constructor_parameters()["deterministic_action"] == "expected"
    with pytest.raises(ValueError, match="deterministic_action must be one of"):
        I2NACPolicy(obs_space, act_space, deterministic_action="mode")
