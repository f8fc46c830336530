"""The population engine: K independent I2NAC/NTD learners on K paper pendulums.

Every quantity carries a leading learner axis ``K`` (PureJaxRL style): parameters ``theta`` (K, P),
NPG estimates ``w`` (K, P), critic weights ``v`` (K, F), traces ``e`` (K, P) and ``z`` (K, F), pendulum
states ``q``, ``qdot`` (K,), and per-learner hyperparameters ``alpha``, ``alpha_v``, ``alpha_theta``,
``beta`` (K,), ``critic`` (K,), the critic step's code (index into :data:`CRITICS`), and ``keys`` (K,), the
learner's random stream.

No equation is written here: a call of :func:`sb3_i2nac.sweep.engine_kernels.population_run` steps every learner for a
whole episode (``prange`` over learners), each through the same :func:`~sb3_i2nac.kernels.learner_step`,
policy kernel, Fourier kernel and :func:`envs.pendulum.pendulum_transition` as the SB3 driver.

Random numbers: learner ``i`` draws its initial parameters, its episode starts and its action noise from its
own counter-based stream ``keys[i]``, so its run is the same whatever else runs beside it (K, shard, thread
count). The grid keys a run by its step sizes (alpha, alpha_v, alpha_theta) and repetition, not by its
algorithm: NTD and every I2NAC variant of the same step sizes start from the same theta0 and see the same
initial states and noise (a paired comparison).

Divergence, as the paper counts it: when a learner's ``w``, ``theta`` or ``v`` would become non-finite or
exceed ``divergence_threshold``, the update is not applied, the learner is frozen from then on (its
parameters stop changing and its rewards are no longer recorded), and the episode and the quantity are
recorded.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from envs.pendulum import pendulum_spaces
from sb3_i2nac.config import CRITICS, DEFAULTS, POLICY_STEPS
from sb3_i2nac.kernels import plain
from sb3_i2nac.policies import I2NACPolicy
from sb3_i2nac.sweep.engine_kernels import (
    LearnerRows,
    PendulumBasis,
    PendulumNet,
    PopulationState,
    PopulationStatus,
    SharedSettings,
    population_run,
)
from sb3_i2nac.sweep.records import QUANTITIES, divergence_record_of, learner_key
from sb3_i2nac.sweep.spec import LearnerSpec

__all__ = ["CRITICS", "QUANTITIES", "LearnerSpec", "Population", "critic_codes", "divergence_record_of", "learner_key"]


def critic_codes(critic: Any, k: int) -> np.ndarray:
    """Per-learner critic codes (int64, shape (K,)) from one name, or K names or codes (see :data:`CRITICS`)."""
    if isinstance(critic, str):
        critic = [critic] * k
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


class Population:
    """K learners on K pendulums, stepped by the compiled engine kernel.

    :param alpha: NPG step size per learner, shape (K,)
    :param alpha_v: critic step size per learner, shape (K,)
    :param alpha_theta: policy step size per learner, shape (K,) (with ``spec.alpha_theta_growth``: at episode 0,
        ramped from there by :meth:`~sb3_i2nac.sweep.spec.LearnerSpec.alpha_theta_at`)
    :param beta: implicit regulariser per learner, shape (K,); 0 is NTD (eq. 6)
    :param spec: the shared settings
    :param seed: without ``keys``: learner ``i``'s key is :func:`learner_key` ``(seed, i)``
    :param critic: the critic step per learner: a name of :data:`CRITICS` for all, or K names or codes
    :param keys: the learners' random-stream keys (uint64, shape (K,)); the grid's are
        :meth:`~sb3_i2nac.sweep.grid.Grid.run_keys`
    """

    def __init__(
        self,
        alpha: Any,
        alpha_v: Any,
        alpha_theta: Any,
        beta: Any,
        spec: LearnerSpec | None = None,
        seed: int = 0,
        critic: Any = "td",
        keys: Any = None,
    ) -> None:
        self.spec = spec or LearnerSpec()
        self.alpha = np.array(alpha, dtype=np.float64).reshape(-1)
        k = self.alpha.shape[0]
        self.alpha_v = np.array(alpha_v, dtype=np.float64).reshape(-1)
        self.alpha_theta = np.array(alpha_theta, dtype=np.float64).reshape(-1)
        self.beta = np.array(beta, dtype=np.float64).reshape(-1)
        for name in ("alpha_v", "alpha_theta", "beta"):
            if getattr(self, name).shape[0] != k:
                raise ValueError(f"{name} has {getattr(self, name).shape[0]} entries, alpha has {k}")
        if keys is None:
            keys = [learner_key(int(seed), i) for i in range(k)]
        self.keys = np.array(keys, dtype=np.uint64).reshape(-1)
        if self.keys.shape[0] != k:
            raise ValueError(f"keys has {self.keys.shape[0]} entries, alpha has {k}")
        self.num_learners = k
        self.critic = critic_codes(critic, k)
        obs_space, act_space = pendulum_spaces(self.spec.env_params, np.float64)
        self.policy = I2NACPolicy(
            obs_space, act_space, fourier_order=self.spec.fourier_order, **dict(self.spec.policy_kwargs)
        )
        if self.policy.is_discrete or self.policy.action_dim != 1:
            raise ValueError("the population engine runs the paper's pendulum: one Gaussian action")

        n_params, n_features = self.policy.num_params, self.policy.value_basis.num_features
        self.theta = np.asarray(self.policy.initial_theta(self.keys).numpy(), dtype=np.float64)
        self.w = np.zeros((k, n_params))
        self.v = np.zeros((k, n_features))
        self.e = np.zeros((k, n_params))
        self.z = np.zeros((k, n_features))
        self.q = np.zeros(k)
        self.qdot = np.zeros(k)
        self._phi = np.zeros((k, n_features))
        self.fisher = np.zeros((k, 2))  # the "kl" policy step's running w^T F w: [mean, weight]
        self.episode = 0
        self.steps_in_episode = 0  # noise counter = episode * episode_steps + steps_in_episode
        # learners still computed: all K, until compact() drops frozen ones (members = their original indices)
        self.stream_size = k
        self.members = np.arange(k)
        self._final_episode = np.full(k, -1, dtype=np.int64)
        self._final_quantity = np.full(k, -1, dtype=np.int64)
        self.active = np.ones(k, dtype=np.bool_)
        self.diverged_episode = np.full(k, -1, dtype=np.int64)
        self.diverged_quantity = np.full(k, -1, dtype=np.int64)
        basis = self.policy.value_basis.arrays()
        net = self.policy.kernel_args()
        self._shared = plain(SharedSettings(
            gamma=self.spec.gamma,
            lam=self.spec.trace_lambda,
            threshold=self.spec.divergence_threshold,
            policy_step=POLICY_STEPS.index(self.spec.policy_step),
            fisher_rate=self.spec.fisher_rate,
            critic_kappa=DEFAULTS["critic_kappa"],  # ObGD's kappas and the kl step's damping: the defaults here
            fisher_damping=DEFAULTS["fisher_damping"],
            policy_kappa=DEFAULTS["policy_kappa"],
        ))  # fmt: skip
        self._net = plain(PendulumNet(net.sizes, net.activation, net.sigma0, net.angle_dims, net.other_dims))
        self._basis = plain(PendulumBasis(basis["coefficients"], basis["low"], basis["inv_width"]))
        self._env_constants = np.array(self.spec.env_params.constants())

    # -----------------------------------------------------------------------------------------------------

    def _run(self, n_steps: int, reset: bool) -> np.ndarray:
        """``n_steps`` steps of every active learner (after an episode start if ``reset``): summed rewards."""
        reward_sum = np.zeros(self.num_learners)
        warm = self.episode >= self.spec.warmup_episodes
        counter = self.episode * self.spec.episode_steps + (0 if reset else self.steps_in_episode)
        state = PopulationState(self.theta, self.w, self.v, self.e, self.z, self.q, self.qdot, self._phi, self.fisher)
        rows = LearnerRows(self.alpha, self.alpha_v, self.spec.alpha_theta_at(self.alpha_theta, self.episode),
                           self.beta, self.critic, self.keys)  # fmt: skip
        status = PopulationStatus(self.active, self.diverged_episode, self.diverged_quantity, reward_sum)
        population_run(n_steps, reset, self.episode, counter, warm, plain(state), plain(rows), plain(status),
                       self._shared, self._net, self._basis, self._env_constants)  # fmt: skip
        self.steps_in_episode = n_steps if reset else self.steps_in_episode + n_steps
        return reward_sum

    def reset_episode(self) -> None:
        """Start episode :attr:`episode`: ``q0 = pi (2u - 1)`` with ``u`` from each learner's stream, ``qdot0 = 0``,
        traces zero. Step by step, an episode is ``reset_episode()``, :meth:`step` until ``episode_steps``
        steps are done, :meth:`end_episode` — exactly what :meth:`run_episode` does in one call."""
        self._run(0, True)

    def step(self, n_steps: int = 1) -> np.ndarray:
        """``n_steps`` env steps and updates of every active learner within the current episode (started by
        :meth:`reset_episode`); returns the summed rewards (K,): 0 for a learner frozen before these steps, the
        sum up to its last applied step for one frozen during them (check :attr:`active`)."""
        if self.steps_in_episode + n_steps > self.spec.episode_steps:
            raise ValueError(
                f"step({n_steps}) would pass the episode's end ({self.steps_in_episode} of "
                f"{self.spec.episode_steps} steps done): end_episode() and reset_episode() first"
            )
        return self._run(n_steps, False)

    def end_episode(self) -> None:
        """Close the current episode: the episode counter advances (the next episode's warm-up test and random
        numbers follow it)."""
        self.episode += 1
        self.steps_in_episode = 0

    def run_episode(self) -> np.ndarray:
        """Run one episode in one kernel call; returns every learner's average reward per step, shape (K,) of
        the original population (nan for frozen learners)."""
        total = self._run(self.spec.episode_steps, True)
        # a learner frozen during this episode has no reward for it
        result = np.full(self.stream_size, np.nan)
        result[self.members] = np.where(self.active, total / self.spec.episode_steps, np.nan)
        self.end_episode()
        return result

    def compact(self) -> None:
        """Stop carrying frozen learners: keep only the active ones in every per-learner array.

        Results do not change (each learner has its own random stream); the bookkeeping of the dropped
        learners is kept for :meth:`divergence_record`.
        """
        keep = self.active
        self._final_episode[self.members] = self.diverged_episode
        self._final_quantity[self.members] = self.diverged_quantity
        for name in self.LEARNER_ARRAYS:
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[keep]))
        self.num_learners = int(self.members.shape[0])

    #: the arrays with one row per computed learner (what compact() shrinks)
    LEARNER_ARRAYS = (
        "alpha", "alpha_v", "alpha_theta", "beta", "critic", "keys", "theta", "w", "v", "e", "z", "q", "qdot",
        "_phi", "fisher", "members", "active", "diverged_episode", "diverged_quantity",
    )  # fmt: skip
    #: every array the population's future depends on (what :meth:`state_dict` saves); the last two have one
    #: row per original learner
    STATE_ARRAYS = LEARNER_ARRAYS + ("_final_episode", "_final_quantity")

    def state_dict(self) -> dict[str, np.ndarray]:
        """Everything the population's future depends on, as numpy arrays: its arrays and counters.
        :meth:`load_state_dict` on a population built with the same arguments continues bit for bit where
        this one stands (the checkpoints of :func:`~sb3_i2nac.sweep.shard.run_shard`)."""
        state = {name: getattr(self, name).copy() for name in self.STATE_ARRAYS}
        state["episode"] = np.array(self.episode, dtype=np.int64)
        state["steps_in_episode"] = np.array(self.steps_in_episode, dtype=np.int64)
        state["stream_size"] = np.array(self.stream_size, dtype=np.int64)
        return state

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore :meth:`state_dict`'s output; raises ``ValueError`` if it is not this population's."""
        missing = sorted((set(self.STATE_ARRAYS) | {"episode", "steps_in_episode", "stream_size"}) - set(state))
        if missing:
            raise ValueError(f"population state lacks {missing}")
        if int(state["stream_size"]) != self.stream_size:
            raise ValueError(f"population state has {int(state['stream_size'])} learners, this one {self.stream_size}")
        members = int(np.asarray(state["members"]).shape[0])
        for name in self.STATE_ARRAYS:
            old, new = getattr(self, name), np.asarray(state[name])
            rows = members if name in self.LEARNER_ARRAYS else self.stream_size
            if new.dtype != old.dtype or tuple(new.shape) != (rows, *old.shape[1:]):
                raise ValueError(
                    f"population state: {name} has {new.dtype} {tuple(new.shape)}, expected "
                    f"{old.dtype} {(rows, *old.shape[1:])}"
                )
        for name in self.STATE_ARRAYS:
            setattr(self, name, np.array(state[name]))
        self.episode = int(state["episode"])
        self.steps_in_episode = int(state["steps_in_episode"])
        self.num_learners = members

    def continue_from(
        self,
        episodes: int,
        diverged_episode: np.ndarray,
        diverged_quantity: np.ndarray,
        theta: np.ndarray,
        w: np.ndarray,
        v: np.ndarray,
    ) -> None:
        """Stand where a finished run of ``episodes`` episodes of these learners stopped, from what a store
        keeps of it: each learner's divergence record and final ``theta``, ``w``, ``v`` (rows of a diverged
        learner are ignored: it stays frozen). At an episode boundary nothing else carries over (traces,
        pendulum state and features start afresh with each episode; the random streams are counter-based), so
        the next :meth:`run_episode` continues bit for bit as if the run had never stopped."""
        k = self.stream_size
        diverged_episode = np.asarray(diverged_episode, dtype=np.int64).reshape(-1)
        if self.episode != 0 or self.num_learners != k:
            raise ValueError("continue_from needs a fresh population")
        if self.spec.policy_step == "kl":
            raise ValueError(
                f"continue_from: the {self.spec.policy_step!r} policy step's running w^T F w is not in a store's "
                "final state, so its runs cannot be continued bit for bit"
            )
        if diverged_episode.shape[0] != k or not 0 < int(episodes):
            raise ValueError(
                f"continue_from: {diverged_episode.shape[0]} records for {k} learners, episodes {episodes}"
            )
        active = diverged_episode < 0
        for name, value in (("theta", theta), ("w", w), ("v", v)):
            value = np.asarray(value, dtype=np.float64)
            if value.shape != getattr(self, name).shape:
                raise ValueError(f"continue_from: {name} has shape {value.shape}, expected {getattr(self, name).shape}")
            if not np.isfinite(value[active]).all():
                raise ValueError(f"continue_from: a learner that did not diverge has a non-finite {name}")
            getattr(self, name)[active] = value[active]
        self.active[:] = active
        self.diverged_episode[:] = diverged_episode
        self.diverged_quantity[:] = np.asarray(diverged_quantity, dtype=np.int64).reshape(-1)
        self.episode = int(episodes)
        self.steps_in_episode = 0

    def to_model(self, learner: int, env: Any = None, **kwargs: Any) -> Any:
        """Learner ``learner`` (an index of the original population) as an ordinary SB3 model holding its state:
        :func:`sb3_i2nac.convert.to_model`, which documents ``env`` and ``kwargs``."""
        from sb3_i2nac.convert import to_model

        return to_model(self, learner, env, **kwargs)

    def divergence_record(self) -> tuple[np.ndarray, np.ndarray]:
        """``(diverged_episode, diverged_quantity)`` of all K original learners (-1: did not diverge)."""
        return divergence_record_of({name: getattr(self, name) for name in _RECORD_ARRAYS})


#: the arrays of a population's state that its divergence record is made of
_RECORD_ARRAYS = ("_final_episode", "_final_quantity", "members", "diverged_episode", "diverged_quantity")
