"""Hyperparameters, once: the defaults, the rules a value must obey, and the population's shared settings.

A leaf module (numpy and the env's constants only, :mod:`envs.params`: no numba, torch or SB3), read by both
drivers — the SB3 algorithm (:mod:`sb3_i2nac.i2nac`) and the population engine (:mod:`sb3_i2nac.sweep.engine`)
— and by the grid files' parser, so a value is accepted or refused with the same message wherever it is given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

from envs import MAX_EPISODE_STEPS
from envs.params import PendulumParams  # the constants, not the compiled dynamics (no numba)

#: default hyperparameters, one source of truth (README table, zoo configs and the tests read them here)
DEFAULTS: dict[str, Any] = {
    "learning_rate": 1e-4,  # alpha_theta
    "npg_learning_rate": 1e-3,  # alpha (docs/guide.md: how the defaults were chosen)
    "critic_learning_rate": 1e-3,  # alpha_v
    "beta": 1e-3,  # beta (= alpha, the paper's smallest beta rule)
    "gamma": 0.98,
    "trace_lambda": 0.9,
    "warmup_episodes": 100,
    "fourier_order": 7,
    "divergence_threshold": 1e8,
    "n_steps": 1000,
    "critic": "td",  # TD(lambda); "implicit" / "normalized": CRITICS
    "policy_step": "natural",  # theta += alpha_theta w (the paper); "kl", "obgd": POLICY_STEPS
    "fisher_rate": 1e-3,  # rate of the running w^T F w of the "kl" policy step
    "scale_rewards": False,  # divide rewards by the running std of the discounted return (deep tasks)
    "critic_kappa": 2.0,  # kappa of the "obgd" critic step (Stream AC(lambda)'s value kappa)
    "fisher_damping": 1e-2,  # mu of the "kl" policy step (F + mu I): ||theta' - theta|| <= alpha_theta / sqrt(mu)
    "policy_kappa": 3.0,  # kappa of the "obgd" policy step (Stream AC(lambda)'s policy kappa)
    "ent_coef": 0.0,  # c of the entropy bonus r - c log pi(a|s) (maximum entropy; docs/math.md), >= 0
}

#: the critic's step, by name (its index is the kernels' code): TD(lambda), implicit TD(lambda), normalised
CRITICS = ("td", "implicit", "normalized", "obgd")

#: the policy step, by name (its index is the kernels' code): the paper's ``theta += alpha_theta w``, or the
#: step bounded in KL ``theta += alpha_theta w / sqrt(w^T F w)`` (kernels.policy_step_size; docs/math.md), or
#: Stream AC(lambda)'s actor step along the trace, ``theta += s delta e`` with ObGD's bound (not a natural step)
POLICY_STEPS = ("natural", "kl", "obgd")

#: the learned quantities by divergence code (``kernels.learner_step``'s return value; -1: not diverged), as the
#: SB3 driver's errors and the engine's records name them
QUANTITIES = ("w", "theta", "v")


def nonnegative(name: str, value: Any) -> float:
    """A step size or regulariser as a float >= 0; numeric strings (e.g. YAML's ``1e-3``) are accepted."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}") from None
    if isinstance(value, bool) or not (math.isfinite(number) and number >= 0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return number


def unit_interval(name: str, value: Any) -> float:
    """A discount or trace decay as a float in [0, 1]."""
    number = nonnegative(name, value)
    if number > 1:
        raise ValueError(f"{name} must be in [0, 1], got {value!r}")
    return number


def count(name: str, value: Any, low: int = 0) -> int:
    """An integer setting (episodes, an order, steps) >= ``low``; floats with an integer value are accepted."""
    try:
        ok = not isinstance(value, bool) and int(value) == value and value >= low
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"{name} must be an int >= {low}, got {value!r}")
    return int(value)


def threshold(name: str, value: Any) -> float:
    """A divergence threshold: a number > 0 (``inf`` allowed: never diverge on size)."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = float("nan")
    if isinstance(value, bool) or not number > 0:  # also rejects nan
        raise ValueError(f"{name} must be > 0 (inf allowed), got {value!r}")
    return number


def critic_name(value: Any) -> str:
    """One of :data:`CRITICS`."""
    if value not in CRITICS:
        raise ValueError(f"critic must be one of {', '.join(map(repr, CRITICS))}, got {value!r}")
    return str(value)


def policy_step_name(value: Any) -> str:
    """One of :data:`POLICY_STEPS`."""
    if value not in POLICY_STEPS:
        raise ValueError(f"policy_step must be one of {', '.join(map(repr, POLICY_STEPS))}, got {value!r}")
    return str(value)


def rate(name: str, value: Any) -> float:
    """The rate of a running mean: a number in (0, 1]."""
    number = unit_interval(name, value)
    if not number > 0:
        raise ValueError(f"{name} must be in (0, 1], got {value!r}")
    return number


def ramp_value(start: Any, end: Any, progress_remaining: float) -> Any:
    """The linear ramp from ``start`` (progress remaining 1, the run's start) to ``end`` (progress 0, its end),
    held at ``end`` past it: the value of :class:`Ramp` and of the engine's ramped policy step size, one formula
    for both drivers (scalars or arrays)."""
    p = min(max(float(progress_remaining), 0.0), 1.0)
    return start + (end - start) * (1.0 - p)


@dataclass(frozen=True)
class Ramp:
    """A step size that moves linearly from ``start`` to ``end`` over a run: an SB3 schedule (a callable of the
    remaining progress, 1 at the start of ``learn(total_timesteps)``, 0 at its end), e.g.
    ``I2NAC(..., learning_rate=Ramp(1e-5, 4e-5))`` for a policy step that starts small and grows 4x
    (docs/guide.md, "A growing policy step"). The population engine's ``alpha_theta_growth`` is the same
    ramp, from each learner's ``alpha_theta`` to ``alpha_theta_growth`` times it over ``growth_episodes``."""

    start: float
    end: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", nonnegative("Ramp start", self.start))
        object.__setattr__(self, "end", nonnegative("Ramp end", self.end))

    def __call__(self, progress_remaining: float) -> float:
        return float(ramp_value(self.start, self.end, progress_remaining))


def alpha_theta_schedule(alpha_theta: float, growth: float = 1.0) -> float | Ramp:
    """SB3's ``learning_rate`` for a policy step ``alpha_theta`` that grows ``growth``-fold over a run: the float
    itself (``growth`` 1, the paper), else ``Ramp(alpha_theta, alpha_theta * growth)`` — the SB3 face of
    :attr:`LearnerSpec.alpha_theta_growth`."""
    return alpha_theta if growth == 1.0 else Ramp(alpha_theta, alpha_theta * growth)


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
    :param policy_step: the policy step, one of :data:`POLICY_STEPS`
    :param fisher_rate: the rate of the "kl" step's running ``w^T F w``, in (0, 1]
    :param alpha_theta_growth: the policy step size ramps linearly from each learner's ``alpha_theta`` (episode
        0) to this times it (episode ``growth_episodes``) and stays there (:func:`ramp_value`, the engine's
        face of :class:`Ramp`); 1 (the default, the paper): constant; >= 0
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
