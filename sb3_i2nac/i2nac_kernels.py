"""The SB3 driver's two compiled entry points (one learner, ``n_envs`` rows): :func:`sb3_act` (noise, sample,
``psi``) and :func:`sb3_update` (checks, trace reset, normaliser, features, then the learner step that the
population engine runs too, :func:`sb3_i2nac.kernels.learner_step`). Called by :mod:`sb3_i2nac.i2nac`."""

from __future__ import annotations

from sb3_i2nac.kernels import hot
from sb3_i2nac.kernels.basis import fourier_features, fourier_normalize, welford_update
from sb3_i2nac.kernels.learner import all_finite, learner_step
from sb3_i2nac.kernels.network import policy_sample
from sb3_i2nac.kernels.rng import draw_action_noise

#: sb3_update's return codes besides the divergence codes 0, 1, 2 and -1 (applied); sb3_act's error value
NONFINITE_OBS, NONFINITE_REWARD, NONFINITE_ACTION = -2, -3, -4.0


@hot
def sb3_act(theta, obs, key, counter, sizes, activation, gaussian, sigma0, angle_dims, other_dims,
            center, half_range, low, high, acts, grad, grad_next, noise, action, env_action, psi):  # fmt: skip
    """Noise, sample and psi for every env row of ``obs`` (noise counters from ``counter`` on, ``len(noise)``
    per row); ``env_action`` is the sample rescaled to the Box's bounds and clipped (the index for Discrete).
    Returns the sum of sigma over rows and action dimensions, or :data:`NONFINITE_ACTION` (< 0) if a row's
    action or psi is not finite (a policy with non-finite parameters): nothing is sent to the env then."""
    std_sum = 0.0
    per_row = noise.shape[0]
    for i in range(obs.shape[0]):
        draw_action_noise(key, counter + i * per_row, gaussian, noise)
        std_sum += policy_sample(
            theta, obs[i], noise, sizes, activation, gaussian, sigma0, angle_dims, other_dims,
            acts, grad, grad_next, action[i], psi[i],
        )  # fmt: skip
        for j in range(env_action.shape[1]):
            if gaussian:
                env_action[i, j] = min(max(center[j] + half_range[j] * action[i, j], low[j]), high[j])
            else:
                env_action[i, j] = action[i, j]
        if not (all_finite(action[i]) and all_finite(psi[i])):
            return NONFINITE_ACTION
    return std_sum


@hot
def sb3_update(obs, new_obs, next_obs, reward, nonterminal, starts, psi, theta, w, v, e, z,
               coefficients, low, inv_width, bounded, has_unbounded, count, mean, m2,
               gamma, lam, alpha, alpha_v, beta, alpha_theta, critic, warm, threshold,
               policy_step, fisher_rate, fisher,
               x01, cos_table, sin_table, phi, phi_next, e_new, z_new, w_new, v_new, theta_new,
               deltas, stats):  # fmt: skip
    """One env step's update of the SB3 learner: checks, trace reset, normaliser, features, :func:`learner_step`.

    ``new_obs`` (what the envs return, also after a reset) and ``next_obs`` (``s_{t+1}``: the true last
    observation where an episode ended) and ``reward`` are checked first: a non-finite one returns
    :data:`NONFINITE_OBS` / :data:`NONFINITE_REWARD` with nothing changed. Traces of rows that start an
    episode are zeroed; the running statistics take ``obs``; then ``phi(s)``, ``phi(s')`` and the step.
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
    if has_unbounded:
        for i in range(n):
            welford_update(obs[i], count, mean, m2)
    for i in range(n):
        fourier_normalize(obs[i], low, inv_width, bounded, has_unbounded, count, mean, m2, x01)
        fourier_features(x01, coefficients, cos_table, sin_table, phi[i])
        fourier_normalize(next_obs[i], low, inv_width, bounded, has_unbounded, count, mean, m2, x01)
        fourier_features(x01, coefficients, cos_table, sin_table, phi_next[i])
    return learner_step(
        theta, w, v, e, z, phi, phi_next, psi, reward, nonterminal,
        gamma, lam, alpha, alpha_v, beta, alpha_theta, critic, warm, threshold, policy_step, fisher_rate, fisher,
        e_new, z_new, w_new, v_new, theta_new, deltas, stats,
    )  # fmt: skip
