"""The settings a population of learners shares: :class:`LearnerSpec`.

What :class:`~sb3_i2nac.sweep.engine.Population` takes as ``spec``, what a grid file's ``learner`` mapping
becomes (:meth:`~sb3_i2nac.sweep.grid.Grid.learner_spec`) and what :mod:`sb3_i2nac.convert` maps to the SB3
algorithm's keyword arguments; the SB3 driver checks its own shared arguments with it. Light: the rules of
:mod:`sb3_i2nac.config` and the pendulum's constants (:mod:`envs.params`, not the compiled dynamics: no numba).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

from envs import MAX_EPISODE_STEPS
from envs.params import PendulumParams
from sb3_i2nac.config import (
    DEFAULTS,
    count,
    nonnegative,
    policy_step_name,
    ramp_value,
    rate,
    threshold,
    unit_interval,
)

__all__ = ["SHARED_KWARGS", "LearnerSpec"]

#: the settings of a population (:class:`LearnerSpec`'s fields) that are the SB3 algorithm's keyword arguments of the
#: same name and value (:func:`sb3_i2nac.convert.model_kwargs`; :class:`~sb3_i2nac.I2NAC` checks them with LearnerSpec)
SHARED_KWARGS = (
    "gamma", "trace_lambda", "warmup_episodes", "fourier_order", "divergence_threshold", "policy_step", "fisher_rate",
)  # fmt: skip


@dataclass(frozen=True)
class LearnerSpec:
    """The settings a population of learners shares (their step sizes, beta and critic are per learner),
    validated on construction with the same rules as :class:`~sb3_i2nac.I2NAC`'s arguments.

    :param gamma: discount, in [0, 1]
    :param trace_lambda: trace decay, in [0, 1]
    :param warmup_episodes: episodes before the first policy update, >= 0
    :param fourier_order: order of the critic's Fourier basis, >= 0
    :param divergence_threshold: a norm of ``w``, ``theta`` or ``v`` above this is a divergence, > 0
    :param episode_steps: steps per episode, >= 1
    :param policy_step: the policy step, one of :data:`~sb3_i2nac.config.POLICY_STEPS`
    :param fisher_rate: the rate of the "kl" step's running ``w^T F w``, in (0, 1]
    :param alpha_theta_growth: the policy step size ramps linearly from each learner's ``alpha_theta`` (episode
        0) to this times it (episode ``growth_episodes``) and stays there (:func:`~sb3_i2nac.config.ramp_value`,
        the engine's face of :class:`~sb3_i2nac.config.Ramp`); 1 (the default, the paper): constant; >= 0
    :param growth_episodes: the ramp's length in episodes, >= 1 when ``alpha_theta_growth`` is not 1 (the
        run's length gives SB3's ``Ramp`` over ``learn(growth_episodes * episode_steps)``)
    :param policy_kwargs: options of :class:`~sb3_i2nac.policies.I2NACPolicy` (``net_arch``, ``init_scale``, ...)
    :param env_params: the pendulum's constants
    """

    gamma: float = DEFAULTS["gamma"]
    trace_lambda: float = DEFAULTS["trace_lambda"]
    warmup_episodes: int = DEFAULTS["warmup_episodes"]
    fourier_order: int = DEFAULTS["fourier_order"]
    divergence_threshold: float = DEFAULTS["divergence_threshold"]
    episode_steps: int = MAX_EPISODE_STEPS
    policy_step: str = DEFAULTS["policy_step"]
    fisher_rate: float = DEFAULTS["fisher_rate"]
    alpha_theta_growth: float = 1.0
    growth_episodes: int = 0
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    env_params: PendulumParams = field(default_factory=PendulumParams)

    def __post_init__(self) -> None:
        checked = {
            "gamma": unit_interval("gamma", self.gamma),
            "trace_lambda": unit_interval("trace_lambda", self.trace_lambda),
            "warmup_episodes": count("warmup_episodes", self.warmup_episodes),
            "fourier_order": count("fourier_order", self.fourier_order),
            "divergence_threshold": threshold("divergence_threshold", self.divergence_threshold),
            "episode_steps": count("episode_steps", self.episode_steps, 1),
            "policy_step": policy_step_name(self.policy_step),
            "fisher_rate": rate("fisher_rate", self.fisher_rate),
            "alpha_theta_growth": nonnegative("alpha_theta_growth", self.alpha_theta_growth),
            "growth_episodes": count("growth_episodes", self.growth_episodes),
        }
        if checked["alpha_theta_growth"] != 1.0 and checked["growth_episodes"] < 1:
            raise ValueError(
                f"alpha_theta_growth={self.alpha_theta_growth} needs growth_episodes >= 1 (the ramp's length), "
                f"got {self.growth_episodes!r}"
            )
        if not isinstance(self.policy_kwargs, dict):
            raise ValueError(f"policy_kwargs must be a mapping, got {self.policy_kwargs!r}")
        if not isinstance(self.env_params, PendulumParams):
            raise ValueError(f"env_params must be a PendulumParams, got {self.env_params!r}")
        for name, value in checked.items():
            object.__setattr__(self, name, value)

    def alpha_theta_at(self, alpha_theta: Any, episode: int) -> Any:
        """The policy step size of episode ``episode`` for base step sizes ``alpha_theta``: the ramp's value at
        the progress SB3 would report at that episode's start, ``1 - episode * episode_steps /
        (growth_episodes * episode_steps)``; ``alpha_theta`` itself when ``alpha_theta_growth`` is 1."""
        if self.alpha_theta_growth == 1.0:
            return alpha_theta
        steps = self.episode_steps
        progress = 1.0 - float(episode * steps) / float(self.growth_episodes * steps)
        return ramp_value(alpha_theta, alpha_theta * self.alpha_theta_growth, progress)

    @classmethod
    def keys(cls) -> set[str]:
        """The settings a grid file's ``learner`` mapping may hold (all but ``env_params``)."""
        return {f.name for f in fields(cls)} - {"env_params"}
