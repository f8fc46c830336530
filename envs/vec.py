r"""The swing-up pendulum as an SB3 ``VecEnv`` of ``n_envs`` pendulums stepped by one compiled call.

``make_vec_env("PendulumSwingUp-v0", n_envs, seed)`` gives a ``DummyVecEnv`` of ``Monitor(TimeLimit(...))``
wrapped gym envs: per step it loops over the envs in Python, copies every info dict and the observation
buffer (``deepcopy``), and for an algorithm whose own step costs microseconds that is most of the time.
:class:`PendulumSwingUpVecEnv` is the same task behind the same SB3 interface, with the dynamics of
:func:`envs.pendulum.pendulum_transition` (written once) applied to all rows in one compiled call. It returns
what that ``DummyVecEnv`` returns, number for number: float32 observations and rewards, ``dones`` at the
1000-step time limit with ``info["TimeLimit.truncated"] = True`` and ``info["terminal_observation"]``, and
the ``Monitor``'s ``info["episode"] = {"r", "l", "t"}``; each pendulum's initial states come from its own
``np_random`` seeded as gymnasium seeds an env, so ``PendulumSwingUpVecEnv(n, seed=s)`` starts every episode
where ``make_vec_env("PendulumSwingUp-v0", n, seed=s)`` does (tests/test_env.py checks the trajectories).

    from envs import PendulumSwingUpVecEnv
    model = I2NAC("MlpPolicy", PendulumSwingUpVecEnv(n_envs=1, seed=0)).learn(1_000_000)
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from envs import MAX_EPISODE_STEPS
from envs._jit import env_kernel
from envs.pendulum import (
    PendulumParams,
    pendulum_reset,
    pendulum_spaces,
    pendulum_transition,
    render_pendulum,
    wrap_angle,
)

__all__ = ["PendulumSwingUpVecEnv"]

_DEFAULTS = PendulumParams()


@env_kernel
def _step_rows(q, qdot, actions, constants, elapsed, returns, max_steps, obs, rewards, dones):  # pragma: no cover
    """One transition of every row; ``elapsed`` / ``returns`` count the episode; returns the number of rows
    whose episode reached ``max_steps``, or -1 (nothing changed) if an action is not finite."""
    for i in range(q.shape[0]):
        if not np.isfinite(actions[i]):
            return -1
    ended = 0
    for i in range(q.shape[0]):
        q[i], qdot[i], reward = pendulum_transition(q[i], qdot[i], actions[i], *constants)
        elapsed[i] += 1
        returns[i] += reward
        obs[i, 0], obs[i, 1] = q[i], qdot[i]
        rewards[i] = reward
        dones[i] = elapsed[i] >= max_steps
        ended += dones[i]
    return ended


class PendulumSwingUpVecEnv(VecEnv):
    """``n_envs`` swing-up pendulums (paper, section 5) as one SB3 ``VecEnv``, stepped by one compiled call.

    The same task as ``make_vec_env("PendulumSwingUp-v0", n_envs, seed=seed)`` (which the tests check
    trajectory for trajectory), without its per-env Python: use it wherever SB3 takes a ``VecEnv``. Episodes
    are truncated after ``max_episode_steps`` steps (never terminated); a finished row resets itself, as in
    SB3's VecEnvs, and its info carries ``terminal_observation``, ``TimeLimit.truncated`` and the
    ``Monitor``'s ``episode`` record (so ``rollout/ep_rew_mean`` and ``evaluate_policy`` work as with
    ``Monitor``; :meth:`env_is_wrapped` answers True for ``Monitor`` for that reason).

    :param n_envs: number of pendulums (>= 1).
    :param seed: seeds the pendulums' ``np_random`` at the first reset (``seed + i`` for row ``i``, as
        ``make_vec_env`` does); None: unseeded. :meth:`seed` works as on any VecEnv.
    :param max_episode_steps: the time limit (the registered env's 1000).
    :param params: the pendulum's constants (default :class:`envs.pendulum.PendulumParams`).
    :param render_mode: None or "rgb_array".
    :raises ValueError: for ``n_envs`` or ``max_episode_steps`` < 1, a render mode other than these, or (in
        :meth:`step`) actions of the wrong size or not finite.
    """

    def __init__(
        self,
        n_envs: int = 1,
        seed: int | None = None,
        max_episode_steps: int = MAX_EPISODE_STEPS,
        params: PendulumParams = _DEFAULTS,
        render_mode: str | None = None,
    ) -> None:
        for name, value in (("n_envs", n_envs), ("max_episode_steps", max_episode_steps)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if not isinstance(params, PendulumParams):
            raise ValueError(f"params must be an envs.pendulum.PendulumParams, got {type(params).__name__}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        n = int(n_envs)
        self.params, self.max_episode_steps = params, int(max_episode_steps)
        self._constants = params.constants()
        self.render_mode = render_mode  # read by VecEnv.__init__ through get_attr
        observation_space, action_space = pendulum_spaces(params)
        super().__init__(n, observation_space, action_space)
        self._q, self._qdot, self._returns = np.zeros(n), np.zeros(n), np.zeros(n)
        self._elapsed = np.zeros(n, dtype=np.int64)
        self._obs = np.zeros((n, 2), dtype=np.float32)
        self._rewards = np.zeros(n, dtype=np.float32)
        self._dones = np.zeros(n, dtype=bool)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._t_start = time.time()  # the Monitor's clock: its "t" is the time since the env was made
        self._actions: np.ndarray | None = None
        if seed is not None:
            self.seed(seed)

    # --- the VecEnv interface --------------------------------------------------------------------------

    def reset(self) -> np.ndarray:
        """Start an episode in every row (the seeds and options set before, if any, are used once)."""
        for i in range(self.num_envs):
            self._reset_row(i, self._seeds[i], self._options[i])
        self._reset_seeds()
        self._reset_options()
        return self._obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        if self._actions is None:
            raise RuntimeError("step_wait() needs a step_async(actions) before it")
        actions = np.asarray(self._actions, dtype=np.float64)
        self._actions = None
        if actions.size != self.num_envs:
            raise ValueError(f"expected {self.num_envs} actions (one per env), got shape {actions.shape}")
        actions = actions.reshape(self.num_envs)
        ended = _step_rows(self._q, self._qdot, actions, self._constants, self._elapsed, self._returns,
                           self.max_episode_steps, self._obs, self._rewards, self._dones)  # fmt: skip
        if ended < 0:
            raise ValueError(f"actions must be finite, got {actions.tolist()}")
        infos: list[dict[str, Any]] = [{"TimeLimit.truncated": False} for _ in range(self.num_envs)]
        if ended:
            now = time.time()
            for i in np.flatnonzero(self._dones):
                infos[i] = {
                    "TimeLimit.truncated": True,
                    "episode": {
                        "r": round(float(self._returns[i]), 6),
                        "l": int(self._elapsed[i]),
                        "t": round(now - self._t_start, 6),
                    },  # fmt: skip
                    "terminal_observation": self._obs[i].copy(),
                }
                self._reset_row(i, None, {})
        return self._obs.copy(), self._rewards.copy(), self._dones.copy(), infos

    def close(self) -> None:
        """Nothing to release."""

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            return [None] * self.num_envs
        return [render_pendulum(float(q)) for q in self._q]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """An attribute of the pendulums (they share all but their state): ``render_mode``, ``params``,
        ``max_episode_steps``, ``state`` (each row's float64 ``(q, qdot)``), the spaces."""
        rows = self._get_indices(indices)
        if attr_name == "state":
            return [np.array([self._q[i], self._qdot[i]]) for i in rows]
        if attr_name in ("render_mode", "params", "max_episode_steps", "observation_space", "action_space"):
            return [getattr(self, attr_name)] * len(list(rows))
        raise AttributeError(f"{type(self).__name__} has no per-env attribute {attr_name!r}")

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(
            f"{type(self).__name__} does not set per-env attributes ({attr_name!r}); build it with other params instead"
        )

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **kwargs: Any) -> list:
        """Only ``render``: the pendulums have no other methods to call."""
        if method_name == "render":
            images = self.get_images()
            return [images[i] for i in self._get_indices(indices)]
        raise AttributeError(f"{type(self).__name__} has no per-env method {method_name!r}")

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """True for SB3's ``Monitor`` (whose ``episode`` records this VecEnv writes) and gymnasium's
        ``TimeLimit`` (whose truncation it applies); False for any other wrapper."""
        wrapped = issubclass(wrapper_class, (Monitor, gym.wrappers.TimeLimit))
        return [wrapped] * len(list(self._get_indices(indices)))

    # ---------------------------------------------------------------------------------------------------

    def _reset_row(self, i: int, seed: int | None, options: dict[str, Any] | None) -> None:
        """Row ``i``'s next episode, as :meth:`envs.pendulum.PendulumSwingUpEnv.reset` starts it."""
        if seed is not None or self._rngs[i] is None:
            self._rngs[i], _ = seeding.np_random(seed)
        if options and options.get("state") is not None:
            state = np.asarray(options["state"], dtype=np.float64)
            if state.shape != (2,) or not np.all(np.isfinite(state)):
                raise ValueError(f"options['state'] must be two finite numbers (q, qdot), got {state!r}")
            q0, qdot0 = wrap_angle(state[0]), np.clip(state[1], -self.params.max_speed, self.params.max_speed)
        else:
            q0, qdot0 = pendulum_reset(np.float64(self._rngs[i].random()))
        self._q[i], self._qdot[i] = q0, qdot0
        self._obs[i] = (q0, qdot0)
        self._elapsed[i], self._returns[i] = 0, 0.0
