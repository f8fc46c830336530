r"""Pendulum swing-up task of "Implicit Incremental Natural Actor Critic" (I2NAC), section 5.

The dynamics are written once, as the compiled scalar kernel :func:`pendulum_transition` (numba). The
gymnasium environment :class:`PendulumSwingUpEnv` calls it for one pendulum, :func:`pendulum_step` over numpy
arrays of any batch shape, and the population engine (:mod:`sb3_i2nac.kernels`) inside its per-learner loop.
This module is a leaf: it imports nothing of ``sb3_i2nac``.

Model (section 5 of the paper): the state is ``(q, qdot)`` with ``q = 0`` upright,

.. math:: m l^2 \ddot q = -\mu \dot q + m g l \sin q + \tau, \qquad \tau = 5\,\mathrm{clip}(a, -1, 1),

with ``m = l = 1``, ``g = 9.8``, ``mu = 0.01``, a time step ``dt = 0.02``, the angle wrapped to
``[-pi, pi]``, the angular velocity clipped to ``[-15, 15]`` and the reward
``r = cos q - (qdot / (15 pi))^2``.  Episodes are truncated after 1000 steps and never terminate.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from envs._jit import env_kernel
from envs.params import PendulumParams, pendulum_spaces

__all__ = [
    "PendulumParams",
    "PendulumSwingUpEnv",
    "pendulum_reset",
    "pendulum_step",
    "pendulum_transition",
    "wrap_angle",
]


@env_kernel
def wrap_angle(x: Any) -> Any:
    """Wrap an angle to ``[-pi, pi]``: ``((x + pi) mod 2 pi) - pi`` (floor modulo; a float or a numpy array).

    In exact arithmetic the result lies in ``[-pi, pi)``; in floating point it may round to ``pi``.

    :param x: angle(s), a numpy array or a float.
    :return: the wrapped angle(s), same type and shape.
    """
    return ((x + math.pi) % (2.0 * math.pi)) - math.pi


@env_kernel
def pendulum_transition(
    q: float,
    qdot: float,
    action: float,
    mass: float,
    length: float,
    gravity: float,
    friction: float,
    dt: float,
    max_speed: float,
    torque_scale: float,
) -> tuple[float, float, float]:
    """One transition of one pendulum (the kernel behind :func:`pendulum_step`), semi-implicit Euler:

    1. ``qddot = (-mu qdot + m g l sin q + tau) / (m l^2)`` from the current state, with
       ``tau = torque_scale * clip(action, -1, 1)``;
    2. ``qdot' = clip(qdot + dt qddot, -max_speed, max_speed)``;
    3. ``q' = wrap(q + dt qdot')`` with ``wrap(x) = ((x + pi) mod 2 pi) - pi``.

    The reward is computed on the state *after* the transition: ``r = cos q' - (qdot' / (max_speed pi))^2``,
    which is 1 upright at rest and -1 hanging at rest. Returns ``(q', qdot', r)``.
    """
    tau = torque_scale * min(max(action, -1.0), 1.0)
    qddot = (-friction * qdot + mass * gravity * length * math.sin(q) + tau) / (mass * length * length)
    qdot_next = min(max(qdot + dt * qddot, -max_speed), max_speed)
    q_next = wrap_angle(q + dt * qdot_next)
    reward = math.cos(q_next) - (qdot_next / (max_speed * math.pi)) ** 2
    return q_next, qdot_next, reward


@env_kernel
def _pendulum_rows(q, qdot, action, constants, q_next, qdot_next, reward):  # pragma: no cover - compiled
    for i in range(q.shape[0]):
        q_next[i], qdot_next[i], reward[i] = pendulum_transition(q[i], qdot[i], action[i], *constants)


def pendulum_step(q: Any, qdot: Any, action: Any, params: PendulumParams) -> tuple[Any, Any, Any]:
    """One transition of the swing-up pendulum (:func:`pendulum_transition`) for numpy arrays of any
    (broadcast) batch shape.

    :param q: angle(s), ``0`` is upright; shape ``batch``.
    :param qdot: angular velocity(ies); shape ``batch``.
    :param action: raw agent action(s), clipped to ``[-1, 1]`` here; shape ``batch``.
    :param params: the constants of the model.
    :return: ``(q_next, qdot_next, reward)``, float64 arrays of the broadcast shape.
    """
    q, qdot, action = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64) for x in (q, qdot, action)))
    shape = q.shape
    flat = [np.ascontiguousarray(x).reshape(-1) for x in (q, qdot, action)]
    out = [np.empty(flat[0].shape[0]) for _ in range(3)]
    _pendulum_rows(*flat, params.constants(), *out)
    return tuple(x.reshape(shape) for x in out)


@env_kernel
def pendulum_reset(uniform: Any) -> tuple[Any, Any]:
    """Initial state from uniform samples: ``q0 = pi (2 u - 1) ~ U[-pi, pi)``, ``qdot0 = 0``.

    :param uniform: samples ``u`` of ``U[0, 1)`` (a float or a numpy array), shape ``batch``.
    :return: ``(q0, qdot0)``, each of the shape and array type of ``uniform``.
    """
    q0 = math.pi * (2.0 * uniform - 1.0)
    return q0, 0.0 * uniform


_DEFAULTS = PendulumParams()


class PendulumSwingUpEnv(gym.Env[np.ndarray, np.ndarray]):
    """Pendulum swing-up of the I2NAC paper, section 5, as a gymnasium environment.

    Observation ``(q, qdot)`` as float32 in ``[-pi, pi] x [-max_speed, max_speed]`` (``q = 0`` upright);
    action ``a`` in ``[-1, 1]``, torque ``tau = torque_scale * clip(a, -1, 1)``. One step is
    :func:`pendulum_step` (semi-implicit Euler; reward ``cos q' - (qdot' / (max_speed pi))^2`` on the state
    after the transition). The environment never terminates; register it with ``max_episode_steps=1000``
    (see :func:`envs.register_envs`) so that the ``TimeLimit`` wrapper truncates episodes at 1000 steps.
    The initial state is ``q0 ~ U[-pi, pi)`` drawn from ``self.np_random``, ``qdot0 = 0``; ``reset`` also
    accepts ``options={"state": (q, qdot)}`` to start from a given state.

    The internal state is kept in float64; only the observation is cast to float32.

    :param mass: point mass ``m``.
    :param length: rod length ``l``.
    :param gravity: gravitational acceleration ``g``.
    :param friction: viscous friction ``mu``.
    :param dt: time step.
    :param max_speed: bound on ``|qdot|`` (also used in the reward).
    :param torque_scale: torque of a full action.
    :param render_mode: ``None`` or ``"rgb_array"`` (a pure-numpy drawing, no pygame needed).
    :raises ValueError: for an invalid constant or render mode; the message names the argument.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 50}

    #: size of the image returned by :meth:`render` (height, width).
    render_size: ClassVar[tuple[int, int]] = (200, 200)

    def __init__(
        self,
        mass: float = _DEFAULTS.mass,
        length: float = _DEFAULTS.length,
        gravity: float = _DEFAULTS.gravity,
        friction: float = _DEFAULTS.friction,
        dt: float = _DEFAULTS.dt,
        max_speed: float = _DEFAULTS.max_speed,
        torque_scale: float = _DEFAULTS.torque_scale,
        render_mode: str | None = None,
    ) -> None:
        super().__init__()
        self.params = PendulumParams(
            mass=mass,
            length=length,
            gravity=gravity,
            friction=friction,
            dt=dt,
            max_speed=max_speed,
            torque_scale=torque_scale,
        )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self.observation_space, self.action_space = pendulum_spaces(self.params)
        self._constants = self.params.constants()
        self._q = np.float64(0.0)
        self._qdot = np.float64(0.0)

    @property
    def state(self) -> np.ndarray:
        """The current state ``(q, qdot)`` in float64 (a copy)."""
        return np.array([self._q, self._qdot], dtype=np.float64)

    def _obs(self) -> np.ndarray:
        return np.array([self._q, self._qdot], dtype=np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode: ``q0 ~ U[-pi, pi)``, ``qdot0 = 0``.

        :param seed: seeds ``self.np_random`` (gymnasium convention).
        :param options: optionally ``{"state": (q, qdot)}`` to start from that state instead (``q`` is
            wrapped, ``qdot`` clipped to ``[-max_speed, max_speed]``).
        :return: the observation and an empty info dict.
        """
        super().reset(seed=seed)
        if options is not None and options.get("state") is not None:
            state = np.asarray(options["state"], dtype=np.float64)
            if state.shape != (2,) or not np.all(np.isfinite(state)):
                raise ValueError(f"options['state'] must be two finite numbers (q, qdot), got {state!r}")
            self._q = np.float64(wrap_angle(state[0]))
            self._qdot = np.float64(np.clip(state[1], -self.params.max_speed, self.params.max_speed))
        else:
            q0, qdot0 = pendulum_reset(np.float64(self.np_random.random()))
            self._q, self._qdot = np.float64(q0), np.float64(qdot0)
        return self._obs(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply one action for ``dt`` seconds (see :func:`pendulum_step`).

        :param action: an array of one element (any float dtype); clipped to ``[-1, 1]``.
        :return: ``(obs, reward, terminated=False, truncated=False, info)``; truncation comes from the
            ``TimeLimit`` wrapper added by ``gym.make``.
        """
        a = np.asarray(action, dtype=np.float64)
        if a.size != 1:
            raise ValueError(f"action must hold exactly one element, got shape {a.shape}")
        q, qdot, reward = pendulum_transition(self._q, self._qdot, float(a.reshape(())), *self._constants)
        self._q, self._qdot = np.float64(q), np.float64(qdot)
        return self._obs(), float(reward), False, False, {}

    def render(self) -> np.ndarray | None:
        """Draw the pendulum (``render_mode="rgb_array"``), else return ``None``.

        :return: a ``uint8`` image of shape ``(200, 200, 3)``: white background, a dark rod from the centre
            towards the angle ``q`` (``q = 0`` points up, positive ``q`` to the right), a red pivot dot.
        """
        if self.render_mode != "rgb_array":
            return None
        return render_pendulum(float(self._q), self.render_size)


def render_pendulum(q: float, size: tuple[int, int] = (200, 200)) -> np.ndarray:
    """Pure-numpy drawing of a pendulum at angle ``q`` (``0`` up) into a ``uint8`` RGB image.

    :param q: the angle.
    :param size: ``(height, width)`` of the image.
    :return: the image, shape ``(height, width, 3)``.
    """
    height, width = size
    image = np.full((height, width, 3), 255, dtype=np.uint8)
    cy, cx = (height - 1) / 2.0, (width - 1) / 2.0
    radius = 0.4 * min(height, width)
    tip = np.array([cy - radius * math.cos(q), cx + radius * math.sin(q)])
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float64)
    # Distance of every pixel to the segment pivot -> tip.
    d = tip - np.array([cy, cx])
    t = np.clip(((yy - cy) * d[0] + (xx - cx) * d[1]) / float(d @ d), 0.0, 1.0)
    dist_rod = np.hypot(yy - (cy + t * d[0]), xx - (cx + t * d[1]))
    thickness = max(1.0, 0.02 * min(height, width))
    image[dist_rod <= thickness] = (40, 40, 40)
    image[np.hypot(yy - tip[0], xx - tip[1]) <= 2.5 * thickness] = (40, 40, 40)
    image[np.hypot(yy - cy, xx - cx) <= 1.5 * thickness] = (200, 30, 30)
    return image
