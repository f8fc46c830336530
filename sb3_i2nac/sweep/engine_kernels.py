"""The population engine's compiled episode loop: K learners on K paper pendulums, ``prange`` over learners,
each step the pendulum's transition (:func:`envs.pendulum.pendulum_transition`) then the same
:func:`sb3_i2nac.kernels.learner_step` the SB3 driver runs. Called by :mod:`sb3_i2nac.sweep.engine`."""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import prange

from envs.pendulum import pendulum_reset, pendulum_transition
from sb3_i2nac.kernels import entry, parallel
from sb3_i2nac.kernels.basis import fourier_features, fourier_normalize
from sb3_i2nac.kernels.learner import dot, learner_step
from sb3_i2nac.kernels.network import acts_size, policy_sample
from sb3_i2nac.kernels.rng import STREAM_NOISE, STREAM_RESET, standard_normal, uniform

#: every learner's state, a row each: ``theta``, the NPG estimate ``w``, the critic's ``v``, the traces ``e`` and
#: ``z``, its pendulum's ``(q, qdot)``, ``phi(s)`` and the "kl" step's ``[w^T F w, weight]`` (shape (K, 2))
PopulationState = namedtuple("PopulationState", "theta w v e z q qdot phi fisher")
#: each learner's own step sizes (paper symbols), critic step's code (``config.CRITICS``) and random key
LearnerRows = namedtuple("LearnerRows", "alpha alpha_v alpha_theta beta critic keys")
#: what a run reports per learner: still active (a learner that diverges is frozen), the episode and the
#: quantity (``config.QUANTITIES``) of its divergence, its summed reward
PopulationStatus = namedtuple("PopulationStatus", "active diverged_episode diverged_quantity reward_sum")
#: the settings every learner shares: the rest of :class:`~sb3_i2nac.kernels.LearnerSettings`
SharedSettings = namedtuple(
    "SharedSettings", "gamma lam threshold policy_step fisher_rate critic_kappa fisher_damping policy_kappa"
)
#: the policy network (the paper's Gaussian head) and the critic's Fourier basis over the pendulum's box
PendulumNet = namedtuple("PendulumNet", "sizes activation sigma0 angle_dims other_dims")
PendulumBasis = namedtuple("PendulumBasis", "coefficients low inv_width")


@entry
def population_run(n_steps, reset, episode, counter, warm, state, rows, status, shared, net, basis, env):
    """``n_steps`` steps of every active learner (``prange`` over learners), each on its own pendulum.

    The records are plain tuples in the field order of :class:`PopulationState`, :class:`LearnerRows`,
    :class:`PopulationStatus`, :class:`SharedSettings`, :class:`PendulumNet` and :class:`PendulumBasis`.
    ``reset``: start an episode first (``q0 = pi (2u - 1)`` with ``u`` element ``episode`` of the learner's
    reset stream, ``qdot0 = 0``, traces zero). Step ``t`` (``counter`` on) draws its noise at noise counter
    ``t``; then the pendulum step (:func:`envs.pendulum.pendulum_transition`, never terminal) and
    :func:`learner_step`. A learner that diverges is frozen at once (``active`` false, episode and quantity
    recorded, nothing of the offending update applied). ``reward_sum`` gets each learner's summed reward.
    ``env``: the pendulum's constants (mass, length, gravity, friction, dt, max_speed, torque_scale); the "kl"
    policy step (``policy_step`` 1) uses and updates ``fisher``.

    The records' fields are passed one by one to the ``prange`` loop (:func:`_population_steps`, whose
    parameters are the records' fields in order): numba's parallel loop loses writes to an array it reads out of
    a tuple argument (numba 0.68: the entries written inside the ``prange`` stay as they were).
    """
    _population_steps(n_steps, reset, episode, counter, warm, *state, *rows, *status, *shared, *net, *basis, env)


@parallel
def _population_steps(
    n_steps, reset, episode, counter, warm,
    theta, w, v, e, z, q, qdot, phi, fisher,
    alpha, alpha_v, alpha_theta, beta, critic, keys,
    active, diverged_episode, diverged_quantity, reward_sum,
    gamma, lam, threshold, policy_step, fisher_rate, critic_kappa, fisher_damping, policy_kappa,
    sizes, activation, sigma0, angle_dims, other_dims,
    coefficients, low, inv_width, env,
):  # fmt: skip
    """:func:`population_run`'s loop over learners, its records' fields one by one."""
    k_total = theta.shape[0]
    num_p = theta.shape[1]
    num_f = v.shape[1]
    d = 2
    order = 0
    for i in range(coefficients.shape[0]):
        for j in range(d):
            order = max(order, coefficients[i, j])
    n_acts = acts_size(sizes, activation)
    widest = 0
    for s in sizes:
        widest = max(widest, s)
    bounded = np.ones(d, dtype=np.bool_)  # the paper's observation space is a box
    for k in prange(k_total):
        reward_sum[k] = 0.0
        if not active[k]:
            continue
        # scratch of this learner, allocated once per call (not per step)
        acts = np.empty(n_acts)
        grad = np.empty(widest)
        grad_next = np.empty(widest)
        noise = np.empty(1)
        action = np.empty(1)
        psi = np.empty((1, num_p))
        phi_next = np.empty((1, num_f))
        e_new = np.empty((1, num_p))
        z_new = np.empty((1, num_f))
        w_new = np.empty(num_p)
        v_new = np.empty(num_f)
        theta_new = np.empty(num_p)
        stats = np.zeros(6)
        delta = np.empty(1)
        reward = np.empty(1)
        nonterminal = np.ones(1)
        obs = np.empty(d)
        x01 = np.empty(d)
        cos_table = np.empty((d, order + 1))
        sin_table = np.empty((d, order + 1))
        unused = np.zeros(d)
        count = np.zeros(1)
        obs_norm = (False, count, unused, unused)  # the network takes the raw observation (the paper)
        value = np.empty(1)
        value_next = np.empty(1)
        # this learner's rows, as views made once (not per step)
        theta_k = theta[k]
        w_k = w[k]
        v_k = v[k]
        e_k = e[k : k + 1]
        z_k = z[k : k + 1]
        phi_k = phi[k : k + 1]
        phi_row = phi[k]
        phi_next_row = phi_next[0]
        psi_row = psi[0]
        if reset:
            q[k], qdot[k] = pendulum_reset(uniform(keys[k], STREAM_RESET, episode))
            for j in range(num_p):
                e[k, j] = 0.0
            for j in range(num_f):
                z[k, j] = 0.0
            obs[0] = q[k]
            obs[1] = qdot[k]
            fourier_normalize(obs, low, inv_width, bounded, False, count, unused, unused, x01)
            fourier_features(x01, coefficients, cos_table, sin_table, phi_row)
        total = 0.0
        for t in range(n_steps):
            noise[0] = standard_normal(keys[k], STREAM_NOISE, counter + t)
            obs[0] = q[k]
            obs[1] = qdot[k]
            policy_sample(
                theta_k, obs, noise, sizes, activation, True, sigma0, angle_dims, other_dims, obs_norm,
                acts, grad, grad_next, action, psi_row,
            )  # fmt: skip
            q_next, qdot_next, r = pendulum_transition(
                q[k], qdot[k], action[0], env[0], env[1], env[2], env[3], env[4], env[5], env[6]
            )
            obs[0] = q_next
            obs[1] = qdot_next
            fourier_normalize(obs, low, inv_width, bounded, False, count, unused, unused, x01)
            fourier_features(x01, coefficients, cos_table, sin_table, phi_next_row)
            reward[0] = r
            value[0] = dot(v_k, phi_row)
            value_next[0] = dot(v_k, phi_next_row)
            # (plain tuples in the order of LearnerState / LearnerSettings: numba's parallel array analysis
            # fails on namedtuples built inside prange)
            settings = (
                gamma, lam, alpha[k], alpha_v[k], beta[k], alpha_theta[k], critic[k], threshold, policy_step,
                fisher_rate, critic_kappa, fisher_damping, policy_kappa,
            )  # fmt: skip
            code = learner_step(
                (theta_k, w_k, v_k, e_k, z_k, fisher[k]), settings, warm, phi_k, value, value_next,
                psi, reward, nonterminal, (e_new, z_new, w_new, v_new, theta_new), delta, stats,
            )  # fmt: skip
            if code >= 0:
                active[k] = False
                diverged_episode[k] = episode
                diverged_quantity[k] = code
                break
            total += r
            q[k] = q_next
            qdot[k] = qdot_next
            for j in range(num_f):
                phi_row[j] = phi_next_row[j]
        reward_sum[k] = total
