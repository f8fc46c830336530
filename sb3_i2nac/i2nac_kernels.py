"""The SB3 driver's two compiled entry points (one learner, ``n_envs`` rows): :func:`sb3_act` (noise, sample,
``psi``) and :func:`sb3_update` (checks, trace reset, normaliser, features, then the learner step that the
population engine runs too, :func:`sb3_i2nac.kernels.learner_step`). Called by :mod:`sb3_i2nac.i2nac`."""

from __future__ import annotations

from sb3_i2nac.kernels import hot, kernel
from sb3_i2nac.kernels.basis import fourier_features, fourier_normalize, scale_rewards, standardize, welford_update
from sb3_i2nac.kernels.learner import LearnerState, all_finite, dot, learner_step
from sb3_i2nac.kernels.network import critic_value, neg_log_prob, policy_sample
from sb3_i2nac.kernels.rng import draw_action_noise

#: sb3_update's return codes besides the divergence codes 0, 1, 2 and -1 (applied); sb3_act's error value
NONFINITE_OBS, NONFINITE_REWARD, NONFINITE_ACTION = -2, -3, -4.0


@hot
def sb3_act(theta, obs, key, counter, sizes, activation, gaussian, sigma0, angle_dims, other_dims, obs_norm,
            center, half_range, low, high, acts, grad, grad_next, noise, action, env_action, psi,
            neg_logp):  # fmt: skip
    """Noise, sample, psi and ``-log pi(a|s)`` (``neg_logp``, for the entropy bonus) for every env row of
    ``obs`` (noise counters from ``counter`` on, ``len(noise)`` per row); ``env_action`` is the sample rescaled
    to the Box's bounds and clipped (the index for Discrete).
    Returns the sum of sigma over rows and action dimensions, or :data:`NONFINITE_ACTION` (< 0) if a row's
    action or psi is not finite (a policy with non-finite parameters): nothing is sent to the env then."""
    std_sum = 0.0
    per_row = noise.shape[0]
    for i in range(obs.shape[0]):
        draw_action_noise(key, counter + i * per_row, gaussian, noise)
        std_sum += policy_sample(
            theta, obs[i], noise, sizes, activation, gaussian, sigma0, angle_dims, other_dims, obs_norm,
            acts, grad, grad_next, action[i], psi[i],
        )  # fmt: skip
        neg_logp[i] = neg_log_prob(acts, sizes, gaussian, sigma0, noise, action[i])
        for j in range(env_action.shape[1]):
            if gaussian:
                env_action[i, j] = min(max(center[j] + half_range[j] * action[i, j], low[j]), high[j])
            else:
                env_action[i, j] = action[i, j]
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
def sb3_update(obs, new_obs, next_obs, reward, nonterminal, starts, psi, theta, w, v, e, z,
               coefficients, low, inv_width, bounded, has_unbounded, count, mean, m2, track_obs,
               critic_net, reward_scale,
               settings, warm, fisher,
               x01, cos_table, sin_table, phi, phi_next, critic_scratch, e_new, z_new, w_new, v_new, theta_new,
               deltas, stats):  # fmt: skip
    """One env step's update of the SB3 learner: checks, trace reset, normalisers, critic, :func:`learner_step`.

    ``new_obs`` (what the envs return, also after a reset) and ``next_obs`` (``s_{t+1}``: the true last
    observation where an episode ended) and ``reward`` are checked first: a non-finite one returns
    :data:`NONFINITE_OBS` / :data:`NONFINITE_REWARD` with nothing changed. Traces of rows that start an
    episode are zeroed; the running statistics take ``obs`` (if the space has unbounded dimensions or
    ``track_obs``: a network standardises its input); rewards are scaled if ``reward_scale = (on, trace,
    stats, out, ent_coef, neg_logp)`` says so (:func:`~sb3_i2nac.kernels.basis.scale_rewards`), then get the
    entropy bonus ``ent_coef * neg_logp`` (``-log pi(a|s)`` from :func:`sb3_act`); then ``phi(s)``, ``phi(s')``, the
    critic's values and gradient and the step. ``critic_net = (sizes, activation, features, all_dims)``:
    ``sizes`` empty for the paper's linear critic ``V = v^T phi`` (gradient ``phi``), else the critic
    network's layer sizes over its input (:func:`critic_input`), with scratch ``critic_scratch = (x, acts,
    grad, grad_next, grad_v, value, value_next)``.
    """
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
    if has_unbounded or track_obs:
        for i in range(n):
            welford_update(obs[i], count, mean, m2)
    sizes, activation, features, all_dims = critic_net
    x, acts, grad, grad_next, grad_v, value, value_next = critic_scratch
    linear = sizes.shape[0] == 0
    if linear or features == 0:  # the Fourier features feed the critic (a network on the observation needs none)
        for i in range(n):
            fourier_normalize(obs[i], low, inv_width, bounded, has_unbounded, count, mean, m2, x01)
            fourier_features(x01, coefficients, cos_table, sin_table, phi[i])
            fourier_normalize(next_obs[i], low, inv_width, bounded, has_unbounded, count, mean, m2, x01)
            fourier_features(x01, coefficients, cos_table, sin_table, phi_next[i])
    for i in range(n):
        if linear:
            value[i] = dot(v, phi[i])
            value_next[i] = dot(v, phi_next[i])
        else:
            critic_input(next_obs[i], phi_next[i], features, all_dims, count, mean, m2, x)
            value_next[i] = critic_value(v, x, sizes, activation, acts, grad, grad_next, grad_v[i], False)
            critic_input(obs[i], phi[i], features, all_dims, count, mean, m2, x)
            value[i] = critic_value(v, x, sizes, activation, acts, grad, grad_next, grad_v[i], True)
    scaled, trace, scale_stats, rewards_out, ent_coef, neg_logp = reward_scale
    if scaled:
        scale_rewards(reward, nonterminal, settings.gamma, trace, scale_stats, rewards_out)
    else:
        for i in range(n):
            rewards_out[i] = reward[i]
    if ent_coef != 0.0:  # the maximum-entropy reward r - c log pi(a|s) (docs/math.md), after any scaling
        for i in range(n):
            rewards_out[i] += ent_coef * neg_logp[i]
    if linear:
        for i in range(n):
            for j in range(phi.shape[1]):
                grad_v[i, j] = phi[i, j]
    return learner_step(
        LearnerState(theta, w, v, e, z, fisher), settings, warm, grad_v, value, value_next, psi, rewards_out,
        nonterminal, (e_new, z_new, w_new, v_new, theta_new), deltas, stats,
    )  # fmt: skip
