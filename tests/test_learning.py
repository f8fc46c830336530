"""I2NAC learns: the average episode reward of the last tenth of training beats the first tenth.

Short budgets with fixed seeds (about a minute in all). The step sizes here are chosen for speed on
each task (larger alpha_theta, a short warm-up); the defaults are the slower paper-grid values.
"""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3.common.callbacks import BaseCallback

from sb3_i2nac import I2NAC


class EpisodeLog(BaseCallback):
    def __init__(self):
        super().__init__()
        self.returns: list[float] = []
        self.lengths: list[int] = []

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            if "episode" in info:
                self.returns.append(info["episode"]["r"])
                self.lengths.append(info["episode"]["l"])
        return True


def _first_last(values: list[float]) -> tuple[float, float]:
    k = max(1, len(values) // 10)
    return float(np.mean(values[:k])), float(np.mean(values[-k:]))


@pytest.mark.parametrize(
    "env_id, steps, kwargs, min_gain",
    [
        # paper env: per-episode return of 1000 steps; initial policy about -580
        ("PendulumSwingUp-v0", 60_000, dict(warmup_episodes=5, learning_rate=1e-3, critic_learning_rate=5e-3), 250.0),
        # Pendulum-v1: 200-step episodes, initial policy about -1200
        ("Pendulum-v1", 100_000, dict(warmup_episodes=10, learning_rate=1e-5, n_steps=200), 100.0),
    ],
)
def test_learns_continuous(env_id, steps, kwargs, min_gain):
    log = EpisodeLog()
    I2NAC("MlpPolicy", env_id, seed=0, **kwargs).learn(steps, callback=log)
    first, last = _first_last(log.returns)
    assert last > first + min_gain, (first, last)


def test_learns_discrete_cartpole():
    log = EpisodeLog()
    model = I2NAC("MlpPolicy", "CartPole-v1", seed=0, warmup_episodes=10, learning_rate=1e-3, n_steps=500)
    model.learn(50_000, callback=log)
    first, last = _first_last(log.lengths)
    assert first < 50 and last > 150, (first, last)
