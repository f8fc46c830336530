"""The deep options: networks of MuJoCo size, the critic network, the normalisers, sparse initialisation.

Each compiled piece is checked against an independent torch reference (tests/reference.py: autograd of the
same function written in torch), one learner step against the equations written out, and the SB3 promises
(save, load, continue bit for bit; clear errors) for a model that uses every deep option at once.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import reference as ref
import torch as th
from gymnasium import spaces
from torch import nn

from sb3_i2nac import I2NAC, DivergenceError
from sb3_i2nac.policies import I2NACPolicy


class BoxEnv(gym.Env):
    """A ``dim``-dimensional unbounded observation, ``act``-dimensional action: a linear system with a quadratic
    reward (a small stand-in for a MuJoCo task's shapes), 200-step episodes."""

    def __init__(self, dim: int = 11, act: int = 3, scale: float = 1.0) -> None:
        self.observation_space = spaces.Box(-np.inf, np.inf, (dim,), np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, (act,), np.float32)
        self.scale = scale
        self._a = np.random.default_rng(0).normal(scale=0.3, size=(dim, act))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.t = 0
        self.s = self.np_random.normal(size=self.observation_space.shape)
        return self.s.copy(), {}

    def step(self, action):
        self.t += 1
        self.s = (
            0.9 * self.s
            + self._a @ np.asarray(action, dtype=np.float64)
            + 0.1 * self.np_random.normal(size=self.s.shape)
        )
        reward = self.scale * (1.0 - 0.1 * float(self.s @ self.s))
        return self.s.copy(), reward, False, self.t >= 200, {}


DEEP = {
    "net_arch": {"pi": [128, 128], "vf": [64, 64]},
    "activation_fn": "tanh",
    "normalize_input": True,
    "critic_features": "observation",
}


def deep_model(**kwargs) -> I2NAC:
    options = {
        "seed": 0,
        "gamma": 0.99,
        "warmup_episodes": 0,
        "critic": "obgd",
        "critic_learning_rate": 1.0,
        "scale_rewards": True,
        "policy_kwargs": DEEP,
        "n_steps": 50,
    }
    options.update(kwargs)
    return I2NAC("MlpPolicy", BoxEnv(), **options)


def _statistics(policy: I2NACPolicy, rng: np.random.Generator) -> None:
    """Give the one normaliser non-trivial running statistics."""
    policy.value_basis.update_statistics(rng.normal(1.5, 2.0, size=(40, policy.obs_dim)))


@pytest.mark.parametrize(
    ("activation", "layer_norm"), [("tanh", False), ("relu", False), ("leaky_relu", True), ("tanh", True)]
)
def test_psi_at_2x128_equals_torch_autograd_through_the_normaliser(activation: str, layer_norm: bool) -> None:
    """psi of a 2x128 policy fed the standardised observation equals torch autograd of log pi, to 1e-10 (with
    layer normalisation: autograd through torch's own ``layer_norm``)."""
    rng = np.random.default_rng(1)
    th.manual_seed(0)
    env = BoxEnv()
    policy = I2NACPolicy(
        env.observation_space,
        env.action_space,
        net_arch=[128, 128],
        activation_fn=activation,
        normalize_input=True,
        layer_norm=layer_norm,
    )
    _statistics(policy, rng)
    theta = policy.theta.detach().numpy() + rng.normal(scale=0.05, size=policy.num_params)
    obs = rng.normal(size=(4, policy.obs_dim))
    noise = rng.normal(size=(4, policy.action_dim))
    action, psi, _ = policy.sample_and_psi(theta, obs, noise)
    assert psi.shape == (4, policy.layout.num_params) and policy.layout.sizes == (11, 128, 128, 6)
    x = policy.value_basis.standardize(obs)
    mean, m2, count = (policy.value_basis.mean.numpy(), policy.value_basis.m2.numpy(), float(policy.value_basis.count))
    np.testing.assert_allclose(x, (obs - mean) / np.sqrt(m2 / count + 1e-8), rtol=1e-14)  # (s - mean) / std
    for b in range(4):
        theta_t = th.tensor(theta, dtype=th.float64, requires_grad=True)
        out, _ = ref.mlp_forward(policy.layout.sizes, activation, theta_t, x[b], layer_norm)
        mu, std, _ = ref.gaussian_head(out, policy.sigma0)
        logp = ref.gaussian_log_prob(th.as_tensor(action[b]), mu, std)
        (grad,) = th.autograd.grad(logp, theta_t)
        np.testing.assert_allclose(psi[b], grad.numpy(), rtol=1e-10, atol=1e-10)
    # the raw observation is a different input: psi changes (the normaliser is really in the forward pass)
    raw = I2NACPolicy(
        env.observation_space, env.action_space, net_arch=[128, 128], activation_fn=activation, layer_norm=layer_norm
    )
    assert not np.allclose(raw.sample_and_psi(theta, obs, noise)[1], psi)
    # and the normalisation is really in the network: without it, another psi
    plain = I2NACPolicy(
        env.observation_space,
        env.action_space,
        net_arch=[128, 128],
        activation_fn=activation,
        normalize_input=True,
        layer_norm=not layer_norm,
    )
    _statistics(plain, np.random.default_rng(1))
    assert not np.allclose(plain.sample_and_psi(theta, obs, noise)[1], psi)


@pytest.mark.parametrize(
    ("features", "layer_norm"), [("observation", False), ("fourier", False), ("observation", True)]
)
def test_critic_network_value_and_gradient_equal_torch_autograd(features: str, layer_norm: bool) -> None:
    rng = np.random.default_rng(2)
    th.manual_seed(0)
    env = BoxEnv()
    policy = I2NACPolicy(
        env.observation_space,
        env.action_space,
        net_arch={"pi": [16], "vf": [64, 32]},
        activation_fn="tanh",
        critic_features=features,
        fourier_order=3,
        layer_norm=layer_norm,
    )
    _statistics(policy, rng)
    layout = policy.critic_layout
    n_in = policy.value_basis.num_features if features == "fourier" else policy.obs_dim
    assert layout.sizes == (n_in, 64, 32, 1) and policy.num_critic_params == layout.num_params
    v = policy.value_weights.detach().numpy()
    assert np.isfinite(v).all() and np.count_nonzero(v) > 0.9 * (layout.num_params - 64 - 32 - 1)
    obs = rng.normal(size=(5, policy.obs_dim))
    x = policy.value_basis.features(obs) if features == "fourier" else policy.value_basis.standardize(obs)
    values = policy.values(obs)
    for b in range(5):
        v_t = th.tensor(v, dtype=th.float64, requires_grad=True)
        out, _ = ref.mlp_forward(layout.sizes, "tanh", v_t, x[b], layer_norm)
        (grad,) = th.autograd.grad(out[0], v_t)
        assert values[b] == pytest.approx(float(out[0]), rel=1e-12, abs=1e-12)
        from sb3_i2nac import kernels as K

        got_v, got_g = np.empty(1), np.empty((1, layout.num_params))
        sizes = layout.kernel_sizes
        K.critic_rows(v, np.ascontiguousarray(x[b : b + 1]), sizes, layout.activation_code, np.empty(layout.acts_size),
                      got_v, got_g)  # fmt: skip
        np.testing.assert_allclose(got_g[0], grad.numpy(), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(policy.predict_values(th.as_tensor(obs)).numpy()[:, 0], values, rtol=0, atol=0)


@pytest.mark.parametrize(
    ("critic", "layer_norm"),
    [("td", False), ("implicit", False), ("normalized", False), ("obgd", False), ("normalized", True), ("obgd", True)],
)
def test_one_deep_step_equals_the_equations(critic: str, layer_norm: bool) -> None:
    """act + observe with every deep option: the normaliser takes s, the reward is scaled by the running std of
    the discounted return and gets the entropy bonus -c log pi(a|s) (torch's density of the drawn sample), the
    critic network moves by its bounded TD(lambda) step along dV/dv (torch autograd), the NPG estimate by eq. (9)
    along psi, theta by alpha_theta w; with ``layer_norm``, both networks through torch's ``layer_norm``."""
    model = deep_model(
        critic=critic, critic_learning_rate=0.05, ent_coef=0.3, policy_kwargs={**DEEP, "layer_norm": layer_norm}
    )
    rng = np.random.default_rng(3)
    for _ in range(3):  # a few steps first: traces and statistics that are not trivial
        model.act(rng.normal(size=11))
        model.observe(float(rng.normal()), rng.normal(size=11), False, False)
    policy = model.policy
    before = {
        "v": policy.value_weights.detach().numpy().copy(),
        "theta": policy.theta.detach().numpy().copy(),
        "w": model.npg_estimate.copy(),
        "e": model.actor_trace[0].copy(),
        "z": model.critic_trace[0].copy(),
        "u": model.return_trace.copy(),
        "scale": model.reward_scale_stats.copy(),
        "count": float(policy.value_basis.count),
        "mean": policy.value_basis.mean.numpy().copy(),
        "m2": policy.value_basis.m2.numpy().copy(),
    }
    s, s2, r = rng.normal(size=11), rng.normal(size=11), 0.7
    model.act(s)
    psi = model._step_buffers.psi[0].copy()
    sample = model._step_buffers.action[0].copy()  # the unclipped draw, in the normalised action range
    model.observe(r, s2, False, False)
    gamma, lam = model.gamma, model.trace_lambda
    # the observation statistics take s (Welford), then both observations are standardised with them
    count = before["count"] + 1
    mean = before["mean"] + (s - before["mean"]) / count
    m2 = before["m2"] + (s - before["mean"]) * (s - mean)
    std = np.sqrt(m2 / count + 1e-8)
    x, x2 = (s - mean) / std, (s2 - mean) / std
    # the reward over the running std of u = gamma u + r
    u = gamma * before["u"][0] + r
    n_u, mean_u, m2_u = before["scale"]
    n_u += 1
    delta_u = u - mean_u
    mean_u += delta_u / n_u
    m2_u += delta_u * (u - mean_u)
    r_scaled = r / np.sqrt(m2_u / n_u + 1e-8)
    # the entropy bonus: -c log pi(a|s), the policy fed s standardised with the statistics before this step
    x_act = (s - before["mean"]) / np.sqrt(before["m2"] / before["count"] + 1e-8)
    out, _ = ref.mlp_forward(policy.layout.sizes, "tanh", before["theta"], x_act, layer_norm)
    mu, std_pi, _ = ref.gaussian_head(out, policy.sigma0)
    logp = float(ref.gaussian_log_prob(th.as_tensor(sample), mu, std_pi))
    np.testing.assert_allclose(model._step_buffers.neg_logp[0], -logp, rtol=1e-12)
    r_learner = r_scaled - model.ent_coef * logp
    np.testing.assert_allclose(model.reward_scale_stats, [n_u, mean_u, m2_u], rtol=1e-13)
    # the critic network's TD(lambda) step along its gradient
    sizes = policy.critic_layout.sizes
    v_t = th.tensor(before["v"], dtype=th.float64, requires_grad=True)
    value = ref.mlp_forward(sizes, "tanh", v_t, x, layer_norm)[0][0]
    (g,) = th.autograd.grad(value, v_t)
    value_next = float(ref.mlp_forward(sizes, "tanh", before["v"], x2, layer_norm)[0][0])
    delta = r_learner + gamma * value_next - float(value)
    z = gamma * lam * before["z"] + g.numpy()
    alpha_v = model.critic_learning_rate
    scale = {
        "td": alpha_v,
        "implicit": alpha_v / max(1.0 + alpha_v * float(g.numpy() @ z), 1.0),
        "normalized": alpha_v / (1.0 + alpha_v * float(z @ z)),
        "obgd": alpha_v / max(1.0, alpha_v * model.critic_kappa * max(abs(delta), 1.0) * np.abs(z).sum()),
    }[critic]
    np.testing.assert_allclose(model.critic_trace[0], z, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(policy.value_weights.numpy(), before["v"] + scale * delta * z, rtol=1e-9, atol=1e-12)
    # eq. (9) and the policy step
    e = gamma * lam * before["e"] + psi
    eta = 1.0 / (1.0 + model.beta * float(e @ e))
    w = before["w"] + model.npg_learning_rate * eta * (delta - float(before["w"] @ psi)) * e
    np.testing.assert_allclose(model.npg_estimate, w, rtol=1e-9, atol=1e-13)
    np.testing.assert_allclose(policy.theta.numpy(), before["theta"] + model.learning_rate * w, rtol=1e-12, atol=1e-15)


def test_bounded_critic_network_steps_stay_finite_where_td_diverges() -> None:
    """On rewards of scale 1e3 (no reward scaling), a critic network with TD(lambda) at alpha_v = 1 diverges
    within a few hundred steps; the normalised and ObGD steps at the same alpha_v stay finite."""
    kwargs = {"critic_learning_rate": 1.0, "scale_rewards": False, "learning_rate": 0.0}
    model = I2NAC("MlpPolicy", BoxEnv(scale=1e3), **{**_deep_kwargs(), **kwargs, "critic": "td"})
    with pytest.raises(DivergenceError, match="v"):
        model.learn(2_000)
    for critic in ("normalized", "obgd"):
        model = I2NAC("MlpPolicy", BoxEnv(scale=1e3), **{**_deep_kwargs(), **kwargs, "critic": critic})
        model.learn(2_000)
        assert np.isfinite(model.policy.value_weights.numpy()).all()
        assert np.linalg.norm(model.policy.value_weights.numpy()) < 1e4


def _deep_kwargs() -> dict:
    return {"seed": 0, "gamma": 0.99, "warmup_episodes": 0, "policy_kwargs": DEEP, "n_steps": 100}


def _state(model: I2NAC) -> dict:
    return {
        "theta": model.policy.theta.numpy().copy(),
        "v": model.policy.value_weights.numpy().copy(),
        "w": model.npg_estimate.copy(),
        "e": model.actor_trace.copy(),
        "z": model.critic_trace.copy(),
        "u": model.return_trace.copy(),
        "scale": model.reward_scale_stats.copy(),
        "normaliser": {k: t.numpy().copy() for k, t in model.policy.value_basis.state_dict().items()},
        "fisher": model.fisher_estimate.copy(),
    }


def test_deep_model_saves_loads_and_continues_bit_for_bit(tmp_path) -> None:
    """Every deep option at once; the kl step too. A saved model continues exactly as the one in memory."""
    options = {
        "policy_step": "kl",
        "learning_rate": 1e-2,
        "policy_kwargs": {**DEEP, "init_sparsity": 0.5, "layer_norm": True, "activation_fn": nn.LeakyReLU},
    }
    model = deep_model(**options)
    model.learn(300)
    model.save(tmp_path / "deep.zip")
    loaded = I2NAC.load(tmp_path / "deep.zip", env=model.get_env())
    assert loaded.policy.critic_layout.sizes == model.policy.critic_layout.sizes
    assert loaded.policy.layout.layer_norm and loaded.policy.critic_layout.layer_norm
    assert loaded.policy.activation_fn == "leaky_relu"
    assert loaded.policy.normalize_input and loaded.scale_rewards and loaded.critic == "obgd"
    for key, value in _state(model).items():
        if key == "normaliser":
            for name, tensor in value.items():
                np.testing.assert_array_equal(_state(loaded)[key][name], tensor, err_msg=name)
        else:
            np.testing.assert_array_equal(_state(loaded)[key], value, err_msg=key)
    # continue both from the same env state: identical
    loaded.set_env(model.get_env())
    loaded._last_obs, loaded._last_episode_starts = model._last_obs.copy(), model._last_episode_starts.copy()
    snapshot = model.get_env().envs[0].unwrapped
    saved_env = (snapshot.s.copy(), snapshot.t, snapshot.np_random.bit_generator.state)
    model.learn(200, reset_num_timesteps=False)
    after_model = _state(model)
    snapshot.s, snapshot.t = saved_env[0].copy(), saved_env[1]
    snapshot.np_random.bit_generator.state = saved_env[2]
    loaded.learn(200, reset_num_timesteps=False)
    for key, value in after_model.items():
        if key != "normaliser":
            np.testing.assert_array_equal(_state(loaded)[key], value, err_msg=key)


def test_sparse_initialisation_zeroes_that_fraction_and_keeps_the_rest() -> None:
    env = BoxEnv()
    th.manual_seed(0)
    dense = I2NACPolicy(env.observation_space, env.action_space, net_arch=[128, 128])
    th.manual_seed(0)
    sparse = I2NACPolicy(env.observation_space, env.action_space, net_arch=[128, 128], init_sparsity=0.9)
    a, b = dense.theta.numpy(), sparse.theta.numpy()
    kept = b != 0
    np.testing.assert_array_equal(b[kept], a[kept])  # the same draws where a weight is kept
    n_weights = 11 * 128 + 128 * 128 + 128 * 6
    assert 0.88 < 1 - kept.sum() / n_weights < 0.92


def test_sb3_idioms_and_bad_values() -> None:
    env = BoxEnv()
    policy = I2NACPolicy(
        env.observation_space, env.action_space, net_arch={"pi": [32], "vf": [16]}, activation_fn=nn.Tanh
    )
    assert policy.net_arch == [32] and policy.critic_net_arch == [16] and policy.activation_fn == "tanh"
    assert policy._get_constructor_parameters()["net_arch"] == {"pi": [32], "vf": [16]}
    bad = [
        ({"net_arch": {"pi": [32], "qf": [8]}}, "keys 'pi' and 'vf'"),
        ({"net_arch": {"pi": ["a"]}}, "pi must be a list of layer sizes"),
        ({"net_arch": [0]}, "int >= 1"),
        ({"activation_fn": nn.GELU}, "GELU has no compiled kernel"),
        ({"critic_features": "pixels"}, "critic_features must be one of"),
        ({"init_sparsity": 1.0}, r"init_sparsity must be a number in \[0, 1\)"),
        ({"normalize_input": "yes"}, "normalize_input must be True or False"),
        ({"layer_norm": 1}, "layer_norm must be True or False"),
    ]
    for kwargs, message in bad:
        with pytest.raises(ValueError, match=message):
            I2NACPolicy(env.observation_space, env.action_space, **kwargs)
    for kwargs, message in [
        ({"scale_rewards": 1}, "scale_rewards must be True or False"),
        ({"critic_kappa": 0.0}, "critic_kappa must be > 0"),
        ({"fisher_damping": -1.0}, "fisher_damping must be a finite number >= 0"),
        ({"critic": "adam"}, "critic must be one of"),
        ({"ent_coef": -0.01}, "ent_coef must be a finite number >= 0"),
        ({"ent_coef": float("nan")}, "ent_coef must be a finite number >= 0"),
    ]:
        with pytest.raises(ValueError, match=message):
            I2NAC("MlpPolicy", env, **kwargs)


def test_high_dimensional_observation_constructs() -> None:
    """Ant-v5's observation size (105): the Fourier basis is generated by coupling (auto: coupling 1, 736
    features at order 7), so the constructor returns at once and the model steps."""
    model = I2NAC("MlpPolicy", BoxEnv(dim=105, act=8), policy_kwargs={"net_arch": [64, 64]}, n_steps=10)
    assert model.policy.value_basis.num_features == 1 + 105 * 7
    model.learn(20)
    assert model.num_timesteps == 20


def test_entropy_bonus_of_a_softmax_policy_and_off_by_default() -> None:
    """-log pi(a|s) of a Discrete policy is log-sum-exp of the logits minus the drawn action's logit; with the
    default ent_coef = 0 the learner's reward is the env's."""
    import gymnasium as gym

    model = I2NAC("MlpPolicy", gym.make("CartPole-v1"), seed=0, ent_coef=0.1, warmup_episodes=0)
    assert I2NAC("MlpPolicy", gym.make("CartPole-v1")).ent_coef == 0.0
    obs = np.array([0.01, -0.2, 0.03, 0.1])
    action = model.act(obs)
    policy = model.policy
    out, _ = ref.mlp_forward(policy.layout.sizes, policy.activation_fn, policy.theta.detach().numpy(),
                             ref.network_input(obs, ()))  # fmt: skip
    logp = th.log_softmax(out, dim=-1)[int(action)]
    np.testing.assert_allclose(model._step_buffers.neg_logp[0], -float(logp), rtol=1e-12)
    model.observe(1.0, obs, False, False)
    np.testing.assert_allclose(model._step_buffers.rewards[0], 1.0 - 0.1 * float(logp), rtol=1e-12)


def test_policy_std_is_logged_per_action_dimension():
    """train/policy_std is the mean over steps AND action dimensions: with zero output weights (init_scale 0)
    and no policy step every dimension's std is sigmoid(0) + sigma0 = 0.51, so the log says 0.51, not 3 x 0.51."""
    from stable_baselines3.common.logger import configure

    model = I2NAC("MlpPolicy", BoxEnv(act=3), seed=0, n_steps=50, learning_rate=0.0,
                  policy_kwargs={"init_scale": 0.0, "sigma0": 0.01})  # fmt: skip
    model.set_logger(configure(None, []))
    seen = {}
    record = model.logger.record

    def keep(key, value, exclude=None):
        seen[key] = value
        record(key, value, exclude)

    model.logger.record = keep
    model.learn(50)
    assert seen["train/policy_std"] == pytest.approx(0.51, abs=1e-12)
