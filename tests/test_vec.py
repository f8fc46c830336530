"""Tests of :class:`envs.PendulumSwingUpVecEnv`: the same task as ``make_vec_env("PendulumSwingUp-v0")``,
number for number, through SB3's VecEnv interface."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

import sb3_i2nac  # noqa: F401  (registers PendulumSwingUp-v0)
from envs import ENV_ID, MAX_EPISODE_STEPS, PendulumParams, PendulumSwingUpVecEnv
from sb3_i2nac import I2NAC


def _step_both(a, b, actions):
    ra, rb = a.step(actions), b.step(actions)
    for name, x, y in zip(("obs", "rewards", "dones"), ra[:3], rb[:3], strict=True):
        assert x.dtype == y.dtype and x.shape == y.shape, name
        np.testing.assert_array_equal(x, y, err_msg=name)
    return ra[3], rb[3]


def test_same_trajectories_as_make_vec_env() -> None:
    """Observations, rewards, dones, truncation flags, terminal observations and episode records are those of
    the DummyVecEnv of Monitor-wrapped gym envs, bit for bit, over more than two episodes of 3 envs."""
    n = 3
    a, b = make_vec_env(ENV_ID, n_envs=n, seed=5), PendulumSwingUpVecEnv(n_envs=n, seed=5)
    np.testing.assert_array_equal(a.reset(), b.reset())
    rng = np.random.default_rng(0)
    episodes = 0
    for _ in range(2 * MAX_EPISODE_STEPS + 10):
        infos_a, infos_b = _step_both(a, b, rng.uniform(-1.5, 1.5, size=(n, 1)).astype(np.float32))
        for ia, ib in zip(infos_a, infos_b, strict=True):
            assert ia["TimeLimit.truncated"] == ib["TimeLimit.truncated"]
            assert ("episode" in ia) == ("episode" in ib) and ("terminal_observation" in ib) == ("episode" in ib)
            if "episode" in ia:
                episodes += 1
                assert (ia["episode"]["r"], ia["episode"]["l"]) == (ib["episode"]["r"], ib["episode"]["l"])
                assert ib["episode"]["t"] >= 0.0
                np.testing.assert_array_equal(ia["terminal_observation"], ib["terminal_observation"])
    assert episodes == 2 * n


def test_i2nac_learns_the_same_on_it() -> None:
    """The SB3 driver on this VecEnv learns exactly what it learns on make_vec_env's (same seed)."""
    kwargs = dict(seed=3, warmup_episodes=1, learning_rate=1e-3, critic="implicit", n_steps=100)
    models = [I2NAC("MlpPolicy", env, **kwargs)
              for env in (make_vec_env(ENV_ID, n_envs=2, seed=3), PendulumSwingUpVecEnv(n_envs=2, seed=3))]  # fmt: skip
    theta0 = models[1].policy.theta.detach().numpy().copy()
    a, b = (model.learn(2 * 3 * MAX_EPISODE_STEPS) for model in models)
    assert a.episodes_completed == b.episodes_completed == 6
    assert not np.array_equal(b.policy.theta.detach().numpy(), theta0)  # the policy stepped (after warm-up)
    for name in ("theta", "value_weights"):
        np.testing.assert_array_equal(*(getattr(m.policy, name).detach().numpy() for m in (a, b)), err_msg=name)
    np.testing.assert_array_equal(a.npg_estimate, b.npg_estimate)
    assert [e["r"] for e in a.ep_info_buffer] == [e["r"] for e in b.ep_info_buffer]


def test_seed_reset_and_options() -> None:
    env = PendulumSwingUpVecEnv(n_envs=2)
    env.seed(11)
    first = env.reset()
    assert env.seed(11) == [11, 12]
    np.testing.assert_array_equal(env.reset(), first)  # reseeded: the same initial states
    assert not np.array_equal(env.reset(), first)  # seeds are used once
    env.set_options({"state": (4.0, 20.0)})
    obs = env.reset()
    np.testing.assert_allclose(obs[0], [4.0 - 2 * np.pi, 15.0], rtol=1e-6)  # wrapped, clipped, as the gym env
    np.testing.assert_allclose(env.get_attr("state")[1], [4.0 - 2 * np.pi, 15.0])
    assert obs.dtype == np.float32 and obs.shape == (2, 2)
    assert np.all(np.abs(PendulumSwingUpVecEnv(n_envs=200, seed=0).reset()[:, 0]) <= np.pi)


def test_bad_arguments_are_named() -> None:
    for kwargs, name in (({"n_envs": 0}, "n_envs"), ({"max_episode_steps": 0}, "max_episode_steps"),
                         ({"n_envs": 1.5}, "n_envs"), ({"render_mode": "human"}, "render_mode"),
                         ({"params": {"dt": 0.1}}, "params")):  # fmt: skip
        with pytest.raises(ValueError, match=name):
            PendulumSwingUpVecEnv(**kwargs)
    env = PendulumSwingUpVecEnv(n_envs=2, seed=0)
    env.reset()
    state = env.get_attr("state")
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([[0.0], [np.nan]]))
    np.testing.assert_array_equal(env.get_attr("state"), state)  # nothing stepped
    with pytest.raises(ValueError, match="2 actions"):
        env.step(np.zeros(3))
    env.set_options({"state": (0.0, np.inf)})
    with pytest.raises(ValueError, match="options"):
        env.reset()
    with pytest.raises(AttributeError, match="nope"):
        env.get_attr("nope")
    with pytest.raises(AttributeError, match="gravity"):
        env.set_attr("gravity", 1.0)
    with pytest.raises(AttributeError, match="reset"):
        env.env_method("reset")


def test_params_time_limit_and_render() -> None:
    env = PendulumSwingUpVecEnv(n_envs=1, seed=0, max_episode_steps=5, params=PendulumParams(gravity=0.0),
                                render_mode="rgb_array")  # fmt: skip
    env.set_options({"state": (0.5, 0.0)})
    env.reset()
    for t in range(5):
        obs, _, dones, infos = env.step(np.zeros((1, 1)))
        assert bool(dones[0]) == (t == 4)
    assert infos[0]["episode"]["l"] == 5 and infos[0]["TimeLimit.truncated"]
    np.testing.assert_allclose(infos[0]["terminal_observation"], [0.5, 0.0])  # no gravity, no torque: at rest
    assert not np.allclose(obs[0], [0.5, 0.0])  # the row was reset
    image = env.render()
    assert image.shape == (200, 200, 3) and image.dtype == np.uint8
    assert env.get_attr("max_episode_steps") == [5] and env.env_is_wrapped(Monitor) == [True]
    assert PendulumSwingUpVecEnv().get_images() == [None]


def test_sb3_algorithms_and_evaluation_take_it() -> None:
    env = PendulumSwingUpVecEnv(n_envs=2, seed=0)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu").learn(128)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "not wrapped with a Monitor" warning
        mean, _ = evaluate_policy(model, PendulumSwingUpVecEnv(n_envs=1, seed=1), n_eval_episodes=1)
    assert -MAX_EPISODE_STEPS <= mean <= MAX_EPISODE_STEPS
    assert len(model.ep_info_buffer) == 0  # 128 steps: no episode ended yet


def test_evaluate_policy_scores_as_on_the_gym_env() -> None:
    """evaluate_policy on it gives the episode returns it gives on Monitor(gym.make(...)) seeded alike (the
    race evaluates on it), over two calls (the second continues each env's random stream)."""
    model = I2NAC("MlpPolicy", PendulumSwingUpVecEnv(n_envs=1, seed=0), seed=0, warmup_episodes=0,
                  learning_rate=1e-3).learn(MAX_EPISODE_STEPS)  # fmt: skip
    gym_env, vec_env = Monitor(gym.make(ENV_ID)), PendulumSwingUpVecEnv(n_envs=1, seed=7)
    gym_env.reset(seed=7)
    vec_env.reset()
    for _ in range(2):
        returns = [evaluate_policy(model, env, n_eval_episodes=2, deterministic=True, return_episode_rewards=True)[0]
                   for env in (gym_env, vec_env)]  # fmt: skip
        assert returns[0] == returns[1] and len(returns[0]) == 2
