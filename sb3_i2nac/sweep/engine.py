"""The population engine: K independent I2NAC/NTD learners on K paper pendulums, in lockstep.

Every quantity carries a leading learner axis ``K`` (PureJaxRL style): parameters ``theta`` (K, P),
NPG estimates ``w`` (K, P), critic weights ``v`` (K, F), traces ``e`` (K, P) and ``z`` (K, F), pendulum
states ``q``, ``qdot`` (K,), and per-learner hyperparameters ``alpha``, ``alpha_v``, ``alpha_theta``,
``beta`` (K,) and ``critic`` (K,), the critic step's code (index into :data:`CRITICS`). One step of all
learners is a handful of batched tensor operations — no per-learner Python loop — on the CPU or on CUDA.

No equation is written here: the step calls the same functions as the SB3 driver (:mod:`sb3_i2nac.i2nac`):
the policy's :meth:`~sb3_i2nac.policies.I2NACPolicy.sample_and_psi` (network, Gaussian head, hand-derived
``psi``), the Fourier basis, :mod:`sb3_i2nac.updates` (eqs. 6-9, TD(lambda), divergence test) and
:func:`envs.pendulum.pendulum_step`. Tests hold the engine, ``updates.py`` by hand and ``I2NAC`` together.

Divergence, as the paper counts it: when a learner's ``w``, ``theta`` or ``v`` would become non-finite or
exceed ``divergence_threshold``, the update is not applied, the learner is frozen from then on (its
parameters stop changing and its rewards are no longer recorded), and the episode and the quantity are
recorded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces

from envs import MAX_EPISODE_STEPS
from envs.pendulum import PendulumParams, pendulum_reset, pendulum_step
from sb3_i2nac import updates as U
from sb3_i2nac.i2nac import DEFAULTS
from sb3_i2nac.policies import I2NACPolicy

#: codes of the quantity that diverged first (``diverged_quantity``); -1: did not diverge
QUANTITIES = ("w", "theta", "v")
#: codes of the critic steps (``Population(critic=...)``): TD(lambda), implicit TD(lambda), normalised TD(lambda)
CRITICS = U.CRITICS


def critic_codes(critic: Any, k: int) -> np.ndarray:
    """Per-learner critic codes (int64, shape (K,)) from one name, or K names or codes (see :data:`CRITICS`)."""
    if isinstance(critic, str):
        critic = [critic] * k
    if isinstance(critic, th.Tensor):
        critic = critic.tolist()
    items = list(np.asarray(critic, dtype=object).reshape(-1))
    if len(items) != k:
        raise ValueError(f"critic has {len(items)} entries, alpha has {k}")
    codes = []
    for item in items:
        if isinstance(item, str) and item in CRITICS:
            codes.append(CRITICS.index(item))
        elif isinstance(item, (int, np.integer)) and not isinstance(item, bool) and 0 <= item < len(CRITICS):
            codes.append(int(item))
        else:
            raise ValueError(f"critic must hold names {CRITICS} or their codes 0..{len(CRITICS) - 1}, got {item!r}")
    return np.array(codes, dtype=np.int64)


def paper_spaces(params: PendulumParams) -> tuple[spaces.Box, spaces.Box]:
    """Observation and action spaces of the paper's pendulum (the same as the gym env's)."""
    high = np.array([math.pi, params.max_speed])
    return spaces.Box(-high, high, dtype=np.float64), spaces.Box(-1.0, 1.0, (1,), dtype=np.float64)


@dataclass
class LearnerSpec:
    """Hyperparameters shared by the population (per-learner step sizes are given to the engine)."""

    gamma: float = DEFAULTS["gamma"]
    trace_lambda: float = DEFAULTS["trace_lambda"]
    warmup_episodes: int = DEFAULTS["warmup_episodes"]
    fourier_order: int = DEFAULTS["fourier_order"]
    divergence_threshold: float = DEFAULTS["divergence_threshold"]
    episode_steps: int = MAX_EPISODE_STEPS
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    env_params: PendulumParams = field(default_factory=PendulumParams)
    #: precision of the step: "float64" (the SB3 driver's) or "float32" (about 1.5x faster compiled on CPU;
    #: theta and its step alpha_theta * w stay float64, so alpha_theta = 1e-7 steps are not lost to rounding)
    dtype: str = "float64"

    def __post_init__(self) -> None:
        if self.dtype not in DTYPES:
            raise ValueError(f"dtype must be one of {sorted(DTYPES)}, got {self.dtype!r}")


#: the step's precisions (LearnerSpec.dtype)
DTYPES = {"float64": th.float64, "float32": th.float32}


class Population:
    """K learners in lockstep on K pendulums.

    :param alpha: NPG step size per learner, shape (K,)
    :param alpha_v: critic step size per learner, shape (K,)
    :param alpha_theta: policy step size per learner, shape (K,)
    :param beta: implicit regulariser per learner, shape (K,); 0 is NTD (eq. 6)
    :param spec: the shared settings
    :param seed: seed of the population's random stream (initial parameters, initial states, action noise)
    :param device: "cpu" or "cuda"
    :param compile: fuse the step with ``torch.compile`` (same results up to floating-point reassociation;
        the first steps pay the compilation)
    :param critic: the critic step per learner: a name of :data:`CRITICS` for all, or K names or codes.
        Only the steps present are computed; a population of "td" learners computes exactly what it did
        before the option existed
    """

    def __init__(
        self,
        alpha: Any,
        alpha_v: Any,
        alpha_theta: Any,
        beta: Any,
        spec: LearnerSpec | None = None,
        seed: int = 0,
        device: str | th.device = "cpu",
        compile: bool = False,
        critic: Any = "td",
    ) -> None:
        self.spec = spec or LearnerSpec()
        self.device = th.device(device)
        self.dtype = DTYPES[self.spec.dtype]
        real = dict(dtype=self.dtype, device=self.device)  # all but theta and alpha_theta (float64 always)
        self.alpha = th.as_tensor(alpha, **real).reshape(-1)
        self.alpha_v = th.as_tensor(alpha_v, **real).reshape(-1)
        self.alpha_theta = th.as_tensor(alpha_theta, dtype=th.float64, device=self.device).reshape(-1)
        self.beta = th.as_tensor(beta, **real).reshape(-1)
        k = self.alpha.shape[0]
        for name in ("alpha_v", "alpha_theta", "beta"):
            if getattr(self, name).shape[0] != k:
                raise ValueError(f"{name} has {getattr(self, name).shape[0]} entries, alpha has {k}")
        self.num_learners = k
        codes = critic_codes(critic, k)
        self.critic = th.as_tensor(codes, device=self.device)
        # the non-TD critic steps computed at all (fixed at construction, so the compiled step stays valid)
        self._critics_present = tuple(sorted({int(c) for c in codes} - {0}))
        obs_space, act_space = paper_spaces(self.spec.env_params)
        policy_kwargs = dict(self.spec.policy_kwargs)
        self.policy = I2NACPolicy(obs_space, act_space, fourier_order=self.spec.fourier_order, **policy_kwargs)
        self.policy.value_basis.to(self.device, self.dtype)
        self.generator = th.Generator(device=self.device)
        self.generator.manual_seed(int(seed))

        n_params, n_features = self.policy.num_params, self.policy.value_basis.num_features
        self.theta = self.policy.initial_theta((k,), generator=self.generator, device=self.device)
        self.w = th.zeros(k, n_params, **real)
        self.v = th.zeros(k, n_features, **real)
        self.e = th.zeros(k, n_params, **real)
        self.z = th.zeros(k, n_features, **real)
        self.q = th.zeros(k, **real)
        self.qdot = th.zeros(k, **real)
        self.episode = 0
        # learners still computed: all K, until compact() drops frozen ones (members = their original indices)
        self.stream_size = k
        self.members = th.arange(k, device=self.device)
        self._final_episode = th.full((k,), -1, dtype=th.int64, device=self.device)
        self._final_quantity = th.full((k,), -1, dtype=th.int64, device=self.device)
        self.active = th.ones(k, dtype=th.bool, device=self.device)
        self.diverged_episode = th.full((k,), -1, dtype=th.int64, device=self.device)
        self.diverged_quantity = th.full((k,), -1, dtype=th.int64, device=self.device)
        self._phi = th.zeros(k, n_features, **real)
        # dynamic shapes: one compiled graph serves every K, so compact() and the next shard's population do not
        # recompile (with static shapes a new K cost a recompilation, 10 s measured, and dynamo runs a function
        # eagerly once it has recompiled it recompile_limit = 8 times)
        self._transition = th.compile(self._transition_eager, dynamic=True) if compile else self._transition_eager

    # -----------------------------------------------------------------------------------------------------

    def reset_episode(self) -> None:
        """Start an episode: ``q0 ~ U[-pi, pi]``, ``qdot0 = 0``, traces zero."""
        # the stream is always drawn for all K learners, so that compact() does not change any result
        u = th.rand(self.stream_size, dtype=th.float64, generator=self.generator, device=self.device)[self.members]
        u = u.to(self.dtype)  # drawn in float64 in every precision: the same stream
        self.e = th.zeros_like(self.e)
        self.z = th.zeros_like(self.z)
        self.set_pendulum_state(*pendulum_reset(u))

    def set_pendulum_state(self, q: th.Tensor, qdot: th.Tensor) -> None:
        """Put the pendulums in state ``(q, qdot)`` (each (K,))."""
        self.q, self.qdot = q.to(self.dtype), qdot.to(self.dtype)
        # Fourier features of the current state; each step hands on those of the next state
        self._phi = self.policy.value_basis.features(th.stack([self.q, self.qdot], dim=-1))

    def step(self, noise: th.Tensor | None = None) -> th.Tensor:
        """One env step and one update of every active learner; returns the rewards (K,).

        ``noise``: the standard-normal action noise (K, 1); drawn from the population's stream if omitted.
        """
        if noise is None:
            noise = th.randn(self.stream_size, 1, dtype=th.float64, generator=self.generator, device=self.device)
            noise = noise[self.members]
        noise = noise.to(self.dtype)
        warm = th.as_tensor(1.0 if self.episode >= self.spec.warmup_episodes else 0.0, dtype=th.float64)
        episode = th.as_tensor(self.episode, dtype=th.int64)
        state = (self.theta, self.w, self.v, self.e, self.z, self.q, self.qdot, self._phi)
        book = (self.active, self.diverged_episode, self.diverged_quantity)
        new_state, new_book, reward = self._transition(
            state, book, noise, warm.to(self.device), episode.to(self.device)
        )
        self.theta, self.w, self.v, self.e, self.z, self.q, self.qdot, self._phi = new_state
        self.active, self.diverged_episode, self.diverged_quantity = new_book
        return reward

    def _transition_eager(self, state: tuple, book: tuple, noise: th.Tensor, warm: th.Tensor, episode: th.Tensor):
        """The step as a pure function of tensors (what ``torch.compile`` fuses when ``compile=True``)."""
        spec = self.spec
        theta, w, v, e, z, q, qdot, phi = state
        active, diverged_episode, diverged_quantity = book
        obs = th.stack([q, qdot], dim=-1)
        action, psi, _ = self.policy.sample_and_psi(theta.to(self.dtype), obs, noise)  # no-op in float64
        q_next, qdot_next, reward = pendulum_step(q, qdot, action[..., 0], spec.env_params)
        phi_next = self.policy.value_basis.features(th.stack([q_next, qdot_next], dim=-1))
        # never terminated: time-limit truncation bootstraps from the true next state
        delta = U.td_error(reward, U.dot(phi_next, v), U.dot(phi, v), spec.gamma, 1.0)
        z = U.trace_update(z, phi, spec.gamma, spec.trace_lambda)
        e = U.trace_update(e, psi, spec.gamma, spec.trace_lambda)
        # the critic step: TD(lambda)'s with each learner's step size (alpha_v for "td"; updates.py's scales)
        scale = self.alpha_v
        for code in self._critics_present:
            scale = th.where(self.critic == code, U.critic_step_scale(CRITICS[code], z, phi, self.alpha_v), scale)
        v_new = U.td_lambda_update(v, z, delta, scale)
        w_new = U.npg_update(w, e, psi, delta, self.alpha, self.beta)
        theta_new = theta + (warm * self.alpha_theta)[:, None] * w_new.to(th.float64)  # theta: float64 always

        # divergence: freeze the learner before the offending update; record the first quantity (QUANTITIES order)
        bad = th.stack([U.diverged(x, spec.divergence_threshold) for x in (w_new, theta_new, v_new)], dim=-1)
        newly = active & bad.any(-1)
        diverged_episode = th.where(newly, episode, diverged_episode)
        diverged_quantity = th.where(newly, bad.to(th.int64).argmax(-1), diverged_quantity)
        active = active & ~newly
        keep = active[:, None]
        new_state = (
            th.where(keep, theta_new, theta),
            th.where(keep, w_new, w),
            th.where(keep, v_new, v),
            e,
            z,
            q_next,
            qdot_next,
            phi_next,
        )
        return new_state, (active, diverged_episode, diverged_quantity), reward

    def run_episode(self) -> th.Tensor:
        """Run one episode; returns every learner's average reward per step, shape (K,) of the original
        population (nan for frozen learners)."""
        self.reset_episode()
        total = th.zeros(self.num_learners, dtype=th.float64, device=self.device)
        for _ in range(self.spec.episode_steps):
            total += self.step()
        # a learner frozen during this episode has no reward for it
        result = th.full((self.stream_size,), th.nan, dtype=th.float64, device=self.device)
        result[self.members] = th.where(self.active, total / self.spec.episode_steps, th.nan)
        self.episode += 1
        return result

    def compact(self) -> None:
        """Stop computing frozen learners: keep only the active ones in every per-learner tensor.

        Results do not change (the random stream is still drawn for all K learners and indexed); the
        bookkeeping of the dropped learners is kept for :meth:`divergence_record`.
        """
        keep = self.active
        self._final_episode[self.members] = self.diverged_episode
        self._final_quantity[self.members] = self.diverged_quantity
        for name in self.LEARNER_TENSORS:
            setattr(self, name, getattr(self, name)[keep])
        self.num_learners = int(self.members.shape[0])

    #: the tensors with one row per computed learner (what compact() shrinks)
    LEARNER_TENSORS = (
        "alpha", "alpha_v", "alpha_theta", "beta", "critic", "theta", "w", "v", "e", "z", "q", "qdot", "_phi",
        "members", "active", "diverged_episode", "diverged_quantity",
    )  # fmt: skip
    #: every tensor the population's future depends on (what :meth:`state_dict` saves); the last two have one
    #: row per original learner
    STATE_TENSORS = LEARNER_TENSORS + ("_final_episode", "_final_quantity")

    def state_dict(self) -> dict[str, np.ndarray]:
        """Everything the population's future depends on, as numpy arrays: its tensors, the episode counter
        and the random stream's state. :meth:`load_state_dict` on a population built with the same arguments
        continues bit for bit where this one stands (the checkpoints of :func:`~sb3_i2nac.sweep.run.run_shard`).
        """
        state = {name: getattr(self, name).cpu().numpy().copy() for name in self.STATE_TENSORS}
        state["episode"] = np.array(self.episode, dtype=np.int64)
        state["stream_size"] = np.array(self.stream_size, dtype=np.int64)
        state["generator"] = self.generator.get_state().numpy().copy()
        return state

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore :meth:`state_dict`'s output; raises ``ValueError`` if it is not this population's."""
        missing = sorted((set(self.STATE_TENSORS) | {"episode", "stream_size", "generator"}) - set(state))
        if missing:
            raise ValueError(f"population state lacks {missing}")
        if int(state["stream_size"]) != self.stream_size:
            raise ValueError(f"population state has {int(state['stream_size'])} learners, this one {self.stream_size}")
        members = int(np.asarray(state["members"]).shape[0])
        for name in self.STATE_TENSORS:
            old, new = getattr(self, name), th.as_tensor(np.asarray(state[name]))
            rows = members if name in self.LEARNER_TENSORS else self.stream_size
            if new.dtype != old.dtype or tuple(new.shape) != (rows, *old.shape[1:]):
                raise ValueError(
                    f"population state: {name} has {new.dtype} {tuple(new.shape)}, expected "
                    f"{old.dtype} {(rows, *old.shape[1:])}"
                )
        for name in self.STATE_TENSORS:
            setattr(self, name, th.as_tensor(np.asarray(state[name])).to(self.device))
        self.episode = int(state["episode"])
        self.num_learners = members
        self.generator.set_state(th.as_tensor(np.asarray(state["generator"])))

    def divergence_record(self) -> tuple[th.Tensor, th.Tensor]:
        """``(diverged_episode, diverged_quantity)`` of all K original learners (-1: did not diverge)."""
        episode, quantity = self._final_episode.clone(), self._final_quantity.clone()
        episode[self.members] = self.diverged_episode
        quantity[self.members] = self.diverged_quantity
        return episode, quantity
