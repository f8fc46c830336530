"""The SB3 algorithms I2NAC and INAC: run, SB3 contract, divergence, bad input (after sb3-contrib's test_run)."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

from sb3_i2nac import DEFAULTS, I2NAC, INAC, DivergenceError
from sb3_i2nac import updates as U

MODELS = [I2NAC, INAC]
PAPER_ENV = "PendulumSwingUp-v0"


@pytest.mark.parametrize("model_class", MODELS)
@pytest.mark.parametrize("env_id", [PAPER_ENV, "Pendulum-v1", "CartPole-v1", "Acrobot-v1", "MountainCarContinuous-v0"])
def test_run(model_class, env_id):
    model = model_class("MlpPolicy", env_id, seed=0, warmup_episodes=0, n_steps=200)
    theta0 = model.policy.theta.detach().clone()
    model.learn(1000)
    assert model.num_timesteps == 1000
    theta = model.policy.theta.detach()
    assert th.isfinite(theta).all() and not th.equal(theta, theta0)
    assert np.isfinite(model.npg_estimate).all() and np.abs(model.npg_estimate).sum() > 0
    assert th.isfinite(model.policy.value_weights).all() and model.policy.value_weights.abs().sum() > 0


def test_defaults_and_paper_network():
    model = I2NAC("MlpPolicy", PAPER_ENV)
    assert model.learning_rate == DEFAULTS["learning_rate"]
    assert (model.npg_learning_rate, model.critic_learning_rate, model.beta) == (
        DEFAULTS["npg_learning_rate"],
        DEFAULTS["critic_learning_rate"],
        DEFAULTS["beta"],
    )
    assert (model.gamma, model.trace_lambda, model.warmup_episodes) == (0.98, 0.9, 100)
    assert model.beta >= model.npg_learning_rate  # Theorem 1's condition
    assert model.policy.layout.sizes == (3, 10, 2)
    assert model.policy.value_basis.num_features == 64
    assert INAC("MlpPolicy", PAPER_ENV).beta == 0.0


CRITIC_UPDATES = {
    "td": lambda v, z, phi, delta, alpha_v: U.td_lambda_update(v, z, delta, alpha_v),
    "implicit": U.implicit_td_lambda_update,
    "normalized": lambda v, z, phi, delta, alpha_v: U.normalized_td_lambda_update(v, z, delta, alpha_v),
    "obgd": lambda v, z, phi, delta, alpha_v: U.obgd_td_lambda_update(v, z, delta, alpha_v),
}


def _td_errors(step: dict, v_prev: np.ndarray, gamma: float) -> np.ndarray:
    """The step's TD errors (at the critic weights before the step) from the rollout loop's locals."""
    return U.td_error(step["rewards"], U.dot(step["phi_next"], v_prev), U.dot(step["phi"], v_prev), gamma,
                      step["nonterminal"])  # fmt: skip


LOCALS = ("e", "z", "phi", "phi_next", "psi", "rewards", "nonterminal", "theta", "v")


@pytest.mark.parametrize("critic", U.CRITICS)
def test_n_envs_updates_are_averaged(critic):
    """With n_envs = 2 each env keeps its own traces; the step's update is the mean of the envs' updates."""
    env = make_vec_env(PAPER_ENV, n_envs=2, seed=3)
    model = I2NAC("MlpPolicy", env, seed=0, warmup_episodes=0, n_steps=5, critic=critic)
    seen = {}

    class Grab(BaseCallback):
        def _on_step(self) -> bool:
            if "first" not in seen:
                seen["first"] = {k: np.copy(self.locals[k]) for k in LOCALS}
                seen["w0"] = np.zeros_like(seen["first"]["e"][0])
            return True

    v0 = model.policy.value_weights.detach().numpy().copy()
    theta0 = model.policy.theta.detach().numpy().copy()
    model.learn(2, callback=Grab())
    first = seen["first"]
    first["delta"] = _td_errors(first, v0, model.gamma)
    assert first["e"].shape == (2, model.policy.num_params)
    # first step of an episode: traces equal the features
    np.testing.assert_allclose(first["e"], first["psi"])
    per_env_w = [
        U.npg_update(seen["w0"], first["e"][i], first["psi"][i], first["delta"][i], model.npg_learning_rate, model.beta)
        for i in range(2)
    ]
    w1 = np.mean(per_env_w, axis=0)
    update = CRITIC_UPDATES[critic]
    alpha_v = model.critic_learning_rate
    per_env_v = [update(v0, first["z"][i], first["phi"][i], first["delta"][i], alpha_v) for i in range(2)]
    np.testing.assert_allclose(first["v"], np.mean(per_env_v, axis=0), rtol=1e-12)
    np.testing.assert_allclose(first["theta"], theta0 + model.learning_rate * w1, rtol=1e-12)


@pytest.mark.parametrize("critic", U.CRITICS)
def test_critic_step_equals_updates_py(critic):
    """Every step's critic update is the updates.py function of ``critic``, from the step's z, phi and delta."""
    alpha_v = 0.05  # large enough that the three critics' steps differ clearly
    model = I2NAC("MlpPolicy", PAPER_ENV, seed=0, warmup_episodes=0, n_steps=60, critic=critic)
    model.critic_learning_rate = alpha_v
    steps = []

    class Grab(BaseCallback):
        def _on_step(self) -> bool:
            steps.append({k: np.copy(self.locals[k]) for k in LOCALS})
            return True

    v_prev = model.policy.value_weights.detach().numpy().copy()
    model.learn(60, callback=Grab())
    explicit_differs = 0
    for step in steps:
        z, phi, delta = step["z"][0], step["phi"][0], _td_errors(step, v_prev, model.gamma)[0]
        np.testing.assert_array_equal(step["v"], CRITIC_UPDATES[critic](v_prev, z, phi, delta, alpha_v))
        td = U.td_lambda_update(v_prev, z, delta, alpha_v)
        explicit_differs += not np.allclose(step["v"], td, rtol=1e-3, atol=0)
        v_prev = step["v"]
    assert explicit_differs == (0 if critic == "td" else len(steps))


@pytest.mark.parametrize("critic", U.CRITICS)
def test_each_critic_trains_on_the_paper_pendulum(critic):
    scales = []

    class Scale(BaseCallback):
        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            scales.append(self.model.logger.name_to_value["train/critic_step_scale"])

    model = I2NAC("MlpPolicy", PAPER_ENV, seed=0, warmup_episodes=0, n_steps=100, critic=critic)
    v0 = model.policy.value_weights.detach().clone()
    model.learn(300, callback=Scale())
    assert model.critic == critic and model.num_timesteps == 300
    v = model.policy.value_weights.detach()
    assert th.isfinite(v).all() and not th.equal(v, v0)
    assert th.isfinite(model.policy.theta).all() and np.isfinite(model.npg_estimate).all()
    alpha_v = model.critic_learning_rate
    assert len(scales) == 3
    if critic == "td":
        assert scales == [pytest.approx(alpha_v, rel=1e-12)] * 3
    elif critic == "obgd":  # ObGD's bound binds only where alpha_v kappa max(|delta|, 1) ||z||_1 > 1
        assert all(0 < s <= alpha_v * (1 + 1e-12) for s in scales)  # (a mean of per-step scales)
    else:
        assert all(0 < s < alpha_v for s in scales)  # the implicit/normalised step is smaller


def test_inac_passes_critic_through():
    assert INAC("MlpPolicy", PAPER_ENV, critic="normalized").critic == "normalized"
    assert I2NAC("MlpPolicy", PAPER_ENV).critic == DEFAULTS["critic"] == "td"


def test_bad_critic_names_the_allowed_values():
    for bad in ("lstd", "TD", None, 1):
        with pytest.raises(ValueError, match=r"critic must be one of 'td', 'implicit', 'normalized'"):
            I2NAC("MlpPolicy", PAPER_ENV, critic=bad)


def test_callback_every_step_and_locals():
    class Count(BaseCallback):
        def __init__(self):
            super().__init__()
            self.calls = 0
            self.timesteps = []

        def _on_step(self) -> bool:
            self.calls += 1
            self.timesteps.append(self.num_timesteps)
            assert "delta" in self.locals and "psi" in self.locals
            return True

    cb = Count()
    model = I2NAC("MlpPolicy", PAPER_ENV, seed=0, n_steps=64)
    model.learn(300, callback=cb)
    assert cb.calls == model.num_timesteps == 320  # learn runs whole log chunks of n_steps
    assert cb.timesteps == list(range(1, 321))


def test_callback_can_stop_training():
    class StopAt(BaseCallback):
        def _on_step(self) -> bool:
            return self.num_timesteps < 50

    model = I2NAC("MlpPolicy", PAPER_ENV, seed=0, n_steps=1000)
    model.learn(5000, callback=StopAt())
    assert model.num_timesteps == 50


def test_warmup_blocks_policy_updates():
    model = I2NAC("MlpPolicy", PAPER_ENV, seed=0, warmup_episodes=2, n_steps=1000)
    theta0 = model.policy.theta.detach().clone()
    model.learn(2000)
    assert model.episodes_completed == 2
    assert th.equal(model.policy.theta.detach(), theta0)
    assert np.abs(model.npg_estimate).sum() > 0  # w learns during warm-up
    model.learn(1000, reset_num_timesteps=False)
    assert not th.equal(model.policy.theta.detach(), theta0)


class _RecordDone(BaseCallback):
    def __init__(self):
        super().__init__()
        self.records = []

    def _on_step(self) -> bool:
        dones = self.locals["dones"]
        if dones.any():
            i = int(np.flatnonzero(dones)[0])
            info = self.locals["infos"][i]
            self.records.append(
                (
                    np.copy(self.locals["next_obs"][i]),
                    np.asarray(info["terminal_observation"], dtype=np.float64),
                    float(self.locals["nonterminal"][i]),
                    bool(info.get("TimeLimit.truncated", False)),
                )
            )
        return True


def test_time_limit_truncation_bootstraps_from_terminal_observation():
    cb = _RecordDone()
    I2NAC("MlpPolicy", PAPER_ENV, seed=0, n_steps=500).learn(2000, callback=cb)
    assert len(cb.records) == 2
    for next_obs, terminal_obs, nonterminal, truncated in cb.records:
        assert truncated and nonterminal == 1.0
        np.testing.assert_allclose(next_obs, terminal_obs)


def test_termination_does_not_bootstrap():
    cb = _RecordDone()
    I2NAC("MlpPolicy", "CartPole-v1", seed=0, n_steps=100).learn(300, callback=cb)
    terminated = [r for r in cb.records if not r[3]]
    assert terminated, "CartPole with a random policy terminates within 300 steps"
    for next_obs, terminal_obs, nonterminal, _ in terminated:
        assert nonterminal == 0.0
        np.testing.assert_allclose(next_obs, terminal_obs)


def test_learn_continues_with_reset_num_timesteps_false():
    model = I2NAC("MlpPolicy", PAPER_ENV, seed=0, n_steps=500)
    model.learn(1000)
    model.learn(1000, reset_num_timesteps=False)
    assert model.num_timesteps == 2000
    assert model.episodes_completed == 2


def test_progress_bar_runs():
    model = I2NAC("MlpPolicy", PAPER_ENV, seed=0, n_steps=100)
    model.learn(200, progress_bar=True)
    assert model.num_timesteps == 200


def test_tensorboard_keys(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    model = I2NAC("MlpPolicy", PAPER_ENV, seed=0, n_steps=1000, warmup_episodes=2, tensorboard_log=str(tmp_path))
    model.learn(3000)
    run_dirs = list(tmp_path.glob("I2NAC_*"))
    assert len(run_dirs) == 1
    acc = EventAccumulator(str(run_dirs[0]))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    expected = {
        "rollout/ep_rew_mean",
        "rollout/ep_len_mean",
        "time/fps",
        "train/td_error_mean",
        "train/td_error_rms",
        "train/npg_norm",
        "train/actor_trace_norm",
        "train/policy_param_norm",
        "train/value_param_norm",
        "train/eta_mean",
        "train/critic_step_scale",
        "train/policy_std",
        "train/theorem1_norm",
        "train/warmup_done",
    }
    assert expected <= tags
    warm = [ev.value for ev in acc.Scalars("train/warmup_done")]
    assert warm == [0.0, 1.0, 1.0]  # logged after each 1000-step episode; 2 episodes of warm-up
    npg = acc.Scalars("train/npg_norm")[-1].value
    assert npg == pytest.approx(float(np.linalg.norm(model.npg_estimate)), rel=1e-6)
    scales = [ev.value for ev in acc.Scalars("train/critic_step_scale")]
    assert scales == [pytest.approx(model.critic_learning_rate, rel=1e-6)] * 3  # TD(lambda): alpha_v itself
    # the critic's name, once, as TensorBoard text
    assert "config/critic/text_summary" in acc.Tags()["tensors"]
    (event,) = acc.Tensors("config/critic/text_summary")
    assert event.tensor_proto.string_val == [b"td"]


# --- divergence: Remark 1 made visible -------------------------------------------------------------------


def _remark1_kwargs():
    # large alpha; no policy updates (theta fixed), so only the NPG iteration can blow up
    return dict(npg_learning_rate=0.5, critic_learning_rate=1e-3, warmup_episodes=10**6, seed=0, n_steps=1000)


def test_inac_diverges_where_i2nac_stays_bounded(tmp_path):
    inac = INAC("MlpPolicy", PAPER_ENV, **_remark1_kwargs())
    with pytest.raises(DivergenceError) as info:
        inac.learn(5000)
    err = info.value
    assert isinstance(err, ValueError)
    assert err.quantity == "w" and err.step <= 5000 and err.episode == err.step // 1000
    assert "w" in str(err) and f"step {err.step}" in str(err)
    # the model keeps its last finite parameters, and can still be saved, loaded and used
    assert np.isfinite(inac.npg_estimate).all()
    assert np.linalg.norm(inac.npg_estimate) <= inac.divergence_threshold
    inac.save(tmp_path / "diverged")
    loaded = INAC.load(tmp_path / "diverged")
    np.testing.assert_array_equal(loaded.npg_estimate, inac.npg_estimate)
    assert np.isfinite(loaded.predict(np.zeros(2, dtype=np.float32), deterministic=True)[0]).all()

    i2nac = I2NAC("MlpPolicy", PAPER_ENV, beta=0.5, **_remark1_kwargs())
    i2nac.learn(5000)
    assert i2nac.num_timesteps == 5000
    assert np.isfinite(i2nac.npg_estimate).all()
    assert np.linalg.norm(i2nac.npg_estimate) < 1e3


def test_divergence_of_theta_is_named():
    model = I2NAC("MlpPolicy", PAPER_ENV, learning_rate=1.0, warmup_episodes=0, divergence_threshold=50.0, seed=0)
    with pytest.raises(DivergenceError) as info:
        model.learn(20000)
    assert info.value.quantity == "theta"
    assert float(th.linalg.norm(model.policy.theta)) <= 50.0


# --- bad input -------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(learning_rate=-1e-3), "learning_rate"),
        (dict(learning_rate=lambda _: -1.0), "learning_rate"),
        (dict(npg_learning_rate=-0.1), "npg_learning_rate"),
        (dict(critic_learning_rate=-0.1), "critic_learning_rate"),
        (dict(critic_learning_rate=float("nan")), "critic_learning_rate"),
        (dict(beta=-1.0), "beta"),
        (dict(trace_lambda=1.5), "trace_lambda"),
        (dict(trace_lambda=-0.1), "trace_lambda"),
        (dict(gamma=1.01), "gamma"),
        (dict(gamma=-0.5), "gamma"),
        (dict(fourier_order=-1), "fourier_order"),
        (dict(fourier_order=2.5), "fourier_order"),
        (dict(warmup_episodes=-1), "warmup_episodes"),
        (dict(n_steps=0), "n_steps"),
        (dict(divergence_threshold=0.0), "divergence_threshold"),
        (dict(npg_learning_rate="fast"), "npg_learning_rate"),
        (dict(critic="lstd"), "critic"),
        (dict(policy_step="adam"), "policy_step must be one of 'natural', 'kl', 'obgd'"),
        (dict(fisher_rate=0.0), r"fisher_rate must be in \(0, 1\]"),
        (dict(fisher_rate=1.5), "fisher_rate"),
        (dict(policy_kwargs=dict(sigma0=0.0)), "sigma0"),
        (dict(policy_kwargs=dict(fourier_order=3)), "fourier_order"),
    ],
)
def test_bad_hyperparameters_raise(kwargs, name):
    with pytest.raises(ValueError, match=name):
        I2NAC("MlpPolicy", PAPER_ENV, **kwargs)


def test_step_sizes_from_yaml_strings():
    model = I2NAC("MlpPolicy", PAPER_ENV, npg_learning_rate="1e-3", critic_learning_rate="5e-4", beta="1e-3")
    assert (model.npg_learning_rate, model.critic_learning_rate, model.beta) == (1e-3, 5e-4, 1e-3)


def test_inac_rejects_beta():
    with pytest.raises(ValueError, match="beta"):
        INAC("MlpPolicy", PAPER_ENV, beta=0.1)


def test_beta_below_alpha_warns():
    with pytest.warns(UserWarning, match="beta"):
        I2NAC("MlpPolicy", PAPER_ENV, npg_learning_rate=0.1, beta=0.01)


class _SpaceEnv(gym.Env):
    def __init__(self, observation_space, action_space, nan_at: int | None = None, nan_reward_at: int | None = None):
        self.observation_space = observation_space
        self.action_space = action_space
        self.nan_at = nan_at
        self.nan_reward_at = nan_reward_at
        self.t = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.observation_space.sample(), {}

    def step(self, action):
        self.t += 1
        obs = self.observation_space.sample()
        if self.nan_at is not None and self.t >= self.nan_at:
            obs = np.full_like(obs, np.nan)
        reward = float("nan") if self.nan_reward_at is not None and self.t >= self.nan_reward_at else 0.0
        return obs, reward, False, self.t >= 100, {}


BOX = spaces.Box(-1.0, 1.0, (2,), np.float32)


@pytest.mark.parametrize(
    "obs_space, act_space",
    [
        (spaces.Dict({"a": BOX}), spaces.Box(-1.0, 1.0, (1,), np.float32)),
        (BOX, spaces.MultiDiscrete([2, 3])),
        (BOX, spaces.MultiBinary(3)),
        (spaces.Box(-1.0, 1.0, (2, 2), np.float32), spaces.Discrete(2)),
        (spaces.Discrete(5), spaces.Discrete(2)),
    ],
)
def test_unsupported_spaces_raise(obs_space, act_space):
    with pytest.raises(ValueError, match="support"):
        I2NAC("MlpPolicy", _SpaceEnv(obs_space, act_space))


def test_nan_observation_raises_and_keeps_parameters_finite():
    model = I2NAC("MlpPolicy", _SpaceEnv(BOX, spaces.Discrete(2), nan_at=30), seed=0, warmup_episodes=0)
    with pytest.raises(ValueError, match="non-finite observation"):
        model.learn(100)
    assert model.num_timesteps == 30
    assert th.isfinite(model.policy.theta).all() and th.isfinite(model.policy.value_weights).all()
    assert np.isfinite(model.npg_estimate).all()


def test_nan_reward_raises_and_keeps_parameters_finite():
    model = I2NAC("MlpPolicy", _SpaceEnv(BOX, spaces.Discrete(2), nan_reward_at=12), seed=0, warmup_episodes=0)
    with pytest.raises(ValueError, match="non-finite reward"):
        model.learn(100)
    assert model.num_timesteps == 12
    assert th.isfinite(model.policy.value_weights).all() and np.isfinite(model.npg_estimate).all()


def test_non_cpu_device_falls_back_with_warning(monkeypatch):
    monkeypatch.setattr(th.cuda, "is_available", lambda: True)  # so SB3 resolves "cuda" without a GPU
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = I2NAC("MlpPolicy", PAPER_ENV, device="cuda")
    assert model.device == th.device("cpu")
    assert any("CPU" in str(w.message) for w in caught)


def test_noise_keys_above_int64_work_after_a_small_key():
    """The engine's learner keys are uint64 (half of them >= 2**63): an exported learner's model must act in a
    process where a model with a key below 2**63 acted first, and draw the kernels' noise for its key."""
    from sb3_i2nac import kernels as K

    small = I2NAC("MlpPolicy", "PendulumSwingUp-v0", seed=0, verbose=0)
    small.learn(50)
    assert small.noise_key < 2**63
    big = I2NAC("MlpPolicy", "PendulumSwingUp-v0", seed=0, n_steps=3, verbose=0)
    key = 2**64 - 12345
    big.noise_key = key
    big.learn(3)
    assert big.noise_counter == 3
    buf = big._buffers(1)
    noise = np.zeros(1)
    K.draw_action_noise(np.uint64(key), 2, True, noise)
    np.testing.assert_array_equal(buf.noise, noise)  # the last step's noise: counter 2 of the key's stream
