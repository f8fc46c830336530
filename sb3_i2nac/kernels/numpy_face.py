"""numpy's view of the kernels: (g)ufuncs over any broadcast leading batch shape, and entry points over rows.

What :mod:`sb3_i2nac.updates`, :mod:`sb3_i2nac.fourier` and :mod:`sb3_i2nac.policies` wrap; compiled for float64
(cached like the kernels).
"""

from __future__ import annotations

import numpy as np

from sb3_i2nac.kernels._compile import entry, gufunc, ufunc
from sb3_i2nac.kernels.basis import fourier_features, fourier_normalize, standardize, welford_update
from sb3_i2nac.kernels.learner import (
    axpy,
    critic_scale,
    dot,
    implicit_eta,
    is_diverged,
    l1_norm,
    npg_step_size,
    obgd_scale,
    td_error,
    theorem1_norm,
    trace_update,
)
from sb3_i2nac.kernels.network import (
    critic_value,
    gaussian_head,
    init_theta,
    mlp_backward,
    mlp_forward,
    network_input,
    output_offset,
    policy_sample,
    softmax,
)
from sb3_i2nac.kernels.rng import draw_action_noise, uniform


@gufunc(["void(float64[:], float64[:], float64[:])"], "(n),(n)->()")
def gu_dot(x, y, out):  # pragma: no cover - compiled
    out[0] = dot(x, y)


@gufunc(["void(float64[:], float64[:])"], "(n)->()")
def gu_l1_norm(x, out):  # pragma: no cover - compiled
    out[0] = l1_norm(x)


@gufunc(["void(float64[:], float64[:], float64, float64[:])"], "(n),(n),()->(n)")
def gu_trace_update(trace, features, gamma_lambda, out):  # pragma: no cover - compiled
    trace_update(trace, features, gamma_lambda, out)


@gufunc(["void(float64[:], float64, float64[:], float64[:])"], "(n),(),(n)->(n)")
def gu_axpy(x, a, y, out):  # pragma: no cover - compiled
    axpy(x, a, y, out)


@ufunc(["float64(float64, float64, float64, float64, float64)"])
def u_td_error(reward, value_next, value, gamma, nonterminal):  # pragma: no cover - compiled
    return td_error(reward, value_next, value, gamma, nonterminal)


@ufunc(["float64(int64, float64, float64, float64)"])
def u_critic_scale(critic, alpha_v, phi_z, z_z):  # pragma: no cover - compiled
    return critic_scale(critic, alpha_v, phi_z, z_z)


@ufunc(["float64(float64, float64, float64, float64)"])
def u_obgd_scale(alpha_v, delta, z_l1, kappa):  # pragma: no cover - compiled
    return obgd_scale(alpha_v, delta, z_l1, kappa)


@ufunc(["float64(float64, float64)"])
def u_implicit_eta(e_e, beta):  # pragma: no cover - compiled
    return implicit_eta(e_e, beta)


@ufunc(["float64(float64, float64, float64, float64)"])
def u_npg_step_size(alpha, eta, delta, w_psi):  # pragma: no cover - compiled
    return npg_step_size(alpha, eta, delta, w_psi)


@ufunc(["float64(float64, float64, float64)"])
def u_theorem1_norm(step, c, d):  # pragma: no cover - compiled
    return theorem1_norm(step, c, d)


@ufunc(["boolean(float64, float64)"])
def u_is_diverged(sum_of_squares, threshold):  # pragma: no cover - compiled
    return is_diverged(sum_of_squares, threshold)


@entry
def fourier_rows(obs, coefficients, low, inv_width, bounded, has_unbounded, count, mean, m2, x01_out, phi_out):
    """Normalised inputs and Fourier features of every row of ``obs`` (``x01_out``, ``phi_out``)."""
    order = 0
    for i in range(coefficients.shape[0]):
        for j in range(coefficients.shape[1]):
            order = max(order, coefficients[i, j])
    cos_table = np.empty((obs.shape[1], order + 1))
    sin_table = np.empty((obs.shape[1], order + 1))
    for i in range(obs.shape[0]):
        fourier_normalize(obs[i], low, inv_width, bounded, has_unbounded, count, mean, m2, x01_out[i])
        fourier_features(x01_out[i], coefficients, cos_table, sin_table, phi_out[i])


@entry
def standardize_rows(obs, dims, count, mean, m2, out):
    for i in range(obs.shape[0]):
        standardize(obs[i], dims, count, mean, m2, out[i], 0)


@entry
def welford_rows(obs, count, mean, m2):
    for i in range(obs.shape[0]):
        welford_update(obs[i], count, mean, m2)


@entry
def policy_rows(theta, obs, noise, sizes, activation, gaussian, sigma0, angle_dims, other_dims, obs_norm, action, psi,
                acts_out):  # fmt: skip
    """:func:`policy_sample` for every row (``theta``: one row per sample); ``acts_out`` keeps each row's
    layer inputs and output pre-activations (for the distribution's parameters)."""
    widest = 0
    for size in sizes:
        widest = max(widest, size)
    grad = np.empty(widest)
    grad_next = np.empty(widest)
    for i in range(obs.shape[0]):
        policy_sample(
            theta[i], obs[i], noise[i], sizes, activation, gaussian, sigma0, angle_dims, other_dims, obs_norm,
            acts_out[i], grad, grad_next, action[i], psi[i],
        )  # fmt: skip


@entry
def distribution_rows(theta, obs, sizes, activation, gaussian, sigma0, angle_dims, other_dims, obs_norm, acts, params):
    """The action distribution of every row: ``[mean, std, unit]`` per action dimension (Gaussian) or the
    probabilities (softmax); ``acts``: each row's layer inputs and output pre-activations."""
    n_out = sizes[sizes.shape[0] - 1]
    for i in range(obs.shape[0]):
        network_input(obs[i], angle_dims, other_dims, obs_norm, acts[i])
        mlp_forward(theta[i], sizes, activation, acts[i])
        out = output_offset(sizes)
        if gaussian:
            dim = n_out // 2
            for j in range(dim):
                params[i, j], params[i, dim + j], params[i, 2 * dim + j] = gaussian_head(
                    acts[i, out + j], acts[i, out + dim + j], sigma0
                )
        else:
            softmax(acts[i, out : out + n_out], params[i])


@entry
def mlp_forward_rows(theta, sizes, activation, acts):
    for i in range(acts.shape[0]):
        mlp_forward(theta[i], sizes, activation, acts[i])


@entry
def mlp_backward_rows(theta, sizes, activation, acts, grad, psi):
    widest = 0
    for size in sizes:
        widest = max(widest, size)
    grad_next = np.empty(widest)
    for i in range(acts.shape[0]):
        mlp_backward(theta[i], sizes, activation, acts[i], grad[i], grad_next, psi[i])


@entry
def init_theta_rows(keys, sizes, init_scale, sparsity, out):
    for i in range(keys.shape[0]):
        init_theta(keys[i], sizes, init_scale, sparsity, out[i])


@entry
def critic_rows(v, x, sizes, activation, acts, values, grads):
    """The critic network's value ``V(x_i)`` of every row of inputs ``x`` and its gradient in the flat
    parameters ``v`` (:func:`critic_value`); ``acts``: scratch of :func:`acts_size`."""
    widest = 0
    for size in sizes:
        widest = max(widest, size)
    grad = np.empty(widest)
    grad_next = np.empty(widest)
    for i in range(x.shape[0]):
        values[i] = critic_value(v, x[i], sizes, activation, acts, grad, grad_next, grads[i], True)


@entry
def action_noise_rows(keys, counters, gaussian, out):
    for i in range(keys.shape[0]):
        draw_action_noise(keys[i], counters[i], gaussian, out[i])


@entry
def uniform_rows(keys, stream, counters, out):
    for i in range(keys.shape[0]):
        out[i] = uniform(keys[i], stream, counters[i])
