"""Hyperparameters, once: the defaults and the rules a value must obey.

A leaf module (the standard library only: no numpy, numba, torch or SB3, and nothing of ``envs`` or the rest of
the package), read by both drivers — the SB3 algorithm (:mod:`sb3_i2nac.i2nac`) and the population engine
(:mod:`sb3_i2nac.sweep.engine`) — by the population's settings (:class:`~sb3_i2nac.sweep.spec.LearnerSpec`) and
by the grid files' parser, so a value is accepted or refused with the same message wherever it is given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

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
    :attr:`~sb3_i2nac.sweep.spec.LearnerSpec.alpha_theta_growth`."""
    return alpha_theta if growth == 1.0 else Ramp(alpha_theta, alpha_theta * growth)
