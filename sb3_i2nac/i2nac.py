"""I2NAC and INAC (NTD) as Stable-Baselines3 on-policy algorithms.

Paper: "Implicit Incremental Natural Actor Critic" (I2NAC). Unlike A2C/PPO, nothing is learned from a
rollout buffer: every environment step does, in the rollout loop (see :meth:`I2NAC.collect_rollouts`),

1. the critic: ``delta = r + gamma (1 - terminated) V(s') - V(s)``, ``z = gamma lambda z + phi(s)``,
   ``v += alpha_v delta z`` (TD(lambda) over a Fourier basis; ``critic="implicit"`` or ``"normalized"``
   rescale that step, see :data:`sb3_i2nac.updates.CRITICS`);
2. the actor trace ``e = gamma lambda e + psi`` with ``psi = grad_theta log pi(a|s)``;
3. the NPG estimate: eq. (9) (I2NAC, ``beta > 0``) or eq. (6) (INAC/NTD, ``beta = 0``);
4. after ``warmup_episodes`` completed episodes, the policy: ``theta += alpha_theta w``.

All four happen in ONE compiled call per env step, :func:`sb3_i2nac.i2nac_kernels.sb3_update` over
:func:`sb3_i2nac.kernels.learner_step`, the learner step the population engine runs too (the action and
``psi`` come from :func:`sb3_i2nac.i2nac_kernels.sb3_act`). ``n_steps`` only sets how often logs are written.
"""

from __future__ import annotations

import math
import sys
import warnings
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.vec_env import VecEnv

from sb3_i2nac import config as C
from sb3_i2nac import i2nac_kernels as D
from sb3_i2nac import kernels as K
from sb3_i2nac import updates as U
from sb3_i2nac.config import DEFAULTS
from sb3_i2nac.policies import I2NACPolicy, check_spaces
from sb3_i2nac.sweep.spec import SHARED_KWARGS, LearnerSpec

SelfI2NAC = TypeVar("SelfI2NAC", bound="I2NAC")


class _StepBuffers:
    """The scratch arrays of the SB3 driver's two kernel calls for ``n_envs`` rows."""

    def __init__(self, policy: I2NACPolicy, n_envs: int) -> None:
        n_params, n_features, obs_dim = policy.num_params, policy.value_basis.num_features, policy.obs_dim
        n_v = policy.num_critic_params
        per_row = 1 if policy.is_discrete else policy.action_dim
        order = int(policy.value_basis.order)
        self.n_envs = n_envs
        self.acts = np.empty(policy.layout.acts_size)
        self.grad, self.grad_next = np.empty(max(policy.layout.sizes)), np.empty(max(policy.layout.sizes))
        self.noise = np.empty(per_row)
        self.action, self.env_action = np.empty((n_envs, per_row)), np.empty((n_envs, per_row))
        self.psi = np.empty((n_envs, n_params))
        self.x01, self.cos_table, self.sin_table = (
            np.empty(obs_dim),
            np.empty((obs_dim, order + 1)),
            np.empty((obs_dim, order + 1)),
        )
        # the Fourier features of s and s' (left at 0 with a critic network on the observation: it needs none)
        self.phi, self.phi_next = np.zeros((n_envs, n_features)), np.zeros((n_envs, n_features))
        self.e_new, self.z_new = np.empty((n_envs, n_params)), np.empty((n_envs, n_v))
        self.w_new, self.v_new, self.theta_new = np.empty(n_params), np.empty(n_v), np.empty(n_params)
        critic_sizes = (1,) if policy.critic_layout is None else policy.critic_layout.sizes  # grad_v: phi if linear
        critic_acts = 1 if policy.critic_layout is None else policy.critic_layout.acts_size
        critic_scratch = D.CriticScratch(
            x=np.empty(critic_sizes[0]), acts=np.empty(critic_acts), grad=np.empty(max(critic_sizes)),
            grad_next=np.empty(max(critic_sizes)), grad_v=np.empty((n_envs, n_v)), value=np.empty(n_envs),
            value_next=np.empty(n_envs),
        )  # fmt: skip
        self.stats = np.zeros(6)  # sums of delta, delta^2, eta, critic step size; a diverged norm; policy step
        self.nonterminal = np.ones(n_envs)
        self.delta = np.empty(n_envs)  # the step's TD errors
        self.neg_logp, self.rewards = np.empty(n_envs), np.empty(n_envs)  # -log pi(a|s); the learner's rewards
        if policy.is_discrete:
            bounds = D.ActionBounds(*(np.zeros(1),) * 4)
        else:
            bounds = D.ActionBounds(policy._action_center, policy._action_half_range, policy._action_low,
                                    policy._action_high)  # fmt: skip
        # the kernels' views of the policy (its parameters are updated in place, so the views stay valid)
        self.policy = policy
        self.theta = policy.theta.detach().numpy()
        self.v = policy.value_weights.detach().numpy()
        # the kernels' records that stay fixed, as the calls take them (built once: K.plain)
        self.basis = K.plain(D.ValueBasis(*policy.value_basis._kernel_args(), policy.tracks_observations))
        self.act_records = K.plain((
            policy.kernel_args(), bounds, D.ActOutput(self.action, self.env_action, self.psi, self.neg_logp),
            D.ActScratch(self.acts, self.grad, self.grad_next, self.noise),
        ))  # fmt: skip
        self.critic_net = K.plain(policy.critic_kernel_args())
        self.scratch = K.plain(D.UpdateScratch(
            x01=self.x01, cos_table=self.cos_table, sin_table=self.sin_table, phi=self.phi, phi_next=self.phi_next,
            critic=critic_scratch, step=(self.e_new, self.z_new, self.w_new, self.v_new, self.theta_new),
            deltas=self.delta, stats=self.stats,
        ))  # fmt: skip

    @property
    def clipped_actions(self) -> np.ndarray:
        """What the envs take: the bounded Box action, or the Discrete index."""
        return self.env_action[:, 0].astype(np.int64) if self.policy.is_discrete else self.env_action


class I2NAC(OnPolicyAlgorithm):
    """Implicit Incremental Natural Actor Critic (I2NAC), paper sections 3 and 5.

    Symbols: ``learning_rate`` = alpha_theta, ``npg_learning_rate`` = alpha, ``critic_learning_rate`` =
    alpha_v, ``beta`` = beta, ``gamma`` = gamma, ``trace_lambda`` = lambda.

    :param policy: "MlpPolicy" (the paper's network, see :class:`sb3_i2nac.policies.I2NACPolicy`) or a class
    :param env: the environment (or its registered id)
    :param learning_rate: alpha_theta, the policy step size ``theta += alpha_theta w``; a float or an SB3
        schedule of the remaining progress (read once every ``n_steps`` steps)
    :param npg_learning_rate: alpha, the step size of the NPG estimate ``w`` (eqs. 6-9)
    :param critic_learning_rate: alpha_v, the TD(lambda) step size of the critic weights ``v``
    :param critic: the critic's step: "td" (TD(lambda), ``v += alpha_v delta z``), "implicit" (implicit
        TD(lambda), :func:`sb3_i2nac.updates.implicit_td_lambda_update`: step ``alpha_v / max(1, 1 + alpha_v
        phi^T z)``), "normalized" (:func:`sb3_i2nac.updates.normalized_td_lambda_update`: step
        ``alpha_v / (1 + alpha_v ||z||^2)``) or "obgd" (ObGD's step, :func:`sb3_i2nac.updates.obgd_scale`:
        ``alpha_v / max(1, alpha_v critic_kappa max(|delta|, 1) ||z||_1)``); with a critic network ``phi`` is
        the gradient of ``V(s)`` and ``z`` its trace over all the network's weights
    :param beta: beta >= 0, the implicit regulariser of eq. (7); Theorem 1 bounds the update for beta >= alpha.
        ``beta = 0`` is the explicit NTD update (that is :class:`INAC`)
    :param gamma: discount factor gamma in [0, 1] (paper: 0.98)
    :param trace_lambda: trace decay lambda in [0, 1] (paper: 0.9), for both the critic and the actor trace
    :param warmup_episodes: completed episodes before the first policy update (paper: 100); ``w`` and ``v``
        learn from the start
    :param fourier_order: order of the critic's Fourier basis (paper: 7)
    :param divergence_threshold: learning stops with :class:`sb3_i2nac.DivergenceError` when ``||w||``,
        ``||theta||`` or ``||v||`` (L2) is non-finite or exceeds this
    :param policy_step: "natural" (the paper: ``theta += learning_rate w``), "kl" (the step bounded in KL:
        ``theta += learning_rate w / sqrt(w^T F w)``, with ``w^T F w = E[(psi^T w)^2]`` a running estimate, so
        ``learning_rate`` is the RMS change of ``log pi(a|s)`` per step, whatever the scale of ``w``) or "obgd"
        (Stream AC(lambda)'s actor, a vanilla, not natural, step along the trace: ``theta += s delta e``, ``s =
        learning_rate / max(1, learning_rate policy_kappa max(|delta|, 1) ||e||_1)``)
    :param fisher_rate: the rate of the "kl" step's running ``w^T F w``, in (0, 1]
    :param critic_kappa: kappa > 0 of the "obgd" critic step
    :param policy_kappa: kappa > 0 of the "obgd" policy step
    :param fisher_damping: mu >= 0 of the "kl" policy step, ``theta += learning_rate w / sqrt(w^T F w + mu
        ||w||^2)``: where the Fisher matrix is nearly singular along ``w`` (saturated units), the parameter step
        stays below ``learning_rate / sqrt(mu)``
    :param ent_coef: c >= 0 of the entropy bonus: the learner's reward is ``r - c log pi(a|s)`` (after any
        scaling), the maximum-entropy objective, whose compatible regression then carries the entropy's own
        gradient (docs/math.md); 0 (the paper) is off
    :param scale_rewards: divide each reward by the running standard deviation of the discounted return
        (``u = gamma u (1 - terminated) + r``; as gymnasium's ``NormalizeReward``), learned with the model and
        saved; the episode returns SB3 logs stay the env's
    :param n_steps: environment steps per env between two log dumps (no batch is collected). As in SB3's
        on-policy algorithms, ``learn(total_timesteps)`` runs whole rounds of ``n_steps`` steps per env: it
        stops at the first multiple of ``n_steps * n_envs`` at or beyond ``total_timesteps``
    :param stats_window_size: episodes averaged in ``rollout/ep_rew_mean``
    :param tensorboard_log: TensorBoard log folder (None: no TensorBoard)
    :param monitor_wrapper: wrap a created env in SB3's Monitor
    :param policy_kwargs: policy options (``net_arch``, ``activation_fn``, ``sigma0``, ``angle_dims``, ...)
    :param verbose: 0 none, 1 info, 2 debug
    :param seed: seed of the networks' initialisation, the action noise and the envs
    :param device: accepted for SB3 compatibility; the per-step updates of these small networks run on the
        CPU (latency-bound), so another device is replaced by "cpu" with a warning (the population engine,
        for many learners at once, runs on the CPU's cores too).
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MlpPolicy": I2NACPolicy}
    policy: I2NACPolicy

    def __init__(
        self,
        policy: str | type[I2NACPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = DEFAULTS["learning_rate"],
        npg_learning_rate: float = DEFAULTS["npg_learning_rate"],
        critic_learning_rate: float = DEFAULTS["critic_learning_rate"],
        beta: float = DEFAULTS["beta"],
        gamma: float = DEFAULTS["gamma"],
        trace_lambda: float = DEFAULTS["trace_lambda"],
        warmup_episodes: int = DEFAULTS["warmup_episodes"],
        fourier_order: int = DEFAULTS["fourier_order"],
        divergence_threshold: float = DEFAULTS["divergence_threshold"],
        n_steps: int = DEFAULTS["n_steps"],
        critic: str = DEFAULTS["critic"],
        policy_step: str = DEFAULTS["policy_step"],
        fisher_rate: float = DEFAULTS["fisher_rate"],
        scale_rewards: bool = DEFAULTS["scale_rewards"],
        critic_kappa: float = DEFAULTS["critic_kappa"],
        fisher_damping: float = DEFAULTS["fisher_damping"],
        policy_kappa: float = DEFAULTS["policy_kappa"],
        ent_coef: float = DEFAULTS["ent_coef"],
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        monitor_wrapper: bool = True,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "cpu",
        _init_setup_model: bool = True,
    ) -> None:
        # validate before any env is built: a bad argument fails here, not as a NaN later
        if not callable(learning_rate):
            learning_rate = C.nonnegative("learning_rate", learning_rate)
        else:
            C.nonnegative("learning_rate (schedule value at progress 1)", learning_rate(1.0))
        npg_learning_rate = C.nonnegative("npg_learning_rate", npg_learning_rate)
        critic_learning_rate = C.nonnegative("critic_learning_rate", critic_learning_rate)
        beta = C.nonnegative("beta", beta)
        # the settings a population shares (spec.SHARED_KWARGS, one list), checked by the dataclass the engine takes
        given = locals()
        shared = LearnerSpec(**{name: given[name] for name in SHARED_KWARGS})
        gamma, trace_lambda, threshold = shared.gamma, shared.trace_lambda, shared.divergence_threshold
        warmup_episodes, fourier_order = shared.warmup_episodes, shared.fourier_order
        n_steps = C.count("n_steps", n_steps, 1)
        critic = C.critic_name(critic)
        if 0 < beta < npg_learning_rate:
            warnings.warn(
                f"beta={beta} < npg_learning_rate={npg_learning_rate}: Theorem 1 bounds the implicit update "
                "only for beta >= alpha",
                UserWarning,
                stacklevel=2,
            )
        if policy_kwargs and "fourier_order" in policy_kwargs:
            raise ValueError("pass fourier_order to the algorithm, not in policy_kwargs")

        try:
            super().__init__(
                policy,
                env,
                learning_rate=learning_rate,
                n_steps=int(n_steps),
                gamma=gamma,
                gae_lambda=trace_lambda,
                ent_coef=C.nonnegative("ent_coef", ent_coef),
                vf_coef=0.0,
                max_grad_norm=0.0,
                use_sde=False,
                sde_sample_freq=-1,
                stats_window_size=stats_window_size,
                tensorboard_log=tensorboard_log,
                monitor_wrapper=monitor_wrapper,
                policy_kwargs=policy_kwargs,
                verbose=verbose,
                seed=seed,
                device=device,
                _init_setup_model=False,
            )
        except AssertionError as err:  # SB3's check of a Box action space's bounds, as a message naming it
            if "finite lower and upper bound" not in str(err):
                raise
            raise ValueError(
                f"{type(self).__name__} needs a Box action space with finite bounds (SB3's algorithms require "
                f"them), got {getattr(self, 'action_space', None)}: give the env's action space the bounds the "
                "task allows (e.g. gymnasium.wrappers.ClipAction over a bounded space)"
            ) from None
        if self.device.type != "cpu":
            warnings.warn(
                f"{type(self).__name__} runs its per-step updates on the CPU; device={device!r} is ignored "
                "(use the population engine sb3_i2nac.sweep for GPUs)",
                UserWarning,
                stacklevel=2,
            )
            self.device = th.device("cpu")
        self.npg_learning_rate = npg_learning_rate
        self.critic_learning_rate = critic_learning_rate
        self.beta = beta
        self.trace_lambda = trace_lambda
        self.warmup_episodes = int(warmup_episodes)
        self.fourier_order = int(fourier_order)
        self.divergence_threshold = threshold
        self.critic = critic
        self.policy_step, self.fisher_rate = shared.policy_step, shared.fisher_rate
        if not isinstance(scale_rewards, (bool, np.bool_)):
            raise ValueError(f"scale_rewards must be True or False, got {scale_rewards!r}")
        self.scale_rewards = bool(scale_rewards)
        self.critic_kappa = C.nonnegative("critic_kappa", critic_kappa)
        if not self.critic_kappa > 0:
            raise ValueError(f"critic_kappa must be > 0, got {critic_kappa!r}")
        self.policy_kappa = C.nonnegative("policy_kappa", policy_kappa)
        if not self.policy_kappa > 0:
            raise ValueError(f"policy_kappa must be > 0, got {policy_kappa!r}")
        self.fisher_damping = C.nonnegative("fisher_damping", fisher_damping)
        self.reward_scale_stats = np.zeros(3)  # running [count, mean, M2] of the discounted return u
        self.return_trace: np.ndarray | None = None  # u, one per env
        # learner state beyond the policy's parameters (theta, v and the Fourier normaliser live in the policy)
        self.npg_estimate: np.ndarray | None = None  # w
        self.fisher_estimate = np.zeros(2)  # the "kl" policy step's running w^T F w: [mean, weight]
        self.actor_trace: np.ndarray | None = None  # e, one row per env
        self.critic_trace: np.ndarray | None = None  # z, one row per env
        self.episodes_completed = 0
        # the action noise: a counter-based stream (sb3_i2nac.kernels) keyed by noise_key, at noise_counter
        self.noise_key: int | None = None
        self.noise_counter = 0
        self.rollout_buffer = None  # no batch is collected: every update happens per step
        if _init_setup_model:
            self._setup_model()

    # ---------------------------------------------------------------------------------------------------

    def _setup_model(self) -> None:
        """Build the policy and (unless restored by ``load``) zero the NPG estimate and the traces."""
        # SB3's load(path, **kwargs) sets attributes without the constructor: check them again here
        if not callable(self.learning_rate):
            self.learning_rate = C.nonnegative("learning_rate", self.learning_rate)
        for name in ("npg_learning_rate", "critic_learning_rate", "beta"):
            setattr(self, name, C.nonnegative(name, getattr(self, name)))
        for name in ("gamma", "trace_lambda"):
            setattr(self, name, C.unit_interval(name, getattr(self, name)))
        self.critic = C.critic_name(self.critic)
        self.policy_step = C.policy_step_name(self.policy_step)
        self.fisher_rate = C.rate("fisher_rate", self.fisher_rate)
        fisher = np.asarray(self.fisher_estimate, dtype=np.float64)
        if fisher.shape != (2,) or not (np.isfinite(fisher).all() and (fisher >= 0).all()):
            raise ValueError(f"fisher_estimate must be 2 finite numbers >= 0, got {fisher!r}")
        self.fisher_estimate = fisher.copy()
        self._setup_lr_schedule()
        self.set_random_seed(self.seed)
        check_spaces(self.observation_space, self.action_space)
        self.policy = self.policy_class(  # type: ignore[assignment]
            self.observation_space,
            self.action_space,
            self.lr_schedule,
            fourier_order=self.fourier_order,
            **self.policy_kwargs,
        ).to(self.device)
        n_params = self.policy.num_params
        if self.npg_estimate is None or self.npg_estimate.shape != (n_params,):
            self.npg_estimate = np.zeros(n_params)
        self._ensure_traces(self.n_envs)
        if self.noise_key is None:
            if "action_rng" in self.__dict__:  # the pre-release format kept a numpy Generator for the noise
                raise ValueError(
                    f"{type(self).__name__}: the file holds an action_rng, a pre-release format (before 0.1.0) that "
                    "this version does not read; retrain, or load it with the commit that wrote it"
                )
            self.noise_key = int(np.random.default_rng(self.seed).integers(0, 2**63 - 1))

    def _ensure_traces(self, n_envs: int) -> None:
        n_params, n_critic = self.policy.num_params, self.policy.num_critic_params
        if self.actor_trace is None or self.actor_trace.shape != (n_envs, n_params):
            self.actor_trace = np.zeros((n_envs, n_params))
        if self.critic_trace is None or self.critic_trace.shape != (n_envs, n_critic):
            self.critic_trace = np.zeros((n_envs, n_critic))
        if self.return_trace is None or self.return_trace.shape != (n_envs,):
            self.return_trace = np.zeros(n_envs)

    @staticmethod
    def _wrap_env(env: GymEnv, verbose: int = 0, monitor_wrapper: bool = True) -> VecEnv:
        """SB3's wrapping, after checking the spaces (so an unsupported space fails with our message)."""
        check_spaces(env.observation_space, env.action_space)
        return OnPolicyAlgorithm._wrap_env(env, verbose, monitor_wrapper)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_step_buffers"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy"], []

    @property
    def warmup_done(self) -> bool:
        """Whether the policy is being updated (``warmup_episodes`` episodes have completed)."""
        return self.episodes_completed >= self.warmup_episodes

    def _policy_step_size(self) -> float:
        """alpha_theta now: the ``learning_rate`` schedule at the current progress, checked at every value it
        gives (a schedule that turns negative or non-finite would silently switch the policy step off)."""
        progress = self._current_progress_remaining
        value = self.lr_schedule(progress)
        try:
            alpha_theta = float(value)
        except (TypeError, ValueError):
            alpha_theta = math.nan
        if not (math.isfinite(alpha_theta) and alpha_theta >= 0):
            raise ValueError(
                f"the learning_rate schedule gave {value!r} at progress_remaining {progress:.6g} (step "
                f"{self.num_timesteps}): a policy step size must be a finite number >= 0"
            )
        return alpha_theta

    def _policy_step_on(self, alpha_theta: float) -> bool:
        """Whether a step updates theta (``warm`` of the kernel): after the warm-up, with a positive step size."""
        return self.warmup_done and alpha_theta > 0

    # ---------------------------------------------------------------------------------------------------

    def collect_rollouts(
        self,
        env: VecEnv,
        callback: BaseCallback,
        rollout_buffer: Any,
        n_rollout_steps: int,
    ) -> bool:
        """Run ``n_rollout_steps`` env steps, doing the critic, trace, NPG and policy updates at each.

        With ``n_envs > 1`` the envs step in lockstep with shared ``theta``, ``w`` and ``v`` and their own
        traces; each env's update is computed from the same parameters and the updates are averaged, so a
        vectorised step is one update with a mini-batch of ``n_envs`` samples. The hyperparameters and the
        policy-step size are read once per rollout (as SB3's algorithms read theirs once per ``train``).
        """
        assert self._last_obs is not None, "No previous observation was provided"
        n_envs = env.num_envs
        buf = self._buffers(n_envs)
        alpha_theta = self._policy_step_size()
        args = self._update_args(buf, alpha_theta)
        obs = np.ascontiguousarray(self._last_obs, dtype=np.float64).reshape(n_envs, self.policy.obs_dim)
        self._check_obs(obs, "reset")
        nonterminal, psi, e, z = buf.nonterminal, buf.psi, self.actor_trace, self.critic_trace
        phi, phi_next, delta, action = buf.phi, buf.phi_next, buf.delta, buf.action  # callbacks' locals
        theta, v, w = self.policy.theta.detach().numpy(), self.policy.value_weights.detach().numpy(), self.npg_estimate
        obs_shape = (n_envs, self.policy.obs_dim)
        buf.stats[:] = 0.0
        nonterminal[:] = 1.0  # a row is set to 0 only for the step that ends its episode
        sum_std = 0.0
        starts = np.asarray(self._last_episode_starts, dtype=bool)  # traces restart with each episode
        warm = self._policy_step_on(alpha_theta)

        callback.on_rollout_start()
        n_steps = 0
        while n_steps < n_rollout_steps:
            sum_std += self._act_rows(obs, buf)
            new_obs, rewards, dones, infos = env.step(buf.clipped_actions)
            self.num_timesteps += n_envs
            new_obs64 = np.ascontiguousarray(new_obs, dtype=np.float64).reshape(obs_shape)
            rewards = np.ascontiguousarray(rewards, dtype=np.float64)

            # s_{t+1}: the true last observation where an episode ended (SB3's terminal_observation)
            next_obs = new_obs64
            ended = int(np.count_nonzero(dones))  # (a C count: several times cheaper than dones.any())
            if ended:
                next_obs = new_obs64.copy()
                for i in np.flatnonzero(dones):
                    if infos[i].get("terminal_observation") is not None:
                        next_obs[i] = np.asarray(infos[i]["terminal_observation"], dtype=np.float64).reshape(-1)
                    if not infos[i].get("TimeLimit.truncated", False):
                        nonterminal[i] = 0.0
            self._update_rows(obs, new_obs64, next_obs, rewards, starts, warm, buf, args)
            if ended:
                self.episodes_completed += ended
                warm = self._policy_step_on(alpha_theta)

            self._last_obs = new_obs  # type: ignore[assignment]
            self._last_episode_starts = starts = dones
            obs = new_obs64
            self._update_info_buffer(infos, dones)
            n_steps += 1
            callback.update_locals(locals())
            if not callback.on_step():
                return False
            if ended:
                nonterminal[:] = 1.0
        stats, policy = buf.stats, self.policy
        count = n_steps * n_envs
        norms = U.theorem1_norms(e, psi, self.npg_learning_rate, self.beta)
        rec = self.logger.record
        rec("train/td_error_mean", stats[0] / count)
        rec("train/td_error_rms", math.sqrt(stats[1] / count))
        rec("train/npg_norm", float(U.l2_norm(w)))
        rec("train/actor_trace_norm", float(U.l2_norm(e).mean()))
        rec("train/policy_param_norm", float(U.l2_norm(theta)))
        rec("train/value_param_norm", float(U.l2_norm(v)))
        rec("train/eta_mean", stats[2] / count)
        rec("train/critic_step_scale", stats[3] / count)
        if not policy.is_discrete:
            rec("train/policy_std", sum_std / (count * policy.action_dim))  # mean over steps and action dims
        rec("train/theorem1_norm", float((norms.implicit if self.beta > 0 else norms.explicit).max()))
        rec("train/theorem1_norm_explicit", float(norms.explicit.max()))
        rec("train/warmup_done", int(self.warmup_done))
        rec("train/episodes", self.episodes_completed)
        rec("train/learning_rate", alpha_theta)
        rec("train/policy_step_size", stats[5] / n_steps)  # the scalar of theta += step w, mean over steps
        callback.update_locals(locals())
        callback.on_rollout_end()
        return True

    # --- learning in the user's own loop -----------------------------------------------------------------

    def act(self, observation: Any) -> Any:
        """The action for ``observation`` (one env), sampled from the policy with the model's own noise stream,
        as :meth:`learn` samples it; remembered for the next :meth:`observe`.

        Together, ``action = model.act(obs)``, the user's own transition, and ``model.observe(reward, next_obs,
        terminated, truncated)`` perform exactly the step :meth:`learn` performs (critic, traces, NPG estimate,
        warm-up-gated policy step, divergence check), for a control loop that is not a gym ``VecEnv``. A
        learning-rate schedule is read at progress 1 (no total budget is known); nothing is logged.

        :return: a Box action (shape of the action space, rescaled to its bounds and clipped) or a Discrete index
        """
        obs = self._one_observation(observation, "act(observation)")
        self._check_obs(obs, "act")
        buf = self._buffers(1)
        self._act_rows(obs, buf)
        self._pending_obs = obs.copy()
        if self.policy.is_discrete:
            return int(buf.clipped_actions[0])
        return buf.clipped_actions[0].reshape(self.action_space.shape).copy()

    def observe(self, reward: float, next_observation: Any, terminated: bool, truncated: bool) -> None:
        """Learn from the transition that followed the last :meth:`act`: ``reward``, the next observation, and
        whether the episode ended (``terminated``: no bootstrap from ``next_observation``; ``truncated``, e.g.
        a time limit: bootstrap from it). After either, the next :meth:`act` starts a new episode (the traces
        restart). Counts ``num_timesteps`` and episodes; raises :class:`DivergenceError` (the model keeps its
        last finite parameters), or ``ValueError`` for a non-finite reward or observation (nothing applied).
        """
        obs = self.__dict__.get("_pending_obs")
        if obs is None:
            raise RuntimeError("observe() needs an act(observation) before it (one observe per act)")
        next_obs = self._one_observation(next_observation, "observe(next_observation)")
        if np.ndim(reward) != 0:
            raise ValueError(f"observe() takes one reward (a number), got an array of shape {np.shape(reward)}")
        buf = self._buffers(1)
        alpha_theta = self._policy_step_size()
        starts = np.array([self.__dict__.get("_episode_start", True)])
        self.num_timesteps += 1
        buf.nonterminal[0] = 0.0 if terminated else 1.0  # (learn() resets it at each rollout's start)
        try:
            self._update_rows(obs, next_obs, next_obs, np.array([float(reward)]), starts,
                              self._policy_step_on(alpha_theta), buf, self._update_args(buf, alpha_theta))  # fmt: skip
        except ValueError:  # refused (a non-finite reward or observation): nothing applied, nothing counted
            self.num_timesteps -= 1
            raise
        self._pending_obs = None
        done = bool(terminated or truncated)
        self.episodes_completed += int(done)
        self._episode_start = done

    def _one_observation(self, observation: Any, where: str) -> np.ndarray:
        """One observation as the kernels' ``(1, obs_dim)`` row, or a ``ValueError`` naming the expected shape."""
        obs = np.asarray(observation, dtype=np.float64)
        if obs.size != self.policy.obs_dim:
            raise ValueError(
                f"{where} takes one observation of shape {self.observation_space.shape}, got shape {obs.shape}"
            )
        return np.ascontiguousarray(obs).reshape(1, self.policy.obs_dim)

    def _buffers(self, n_envs: int) -> _StepBuffers:
        """The kernels' scratch for ``n_envs`` rows (made once, kept until the sizes change; not saved)."""
        self._ensure_traces(n_envs)
        buf = self.__dict__.get("_step_buffers")
        if buf is None or buf.n_envs != n_envs or buf.policy is not self.policy:
            buf = _StepBuffers(self.policy, n_envs)
            self.__dict__["_step_buffers"] = buf
        return buf

    def _act_rows(self, obs: np.ndarray, buf: _StepBuffers) -> float:
        """Noise, action and psi for every row of ``obs`` (:func:`~sb3_i2nac.i2nac_kernels.sb3_act`): into ``buf``
        (``buf.clipped_actions`` is what the env takes); returns the sum of sigma; advances the noise counter."""
        std = D.sb3_act(buf.theta, obs, np.uint64(self.noise_key), self.noise_counter, *buf.act_records)
        if std == D.NONFINITE_ACTION:
            self._check_finite_parameters(f"at step {self.num_timesteps}")
            raise ValueError(f"the policy produced a non-finite action at step {self.num_timesteps}")
        self.noise_counter += obs.shape[0] * buf.noise.shape[0]
        return std

    def _update_args(self, buf: _StepBuffers, alpha_theta: float) -> tuple:
        """:func:`~sb3_i2nac.i2nac_kernels.sb3_update`'s records after ``warm``: the learner's state and settings,
        the value basis, the critic, the reward shaping and the scratch, as the model's arrays and
        hyperparameters are now (a rollout builds them once), as the call takes them (plain tuples)."""
        settings = K.LearnerSettings(
            gamma=float(self.gamma),
            lam=float(self.trace_lambda),
            alpha=float(self.npg_learning_rate),
            alpha_v=float(self.critic_learning_rate),
            beta=float(self.beta),
            alpha_theta=float(alpha_theta),
            critic=U.CRITICS.index(self.critic),
            threshold=float(self.divergence_threshold),
            policy_step=C.POLICY_STEPS.index(self.policy_step),
            fisher_rate=float(self.fisher_rate),
            critic_kappa=float(self.critic_kappa),
            fisher_damping=float(self.fisher_damping),
            policy_kappa=float(self.policy_kappa),
        )
        state = K.LearnerState(buf.theta, self.npg_estimate, buf.v, self.actor_trace, self.critic_trace,
                               self.fisher_estimate)  # fmt: skip
        shaping = D.RewardShaping(self.scale_rewards, self.return_trace, self.reward_scale_stats, buf.rewards,
                                  float(self.ent_coef), buf.neg_logp)  # fmt: skip
        return K.plain((state, settings)) + (buf.basis, buf.critic_net, K.plain(shaping), buf.scratch)

    def _update_rows(
        self,
        obs: np.ndarray,
        new_obs: np.ndarray,
        next_obs: np.ndarray,
        rewards: np.ndarray,
        starts: np.ndarray,
        warm: bool,
        buf: _StepBuffers,
        args: tuple,
    ) -> None:
        """The learner step from the rows' ``(s, a, r, s')`` (:func:`~sb3_i2nac.i2nac_kernels.sb3_update`, over
        :func:`~sb3_i2nac.kernels.learner_step`), with ``buf.psi`` from :meth:`_act_rows`, ``buf.nonterminal``
        and the policy step on if ``warm``; ``args`` from :meth:`_update_args`; raises (nothing applied) on a
        non-finite input or a divergence."""
        code = D.sb3_update(obs, new_obs, next_obs, rewards, buf.nonterminal, starts, buf.psi, warm, *args)
        if code != -1:
            self._raise_step_error(code, new_obs, next_obs, rewards, buf.stats[4], self.divergence_threshold)

    def _check_finite_parameters(self, when: str) -> None:
        """Raise a ``ValueError`` naming every learned array that holds a non-finite value."""
        arrays = {
            "policy.theta": self.policy.theta.detach().numpy(),
            "policy.value_weights": self.policy.value_weights.detach().numpy(),
            "npg_estimate (w)": self.npg_estimate,
            "actor_trace (e)": self.actor_trace,
            "critic_trace (z)": self.critic_trace,
            "policy.value_basis.mean": self.policy.value_basis.mean.numpy(),
            "policy.value_basis.m2": self.policy.value_basis.m2.numpy(),
        }
        bad = [name for name, x in arrays.items() if x is not None and not np.isfinite(x).all()]
        if bad:
            raise ValueError(
                f"{type(self).__name__} {when}: non-finite values in {', '.join(bad)}; the model cannot act or "
                "learn (a corrupted or hand-edited file?)"
            )

    def set_parameters(self, load_path_or_dict: Any, exact_match: bool = True, device: Any = "auto") -> None:
        """SB3's ``set_parameters``, then a check that every learned array is finite (``ValueError`` naming it)."""
        super().set_parameters(load_path_or_dict, exact_match=exact_match, device=device)
        if not self.__dict__.get("_loading", False):  # inside load(), SB3 would take a ValueError for another one
            self._check_finite_parameters("after set_parameters")

    @classmethod
    def load(cls, path: Any, env: GymEnv | None = None, device: Any = "auto", **kwargs: Any) -> Any:
        """SB3's ``load``; a file whose learned arrays are not all finite is refused (``ValueError`` naming them)."""
        kwargs["_loading"] = True  # SB3 sets the kwargs as attributes before it restores the parameters
        try:
            model = super().load(path, env=env, device=device, **kwargs)
        except (TypeError, KeyError, AttributeError) as err:
            raise ValueError(
                f"{path} could not be loaded as an {cls.__name__} model ({type(err).__name__}: {err}): was it saved "
                "by another algorithm? Load it with the class that saved it (e.g. PPO.load)"
            ) from err
        if not isinstance(model.policy, I2NACPolicy):
            raise ValueError(f"{path} holds a {type(model.policy).__name__}, not an I2NAC policy: load it with the "
                             "class that saved it")  # fmt: skip
        del model.__dict__["_loading"]
        model._check_finite_parameters(f"loaded from {path}")
        return model

    def _raise_step_error(
        self, code: int, new_obs: np.ndarray, next_obs: np.ndarray, rewards: np.ndarray, norm: float, threshold: float
    ) -> None:
        """The error for a step :func:`~sb3_i2nac.i2nac_kernels.sb3_update` refused (nothing of it was applied)."""
        if code == D.NONFINITE_OBS:
            self._check_obs(new_obs, "step")
            self._check_obs(next_obs, "step (terminal observation)")
        if code == D.NONFINITE_REWARD:
            raise ValueError(
                f"the environment returned a non-finite reward {rewards.tolist()} at step {self.num_timesteps}; "
                "no parameter was updated with it"
            )
        err = U.DivergenceError(K.QUANTITIES[code], self.num_timesteps, self.episodes_completed, norm, threshold)
        if self.__dict__.get("_logger") is not None:  # learn() set one up (act/observe do not log)
            self.logger.record("train/diverged", 1)
            self.logger.dump(step=self.num_timesteps)
        if self.verbose >= 1:
            print(err, file=sys.stderr)
        raise err

    def _check_obs(self, obs: np.ndarray, where: str) -> None:
        if not np.isfinite(obs).all():
            bad = np.flatnonzero(~np.isfinite(obs).all(axis=1))
            raise ValueError(
                f"the environment returned a non-finite observation on {where} (env index {bad.tolist()}, "
                f"step {self.num_timesteps}): {obs[bad].tolist()}; no parameter was updated with it"
            )

    def _setup_learn(self, *args: Any, **kwargs: Any) -> tuple[int, BaseCallback]:
        result = super()._setup_learn(*args, **kwargs)
        self.logger.record("config/critic", self.critic)  # a string: TensorBoard text, once per learn()
        return result

    def train(self) -> None:
        """Nothing to do: every update happens per step inside :meth:`collect_rollouts`."""

    def learn(
        self: SelfI2NAC,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 1,
        tb_log_name: str | None = None,
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfI2NAC:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name or type(self).__name__,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )


class INAC(I2NAC):
    """Incremental natural actor-critic with the explicit NTD update, eq. (6) (Morimura et al. 2005).

    Exactly :class:`I2NAC` with ``beta = 0``: the same critic, traces, policy and warm-up; only the NPG
    estimate's step differs. Takes every argument of :class:`I2NAC` except ``beta``.
    """

    def __init__(self, policy: str | type[I2NACPolicy], env: GymEnv | str, **kwargs: Any) -> None:
        if "beta" in kwargs and kwargs["beta"] not in (0, 0.0):
            raise ValueError("INAC is the explicit update (beta = 0); use I2NAC for beta > 0")
        kwargs["beta"] = 0.0
        super().__init__(policy, env, **kwargs)

    @classmethod
    def load(cls, path: Any, env: GymEnv | None = None, device: Any = "auto", **kwargs: Any) -> Any:
        """SB3's ``load``; refuses a file saved by :class:`I2NAC` with ``beta > 0`` (the implicit update), which
        would otherwise run under INAC's name."""
        model = super().load(path, env=env, device=device, **kwargs)
        if model.beta != 0:
            raise ValueError(
                f"{path} holds an I2NAC model (beta = {model.beta}), not INAC (beta = 0): load it with I2NAC.load"
            )
        return model
