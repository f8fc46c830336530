"""Inputs that must not slip through the SB3 algorithms: each gets a clear error naming the problem, and a
refused input changes nothing."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3 import PPO

from sb3_i2nac import I2NAC, INAC


class UnboundedActionEnv(gym.Env):
    observation_space = spaces.Box(-1.0, 1.0, (2,))
    action_space = spaces.Box(-np.inf, np.inf, (1,))

    def reset(self, seed=None, options=None):
        return np.zeros(2, dtype=np.float32), {}

    def step(self, action):
        return np.zeros(2, dtype=np.float32), 0.0, False, False, {}


def pendulum() -> gym.Env:
    return gym.make("Pendulum-v1")


def test_a_schedule_is_checked_at_every_value_it_gives():
    # finite and positive at progress 1 (the constructor's check), NaN once training has progressed
    def turns_nan(progress: float) -> float:
        return 1e-4 if progress > 0.5 else float("nan")

    model = I2NAC("MlpPolicy", pendulum(), learning_rate=turns_nan, n_steps=100, warmup_episodes=0, seed=0)
    with pytest.raises(ValueError, match=r"learning_rate schedule gave nan at progress_remaining 0\.5 \(step 100\)"):
        model.learn(200)
    negative = I2NAC("MlpPolicy", pendulum(), learning_rate=lambda p: p - 0.7, n_steps=100, seed=0)
    with pytest.raises(ValueError, match="must be a finite number >= 0"):
        negative.learn(1000)
    # rollouts at progress 1.0, 0.9, 0.8, 0.7 ran (0.7 - 0.7 = 0 is allowed); 0.6 is refused
    assert negative.num_timesteps == 400


def test_inac_load_refuses_an_i2nac_zip_and_i2nac_load_refuses_ppo(tmp_path):
    I2NAC("MlpPolicy", pendulum(), beta=1e-3, seed=0).save(tmp_path / "i2nac")
    with pytest.raises(ValueError, match=r"holds an I2NAC model \(beta = 0.001\), not INAC.*I2NAC.load"):
        INAC.load(tmp_path / "i2nac")
    INAC("MlpPolicy", pendulum(), seed=0).save(tmp_path / "inac")
    assert INAC.load(tmp_path / "inac").beta == 0.0
    PPO("MlpPolicy", pendulum(), n_steps=64, seed=0).save(tmp_path / "ppo")
    with pytest.raises(ValueError, match=r"could not be loaded as an I2NAC model .*PPO.load"):
        I2NAC.load(tmp_path / "ppo")


def test_predict_refuses_a_nan_observation():
    model = I2NAC("MlpPolicy", pendulum(), seed=0)
    assert np.isfinite(model.predict(np.zeros(3, dtype=np.float32))[0]).all()
    with pytest.raises(ValueError, match=r"predict\(\) got a non-finite observation \(rows \[1\]\)"):
        model.predict(np.array([[0.0, 1.0, 0.0], [np.nan, 0.0, 0.0]]))


def test_act_and_observe_name_the_expected_shapes_and_a_refused_observe_counts_nothing():
    model = I2NAC("MlpPolicy", pendulum(), seed=0, warmup_episodes=0)
    with pytest.raises(ValueError, match=r"act\(observation\) takes one observation of shape \(3,\), got shape \(2,\)"):
        model.act(np.zeros(2))
    model.act(np.zeros(3))
    with pytest.raises(ValueError, match=r"observe\(\) takes one reward \(a number\), got an array of shape \(2,\)"):
        model.observe(np.zeros(2), np.zeros(3), False, False)
    with pytest.raises(ValueError, match=r"observe\(next_observation\) takes one observation of shape \(3,\)"):
        model.observe(0.0, np.zeros((2, 3)), False, False)
    theta = model.policy.theta.detach().numpy().copy()
    for reward, next_obs in [(float("nan"), np.zeros(3)), (0.0, np.array([0.0, np.inf, 0.0]))]:
        with pytest.raises(ValueError, match="non-finite"):
            model.observe(reward, next_obs, False, False)
        assert model.num_timesteps == 0
    np.testing.assert_array_equal(model.policy.theta.detach().numpy(), theta)
    model.observe(0.5, np.zeros(3), False, False)  # the pending act is still there: the step goes through
    assert model.num_timesteps == 1


def test_an_unbounded_box_action_space_is_refused_by_name():
    with pytest.raises(ValueError, match=r"needs a Box action space with finite bounds .*Box\(-inf, inf"):
        I2NAC("MlpPolicy", UnboundedActionEnv())
