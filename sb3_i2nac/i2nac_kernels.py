"""The SB3 driver's two compiled entry points (one learner, ``n_envs`` rows): :func:`sb3_act` (noise, sample,
``psi``) and :func:`sb3_update` (checks, trace reset, normaliser, features, then the learner step that the
population engine runs too, :func:`sb3_i2nac.kernels.learner_step`). Called by :mod:`sb3_i2nac.i2nac`.

Their arguments are the rows' inputs of the step and a few records (the namedtuples below, with
:class:`~sb3_i2nac.kernels.LearnerState`, :class:`~sb3_i2nac.kernels.LearnerSettings`,
:class:`~sb3_i2nac.kernels.PolicyNet` and :class:`~sb3_i2nac.kernels.CriticNet`), which cross the call as plain
tuples (:func:`sb3_i2nac.kernels.plain`) and are named again inside (``ValueBasis(*basis)``).
"""

from __future__ import annotations

from collections import namedtuple

from sb3_i2nac.kernels import hot, kernel
from sb3_i2nac.kernels.basis import fourier_features, fourier_normalize, scale_rewards, standardize, welford_update
from sb3_i2nac.kernels.learner import LearnerSettings, LearnerState, all_finite, dot, learner_step
from sb3_i2nac.kernels.network import CriticNet, PolicyNet, critic_value, neg_log_prob, policy_sample
from sb3_i2nac.kernels.rng import draw_action_noise

#: the Box's bounds: the sample in ``[-1, 1]`` goes to ``center + half_range * a``, clipped to ``[low, high]``
ActionBounds = namedtuple("ActionBounds", "center half_range low high")
#: what :func:`sb3_act` writes per row (``action`` in the normalised range, ``env_action`` what the env takes,
#: ``psi``, ``-log pi(a|s)``) and its scratch (the network's activations and two gradient rows, the noise)
ActOutput = namedtuple("ActOutput", "action env_action psi neg_logp")
ActScratch = namedtuple("ActScratch", "acts grad grad_next noise")
#: the critic's Fourier basis and the running observation statistics (``fourier.FourierBasis._kernel_args``),
#: then whether a network standardises its input (the statistics are then kept on every space)
ValueBasis = namedtuple("ValueBasis", "coefficients low inv_width bounded has_unbounded count mean m2 track_obs")
#: the learner's reward: scaled by the running std of the discounted return if ``scaled`` (its trace and
#: statistics), written to ``rewards``, plus the entropy bonus ``ent_coef * neg_logp``
RewardShaping = namedtuple("RewardShaping", "scaled return_trace stats rewards ent_coef neg_logp")
#: the critic network's scratch: its input, layer activations, two gradient rows, ``dV/dv`` per row, V(s), V(s')
CriticScratch = namedtuple("CriticScratch", "x acts grad grad_next grad_v value value_next")
#: :func:`sb3_update`'s scratch: the basis' tables, ``phi(s)`` and ``phi(s')`` per row, the critic's scratch,
#: :func:`learner_step`'s ``(e_new, z_new, w_new, v_new, theta_new)``, the rows' TD errors and the step's stats
UpdateScratch = namedtuple("UpdateScratch", "x01 cos_table sin_table phi phi_next critic step deltas stats")


#: sb3_update's return codes besides the divergence codes 0, 1, 2 and -1 (applied); sb3_act's error value
NONFINITE_OBS, NONFINITE_REWARD, NONFINITE_ACTION = -2, -3, -4.0


@hot
def sb3_act(theta, obs, key, counter, net, bounds, out, scratch):
    """Noise, sample, psi and ``-log pi(a|s)`` (for the entropy bonus) for every env row of ``obs`` (noise
    counters from ``counter`` on, ``len(noise)`` per row) into ``out`` (:class:`ActOutput`); ``net`` the
    policy's :class:`~sb3_i2nac.kernels.PolicyNet`; ``env_action`` is the sample rescaled to the Box's
    :class:`ActionBounds` and clipped (the index for Discrete).
    Returns the sum of sigma over rows and action dimensions, or :data:`NONFINITE_ACTION` (< 0) if a row's
    action or psi is not finite (a policy with non-finite parameters): nothing is sent to the env then."""
    net, bounds, out, scratch = PolicyNet(*net), ActionBounds(*bounds), ActOutput(*out), ActScratch(*scratch)
    noise, action, psi = scratch.noise, out.action, out.psi
    std_sum = 0.0
    per_row = noise.shape[0]
    for i in range(obs.shape[0]):
        draw_action_noise(key, counter + i * per_row, net.gaussian, noise)
        std_sum += policy_sample(
            theta, obs[i], noise, net.sizes, net.activation, net.gaussian, net.sigma0, net.angle_dims,
            net.other_dims, net.obs_norm, scratch.acts, scratch.grad, scratch.grad_next, action[i], psi[i],
        )  # fmt: skip
        out.neg_logp[i] = neg_log_prob(scratch.acts, net.sizes, net.gaussian, net.sigma0, noise, action[i])
        for j in range(out.env_action.shape[1]):
            if net.gaussian:
                a = bounds.center[j] + bounds.half_range[j] * action[i, j]
                out.env_action[i, j] = min(max(a, bounds.low[j]), bounds.high[j])
            else:
                out.env_action[i, j] = action[i, j]
        if not (all_finite(action[i]) and all_finite(psi[i])):
            return NONFINITE_ACTION
    return std_sum


@kernel
def critic_input(obs, phi_row, features, all_dims, count, mean, m2, x):
    """The critic network's input: the Fourier features (``features`` 0) or the standardised observation (1)."""
    if features == 0:
        for j in range(phi_row.shape[0]):
            x[j] = phi_row[j]
    else:
        standardize(obs, all_dims, count, mean, m2, x, 0)


@hot
def sb3_update(obs, new_obs, next_obs, reward, nonterminal, starts, psi, warm, state, settings, basis, critic_net,
               shaping, scratch):  # fmt: skip
    """One env step's update of the SB3 learner: checks, trace reset, normalisers, critic, :func:`learner_step`.

    The rows' inputs: ``obs`` (``s_t``), ``new_obs`` (what the envs return, also after a reset), ``next_obs``
    (``s_{t+1}``: the true last observation where an episode ended), ``reward``, ``nonterminal``, ``starts``
    (rows whose episode starts at ``obs``) and ``psi`` (from :func:`sb3_act`); ``warm``: the policy step is on.
    The records: the learner's :class:`~sb3_i2nac.kernels.LearnerState` and
    :class:`~sb3_i2nac.kernels.LearnerSettings`, the critic's :class:`ValueBasis` and
    :class:`~sb3_i2nac.kernels.CriticNet`, the :class:`RewardShaping` and the :class:`UpdateScratch`.

    ``new_obs``, ``next_obs`` and ``reward`` are checked first: a non-finite one returns
    :data:`NONFINITE_OBS` / :data:`NONFINITE_REWARD` with nothing changed. Traces of rows that start an
    episode are zeroed; the running statistics take ``obs`` (if the space has unbounded dimensions or
    ``track_obs``: a network standardises its input); rewards are scaled if ``shaping.scaled``
    (:func:`~sb3_i2nac.kernels.basis.scale_rewards`), then get the entropy bonus ``ent_coef * neg_logp``; then
    ``phi(s)``, ``phi(s')``, the critic's values and gradient (``phi`` itself for the linear critic, else the
    network's over its input, :func:`critic_input`) and the step.
    """
    state, settings, basis = LearnerState(*state), LearnerSettings(*settings), ValueBasis(*basis)
    net, shaping, scratch = CriticNet(*critic_net), RewardShaping(*shaping), UpdateScratch(*scratch)
    cs = CriticScratch(*scratch.critic)
    e, z, v, phi, phi_next, grad_v = state.e, state.z, state.v, scratch.phi, scratch.phi_next, cs.grad_v
    count, mean, m2 = basis.count, basis.mean, basis.m2
    for i in range(obs.shape[0]):
        if not (all_finite(new_obs[i]) and all_finite(next_obs[i])):
            return NONFINITE_OBS
    if not all_finite(reward):
        return NONFINITE_REWARD
    n = obs.shape[0]
    for i in range(n):
        if starts[i]:
            for j in range(e.shape[1]):
                e[i, j] = 0.0
            for j in range(z.shape[1]):
                z[i, j] = 0.0
    if basis.has_unbounded or basis.track_obs:
        for i in range(n):
            welford_update(obs[i], count, mean, m2)
    linear = net.sizes.shape[0] == 0
    if linear or net.features == 0:  # the Fourier features feed the critic (a network on the observation needs none)
        for i in range(n):
            fourier_normalize(obs[i], basis.low, basis.inv_width, basis.bounded, basis.has_unbounded, count, mean,
                              m2, scratch.x01)  # fmt: skip
            fourier_features(scratch.x01, basis.coefficients, scratch.cos_table, scratch.sin_table, phi[i])
            fourier_normalize(next_obs[i], basis.low, basis.inv_width, basis.bounded, basis.has_unbounded, count,
                              mean, m2, scratch.x01)  # fmt: skip
            fourier_features(scratch.x01, basis.coefficients, scratch.cos_table, scratch.sin_table, phi_next[i])
    for i in range(n):
        if linear:
            cs.value[i] = dot(v, phi[i])
            cs.value_next[i] = dot(v, phi_next[i])
        else:
            critic_input(next_obs[i], phi_next[i], net.features, net.all_dims, count, mean, m2, cs.x)
            cs.value_next[i] = critic_value(v, cs.x, net.sizes, net.activation, cs.acts, cs.grad, cs.grad_next,
                                            grad_v[i], False)  # fmt: skip
            critic_input(obs[i], phi[i], net.features, net.all_dims, count, mean, m2, cs.x)
            cs.value[i] = critic_value(v, cs.x, net.sizes, net.activation, cs.acts, cs.grad, cs.grad_next,
                                       grad_v[i], True)  # fmt: skip
    rewards = shaping.rewards
    if shaping.scaled:
        scale_rewards(reward, nonterminal, settings.gamma, shaping.return_trace, shaping.stats, rewards)
    else:
        for i in range(n):
            rewards[i] = reward[i]
    if shaping.ent_coef != 0.0:  # the maximum-entropy reward r - c log pi(a|s) (docs/math.md), after any scaling
        for i in range(n):
            rewards[i] += shaping.ent_coef * shaping.neg_logp[i]
    if linear:
        for i in range(n):
            for j in range(phi.shape[1]):
                grad_v[i, j] = phi[i, j]
    return learner_step(state, settings, warm, grad_v, cs.value, cs.value_next, psi, rewards, nonterminal,
                        scratch.step, scratch.deltas, scratch.stats)  # fmt: skip
