"""The pendulum's constants (:class:`PendulumParams`) and its spaces (:func:`pendulum_spaces`), without its kernels.

One definition, read by :mod:`envs.pendulum` (which re-exports both), the vectorised env, the population
engine, and by what only needs the constants: :mod:`sb3_i2nac.sweep.spec`'s :class:`~sb3_i2nac.sweep.spec.LearnerSpec`
and the grid files' parser import this module, not the compiled dynamics, so they load no numba.
This module is a leaf: numpy and gymnasium's spaces only.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

__all__ = ["PendulumParams", "pendulum_spaces"]


@dataclass(frozen=True)
class PendulumParams:
    """Physical and numerical constants of the swing-up pendulum (paper, section 5).

    The field defaults are the single source of truth for the default values; the constructor of
    :class:`~envs.pendulum.PendulumSwingUpEnv` takes its keyword defaults from them.

    :param mass: point mass ``m`` at the end of the rod (> 0).
    :param length: rod length ``l`` (> 0).
    :param gravity: gravitational acceleration ``g`` (>= 0).
    :param friction: viscous friction coefficient ``mu`` (>= 0).
    :param dt: integration time step (> 0).
    :param max_speed: bound on ``|qdot|``; also the ``15`` in the reward's velocity penalty (> 0).
    :param torque_scale: torque for a full action, ``tau = torque_scale * clip(a, -1, 1)`` (> 0).
    :raises ValueError: if a value is not a finite number or is out of its range; the message names it.
    """

    mass: float = 1.0
    length: float = 1.0
    gravity: float = 9.8
    friction: float = 0.01
    dt: float = 0.02
    max_speed: float = 15.0
    torque_scale: float = 5.0

    _POSITIVE: ClassVar[tuple[str, ...]] = ("mass", "length", "dt", "max_speed", "torque_scale")
    _NON_NEGATIVE: ClassVar[tuple[str, ...]] = ("gravity", "friction")

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise ValueError(f"{field.name} must be a real number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"{field.name} must be finite, got {value!r}")
            if field.name in self._POSITIVE and not value > 0:
                raise ValueError(f"{field.name} must be > 0, got {value!r}")
            if field.name in self._NON_NEGATIVE and not value >= 0:
                raise ValueError(f"{field.name} must be >= 0, got {value!r}")
            object.__setattr__(self, field.name, float(value))

    def constants(self) -> tuple[float, ...]:
        """The constants in :func:`~envs.pendulum.pendulum_transition`'s argument order."""
        return (self.mass, self.length, self.gravity, self.friction, self.dt, self.max_speed, self.torque_scale)


def pendulum_spaces(params: PendulumParams, dtype: Any = np.float32) -> tuple[spaces.Box, spaces.Box]:
    """The observation space ``(q, qdot)`` in ``[-pi, pi] x [-max_speed, max_speed]`` and the action space
    ``[-1, 1]`` (the env's, float32; the population engine asks for float64)."""
    high = np.array([math.pi, params.max_speed], dtype=dtype)
    return spaces.Box(low=-high, high=high, dtype=dtype), spaces.Box(low=-1.0, high=1.0, shape=(1,), dtype=dtype)
