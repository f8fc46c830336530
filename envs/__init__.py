"""Environments of the I2NAC reproduction: the pendulum swing-up of the paper, section 5.

Importing this package registers ``"PendulumSwingUp-v0"`` with gymnasium (see :func:`register_envs`).
With gymnasium >= 1.0, which no longer loads ``gymnasium.envs`` entry points, a script that has not imported
``envs`` can use the module prefix: ``gym.make("envs:PendulumSwingUp-v0")``.

The public names :class:`PendulumSwingUpEnv`, :class:`PendulumParams` and :func:`pendulum_step` are
imported lazily, so that ``register_envs`` stays cheap and never imports gymnasium's modules in a
half-initialised state.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from envs.params import PendulumParams
    from envs.pendulum import PendulumSwingUpEnv, pendulum_reset, pendulum_step
    from envs.vec import PendulumSwingUpVecEnv

__all__ = [
    "ENV_ID",
    "MAX_EPISODE_STEPS",
    "PendulumParams",
    "PendulumSwingUpEnv",
    "PendulumSwingUpVecEnv",
    "pendulum_reset",
    "pendulum_step",
    "register_envs",
]

#: gymnasium id of the pendulum swing-up task.
ENV_ID = "PendulumSwingUp-v0"
#: episode length of the paper (section 5): truncated, never terminated.
MAX_EPISODE_STEPS = 1000

_LAZY = {
    "PendulumParams": "envs.params",  # the constants alone: no numba
    "PendulumSwingUpEnv": "envs.pendulum",
    "PendulumSwingUpVecEnv": "envs.vec",
    "pendulum_reset": "envs.pendulum",
    "pendulum_step": "envs.pendulum",
}


def register_envs() -> None:
    """Register ``"PendulumSwingUp-v0"`` (entry point ``envs.pendulum:PendulumSwingUpEnv``, 1000 steps).

    Idempotent: does nothing if the id is already in ``gymnasium.envs.registry``.
    """
    from gymnasium.envs.registration import register, registry

    if ENV_ID in registry:
        return
    register(
        id=ENV_ID,
        entry_point="envs.pendulum:PendulumSwingUpEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
    )


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


register_envs()
