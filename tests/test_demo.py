"""The demo's code path on a tiny budget, and Population.to_model (a learner of the engine as an SB3 model)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from sb3_i2nac import I2NAC, INAC, demo
from sb3_i2nac.sweep.engine import LearnerSpec, Population


def test_demo_on_a_tiny_budget_writes_every_output(tmp_path):
    result = demo.main(
        ["--learners", "3", "--episodes", "3", "--warmup-episodes", "1", "--eval-episodes", "1", "--out", str(tmp_path)]
    )
    for name in ("learning_curves.png", "i2nac_pendulum.zip", "swing_up.gif", "evaluation.json", "rewards.npy"):
        assert (tmp_path / name).stat().st_size > 0, name
    rewards = np.load(tmp_path / "rewards.npy")
    assert rewards.shape == (3, 3) and np.isfinite(rewards).all()
    saved = json.loads((tmp_path / "evaluation.json").read_text())
    assert saved == json.loads(json.dumps(result))
    assert saved["setting"] == demo.RECOMMENDED and saved["learners"] == 3 and saved["diverged_learners"] == 0
    best = saved["best_learner"]
    assert saved["best_final_reward_per_step"] == pytest.approx(rewards[best, -1])  # last 10 % of 3 episodes: 1
    assert rewards[best, -1] == rewards[:, -1].max()
    model = I2NAC.load(tmp_path / "i2nac_pendulum.zip")
    assert model.num_timesteps == 3 * 1000 and model.episodes_completed == 3 and model.critic == "implicit"
    assert Image.open(tmp_path / "swing_up.gif").n_frames > 1
    assert -1.0 <= saved["eval_avg_reward_per_step"] <= 1.0


def _trained_population(beta: float = 1e-3, alpha: float = 1e-3) -> Population:
    spec = LearnerSpec(warmup_episodes=1, episode_steps=200)
    population = Population([alpha, 1.0], [1e-2, 1e-2], [1e-4, 1e-4], [beta, 0.0], spec, seed=4, critic="implicit")
    for _ in range(3):
        population.run_episode()
    return population


def test_to_model_holds_the_learners_state_and_continues(tmp_path):
    population = _trained_population()
    model = population.to_model(0, verbose=0)
    assert isinstance(model, I2NAC) and model.beta == 1e-3 and model.critic == "implicit"
    assert (model.npg_learning_rate, model.critic_learning_rate, model.learning_rate) == (1e-3, 1e-2, 1e-4)
    np.testing.assert_array_equal(model.policy.theta.numpy(), population.theta[0])
    np.testing.assert_array_equal(model.policy.value_weights.numpy(), population.v[0])
    np.testing.assert_array_equal(model.npg_estimate, population.w[0])
    np.testing.assert_array_equal(model.actor_trace[0], population.e[0])
    assert model.noise_key == int(population.keys[0]) and model.noise_counter == 3 * 200 == model.num_timesteps
    assert model.episodes_completed == 3 and model.warmup_done
    path = tmp_path / "exported.zip"
    model.save(path)
    loaded = I2NAC.load(path, env=model.get_env())
    np.testing.assert_array_equal(loaded.policy.theta.numpy(), population.theta[0])
    theta = loaded.policy.theta.numpy().copy()
    loaded.learn(200, reset_num_timesteps=False)
    assert loaded.num_timesteps > 600 and not np.array_equal(loaded.policy.theta.numpy(), theta)


def test_to_model_of_an_ntd_learner_is_inac_and_a_diverged_one_refuses():
    population = _trained_population(beta=0.0, alpha=1e-3)
    assert isinstance(population.to_model(0), INAC)
    assert not population.active[1]  # NTD at alpha = 1 diverges at once
    with pytest.raises(ValueError, match="learner 1 diverged"):
        population.to_model(1)
    with pytest.raises(ValueError, match="learner must be in 0..1"):
        population.to_model(5)
