"""Learning in the user's own loop: act / observe perform exactly the step learn() performs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from sb3_i2nac import I2NAC, DivergenceError

PAPER_ENV = "PendulumSwingUp-v0"


def _state(model):
    return {
        "theta": model.policy.theta.numpy().copy(),
        "v": model.policy.value_weights.numpy().copy(),
        "w": model.npg_estimate.copy(),
        "e": model.actor_trace.copy(),
        "z": model.critic_trace.copy(),
        "counters": (model.num_timesteps, model.episodes_completed, model.noise_counter),
    }


def _assert_equal(a, b):
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def _own_loop(model, env, steps, obs=None, first_reset=True):
    """The loop a user writes around a system that is not a VecEnv (rewards rounded to float32 as SB3's
    DummyVecEnv stores them, so that the comparison with learn() is exact)."""
    if first_reset:
        obs, _ = env.reset(seed=0)
    for _ in range(steps):
        action = model.act(obs)
        next_obs, reward, terminated, truncated, _ = env.step(action)
        model.observe(float(np.float32(reward)), next_obs, terminated, truncated)
        obs = env.reset()[0] if terminated or truncated else next_obs
    return obs


@pytest.mark.parametrize("env_id", [PAPER_ENV, "CartPole-v1"])
def test_act_observe_loop_equals_learn(env_id):
    kwargs = dict(seed=0, warmup_episodes=1, n_steps=100)
    reference = I2NAC("MlpPolicy", gym.make(env_id), **kwargs)
    reference.learn(2500)  # 2.5 episodes of the pendulum; many CartPole episodes (terminations)
    model = I2NAC("MlpPolicy", gym.make(env_id), **kwargs)
    _own_loop(model, gym.make(env_id), 2500)
    _assert_equal(_state(model), _state(reference))
    assert model.episodes_completed >= 2 and model.warmup_done


def test_save_mid_episode_load_and_continue_equals_uninterrupted(tmp_path):
    env_a, env_b = gym.make(PAPER_ENV), gym.make(PAPER_ENV)
    straight = I2NAC("MlpPolicy", gym.make(PAPER_ENV), seed=1, warmup_episodes=0)
    _own_loop(straight, env_a, 1500)
    model = I2NAC("MlpPolicy", gym.make(PAPER_ENV), seed=1, warmup_episodes=0)
    obs = _own_loop(model, env_b, 1300)  # mid-episode: traces are not zero
    assert np.abs(model.actor_trace).sum() > 0
    model.save(tmp_path / "mid.zip")
    loaded = I2NAC.load(tmp_path / "mid.zip", env=gym.make(PAPER_ENV))
    _own_loop(loaded, env_b, 200, obs=obs, first_reset=False)
    _assert_equal(_state(loaded), _state(straight))


def test_observe_needs_act_and_errors_are_loud():
    model = I2NAC("MlpPolicy", gym.make(PAPER_ENV), seed=0)
    with pytest.raises(RuntimeError, match="needs an act"):
        model.observe(0.0, np.zeros(2), False, False)
    with pytest.raises(ValueError, match="non-finite observation"):
        model.act(np.array([np.nan, 0.0]))
    model.act(np.zeros(2))
    before = _state(model)
    with pytest.raises(ValueError, match="non-finite reward"):
        model.observe(float("inf"), np.zeros(2), False, False)
    _assert_equal({k: v for k, v in _state(model).items() if k != "counters"},
                  {k: v for k, v in before.items() if k != "counters"})  # fmt: skip
    diverging = I2NAC("MlpPolicy", gym.make(PAPER_ENV), seed=0, divergence_threshold=1e-12, warmup_episodes=0)
    diverging.act(np.zeros(2))
    with pytest.raises(DivergenceError):
        diverging.observe(1.0, np.array([0.1, 0.0]), False, False)
