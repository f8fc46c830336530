"""A learner of the population engine (driver 2, :class:`~sb3_i2nac.sweep.engine.Population`) as an ordinary SB3
model (driver 1, :class:`~sb3_i2nac.I2NAC` / :class:`~sb3_i2nac.INAC`).

:func:`model_kwargs` is the one mapping from a population's settings (:class:`~sb3_i2nac.sweep.spec.LearnerSpec`)
and a learner's own hyperparameters to the algorithm's keyword arguments; :func:`to_model` builds the model with
them and gives it the learner's state.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import numpy as np

from sb3_i2nac.config import CRITICS, alpha_theta_schedule
from sb3_i2nac.sweep.spec import SHARED_KWARGS, LearnerSpec

if TYPE_CHECKING:
    from sb3_i2nac.i2nac import I2NAC
    from sb3_i2nac.sweep.engine import Population

#: the others, and what in the model they become (:func:`model_kwargs`, :func:`to_model`)
OTHER_SETTINGS = {
    "alpha_theta_growth": "learning_rate: a Ramp from alpha_theta to alpha_theta_growth times it",
    "growth_episodes": "the Ramp's length: SB3 reads it over learn(growth_episodes * episode_steps)",
    "policy_kwargs": "policy_kwargs (None if empty)",
    "episode_steps": "the default env's max_episode_steps",
    "env_params": "the default env's pendulum constants",
}


def model_kwargs(
    spec: LearnerSpec, alpha: float, alpha_v: float, alpha_theta: float, beta: float, critic: str
) -> dict[str, Any]:
    """The keyword arguments of the SB3 algorithm for a learner of step sizes ``alpha`` (NPG), ``alpha_v``
    (critic), ``alpha_theta`` (policy), regulariser ``beta`` and critic step ``critic`` (a name of
    :data:`~sb3_i2nac.config.CRITICS`) in a population of settings ``spec``: :data:`SHARED_KWARGS` as they are,
    the learner's own as ``npg_learning_rate``, ``critic_learning_rate``, ``learning_rate`` (with
    ``spec.alpha_theta_growth``: the same ramp as a :class:`~sb3_i2nac.config.Ramp`) and ``beta`` (left out for
    beta = 0: :class:`~sb3_i2nac.INAC` has none)."""
    kwargs: dict[str, Any] = {name: getattr(spec, name) for name in SHARED_KWARGS}
    kwargs.update(
        learning_rate=alpha_theta_schedule(float(alpha_theta), spec.alpha_theta_growth),
        npg_learning_rate=float(alpha),
        critic_learning_rate=float(alpha_v),
        critic=critic,
        policy_kwargs=dict(spec.policy_kwargs) or None,
    )
    if float(beta) != 0:
        kwargs["beta"] = float(beta)
    return kwargs


def to_model(population: Population, learner: int, env: Any = None, **kwargs: Any) -> I2NAC:
    """Learner ``learner`` (an index of the original population) as an ordinary SB3 model.

    An :class:`~sb3_i2nac.I2NAC` (``INAC`` for beta = 0) with this learner's step sizes, critic and the
    population's settings (:func:`model_kwargs`), holding its ``theta``, ``v``, ``w``, traces, episode count
    (``num_timesteps`` = episodes x episode steps) and random stream (its key, and the noise counter where the
    engine stands), so ``model.predict``, ``save``/``load`` and ``learn(..., reset_num_timesteps=False)``
    continue from where the engine stopped (the next episode starts from the env's own reset). ``env``: what the
    model learns on (default: ``PendulumSwingUp-v0`` with the population's pendulum constants); ``kwargs`` go to
    the model (``tensorboard_log``, ``verbose``, ...). A frozen (diverged) learner cannot be exported. With
    ``spec.alpha_theta_growth``, the model's ``learning_rate`` is the same ramp as a
    :class:`~sb3_i2nac.config.Ramp`, which SB3 reads over the next ``learn``'s ``total_timesteps``.
    """
    import gymnasium as gym
    import torch as th

    from envs import ENV_ID
    from sb3_i2nac.i2nac import I2NAC, INAC

    pop = population
    rows = np.flatnonzero(pop.members == learner)
    if not 0 <= learner < pop.stream_size:
        raise ValueError(f"learner must be in 0..{pop.stream_size - 1}, got {learner}")
    if rows.size == 0 or not pop.active[rows[0]]:
        raise ValueError(f"learner {learner} diverged (frozen at episode {pop.divergence_record()[0][learner]})")
    row = int(rows[0])
    spec = pop.spec
    if env is None:
        env = gym.make(ENV_ID, max_episode_steps=spec.episode_steps, **dataclasses.asdict(spec.env_params))
    hyper = model_kwargs(
        spec, pop.alpha[row], pop.alpha_v[row], pop.alpha_theta[row], pop.beta[row], CRITICS[int(pop.critic[row])]
    )
    cls = I2NAC if "beta" in hyper else INAC
    model = cls("MlpPolicy", env, **hyper, **kwargs)
    if model.policy.num_params != pop.theta.shape[1]:
        raise ValueError("the env's spaces give another network than the population's (not the paper's pendulum?)")
    model.policy.theta.data[:] = th.as_tensor(pop.theta[row])
    model.policy.value_weights.data[:] = th.as_tensor(pop.v[row])
    model.npg_estimate = pop.w[row].copy()
    model.fisher_estimate = pop.fisher[row].copy()
    model.actor_trace = np.repeat(pop.e[row][None], model.n_envs, axis=0)
    model.critic_trace = np.repeat(pop.z[row][None], model.n_envs, axis=0)
    model.episodes_completed = pop.episode
    model.num_timesteps = pop.episode * spec.episode_steps + pop.steps_in_episode
    model.noise_key = int(pop.keys[row])
    model.noise_counter = model.num_timesteps  # one normal per step: the engine's noise counter
    return model
