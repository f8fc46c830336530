"""The policy network: the flat-parameter MLP's forward pass, ``psi = grad_theta log pi`` by hand (eqs. 1-2),
the action heads, sampling, and the initial parameters."""

from __future__ import annotations

import math
from collections import namedtuple

from sb3_i2nac.kernels._compile import kernel
from sb3_i2nac.kernels.basis import standardize
from sb3_i2nac.kernels.rng import STREAM_INIT, STREAM_SPARSE, uniform

#: hidden activations, by code (``policies.ACTIVATIONS`` order)
SIGMOID, TANH, RELU, LEAKY_RELU = 0, 1, 2, 3
#: added to an activation's code: every hidden layer normalises its pre-activations (layer normalisation without
#: a learned gain or bias, as Stream AC(lambda)'s networks do) before the activation (docs/math.md, "Layer
#: normalisation")
LAYER_NORM = 16
#: the slope of leaky ReLU below zero (PyTorch's default)
LEAKY_SLOPE = 0.01
#: added to the variance under the square root of layer normalisation (PyTorch's default)
LAYER_NORM_EPS = 1e-5
#: the policy network as the kernels read it (``policies.I2NACPolicy.kernel_args``): layer sizes, activation
#: code, Gaussian (else softmax), sigma0, the angle dims and the others, and the input normaliser
#: ``(normalize, count, mean, M2)``
PolicyNet = namedtuple("PolicyNet", "sizes activation gaussian sigma0 angle_dims other_dims obs_norm")
#: the critic as the kernels read it (``policies.I2NACPolicy.critic_kernel_args``): layer sizes over its input
#: (empty: the paper's linear critic ``V = v^T phi``), the activation's code, the input's code (0 the Fourier
#: features, 1 the standardised observation, :func:`sb3_i2nac.i2nac_kernels.critic_input`), every obs dim
CriticNet = namedtuple("CriticNet", "sizes activation features all_dims")


@kernel
def sigmoid(x):
    """Logistic function ``1 / (1 + exp(-x))`` (exp of a large ``-x`` is inf: the result 0, never nan)."""
    return 1.0 / (1.0 + math.exp(-x))


@kernel
def base_activation(activation):
    """The activation's own code: ``activation`` without :data:`LAYER_NORM`."""
    return activation - LAYER_NORM if activation >= LAYER_NORM else activation


@kernel
def activate(activation, x):
    """The activation of code ``activation`` (:data:`LAYER_NORM` not included) at ``x``."""
    if activation == SIGMOID:
        return sigmoid(x)
    if activation == TANH:
        return math.tanh(x)
    if activation == LEAKY_RELU:
        return x if x > 0.0 else LEAKY_SLOPE * x
    return x if x > 0.0 else 0.0


@kernel
def activation_derivative(activation, y):
    """The activation's derivative in terms of its output ``y`` (code without :data:`LAYER_NORM`)."""
    if activation == SIGMOID:
        return y * (1.0 - y)
    if activation == TANH:
        return 1.0 - y * y
    if activation == LEAKY_RELU:
        return 1.0 if y > 0.0 else LEAKY_SLOPE
    return 1.0 if y > 0.0 else 0.0


@kernel
def acts_size(sizes, activation):
    """Length of a network's ``acts`` (:func:`mlp_forward`): every layer's input and the output units
    (``sum(sizes)``), then, with :data:`LAYER_NORM`, each hidden layer's normalised pre-activations and their
    ``sigma`` (``sizes[l] + 1`` for each hidden layer ``l``)."""
    total = 0
    for size in sizes:
        total += size
    if activation >= LAYER_NORM:
        for layer in range(1, sizes.shape[0] - 1):
            total += sizes[layer] + 1
    return total


@kernel
def output_offset(sizes):
    """Where the output units start in ``acts``: after every layer's input (``sum(sizes[:-1])``)."""
    total = 0
    for layer in range(sizes.shape[0] - 1):
        total += sizes[layer]
    return total


@kernel
def layer_norm_forward(acts, at, n, stats, activation):
    """Layer normalisation of the pre-activations ``x = acts[at : at + n]`` then the activation, in place:
    ``y_hat = (x - mean(x)) / sigma`` with ``sigma = sqrt(var(x) + eps)`` (the biased variance), kept with
    ``sigma`` at ``acts[stats : stats + n + 1]`` for :func:`layer_norm_backward`; ``acts[at + j] =
    act(y_hat_j)``."""
    mean = 0.0
    for j in range(n):
        mean += acts[at + j]
    mean /= n
    var = 0.0
    for j in range(n):
        d = acts[at + j] - mean
        var += d * d
    sigma = math.sqrt(var / n + LAYER_NORM_EPS)
    for j in range(n):
        y_hat = (acts[at + j] - mean) / sigma
        acts[stats + j] = y_hat
        acts[at + j] = activate(activation, y_hat)
    acts[stats + n] = sigma


@kernel
def layer_norm_backward(grad, n, acts, stats):
    """``grad`` (d/d y_hat of :func:`layer_norm_forward`'s ``n`` units) becomes d/d x, in place:
    ``(g - mean(g) - y_hat mean(g y_hat)) / sigma`` (docs/math.md, "Layer normalisation")."""
    g_mean = 0.0
    gy_mean = 0.0
    for i in range(n):
        g_mean += grad[i]
        gy_mean += grad[i] * acts[stats + i]
    g_mean /= n
    gy_mean /= n
    inv_sigma = 1.0 / acts[stats + n]
    for i in range(n):
        grad[i] = (grad[i] - g_mean - acts[stats + i] * gy_mean) * inv_sigma


@kernel
def dense_forward(theta, start, n_in, n_out, activation, hidden, acts, off, stats):
    """One layer: ``acts[off + n_in + j] = act(W_j . acts[off : off + n_in] + b_j)`` (linear unless
    ``hidden``), with ``W`` (row-major ``(n_out, n_in)``) then ``b`` at ``theta[start:]``. A hidden layer
    with :data:`LAYER_NORM` normalises first (:func:`layer_norm_forward`, its statistics at ``acts[stats:]``)."""
    nxt = off + n_in
    bias = start + n_in * n_out
    normed = hidden and activation >= LAYER_NORM
    if normed:
        hidden = False  # the linear units first, normalised and activated below
    # four rows at a time: four independent running sums (each still summed in the order i = 0, 1, ..., so
    # every unit's value is the one-row loop's, bit for bit), which a core runs in parallel instead of
    # waiting on one chain of dependent additions
    j = 0
    while j + 4 <= n_out:
        r0 = start + j * n_in
        r1 = r0 + n_in
        r2 = r1 + n_in
        r3 = r2 + n_in
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        s3 = 0.0
        for i in range(n_in):
            x = acts[off + i]
            s0 += theta[r0 + i] * x
            s1 += theta[r1 + i] * x
            s2 += theta[r2 + i] * x
            s3 += theta[r3 + i] * x
        o0 = s0 + theta[bias + j]
        o1 = s1 + theta[bias + j + 1]
        o2 = s2 + theta[bias + j + 2]
        o3 = s3 + theta[bias + j + 3]
        acts[nxt + j] = activate(activation, o0) if hidden else o0
        acts[nxt + j + 1] = activate(activation, o1) if hidden else o1
        acts[nxt + j + 2] = activate(activation, o2) if hidden else o2
        acts[nxt + j + 3] = activate(activation, o3) if hidden else o3
        j += 4
    for jj in range(j, n_out):
        s = 0.0
        row = start + jj * n_in
        for i in range(n_in):
            s += theta[row + i] * acts[off + i]
        o = s + theta[bias + jj]
        acts[nxt + jj] = activate(activation, o) if hidden else o
    if normed:
        layer_norm_forward(acts, nxt, n_out, stats, base_activation(activation))


@kernel
def dense_backward(theta, start, n_in, n_out, activation, acts, off, grad, grad_next, psi, propagate, stats_in):
    """One layer of the chain rule: ``d/db = grad``, ``d/dW = grad acts_in^T`` into ``psi``; if ``propagate``,
    ``grad`` becomes the gradient w.r.t. the layer's input pre-activations, ``(W^T grad) * act'(acts_in)``,
    then, with :data:`LAYER_NORM`, through the input layer's normalisation (statistics at ``acts[stats_in:]``)."""
    bias = start + n_in * n_out
    for j in range(n_out):
        g = grad[j]
        psi[bias + j] = g
        row = start + j * n_in
        for i in range(n_in):
            psi[row + i] = g * acts[off + i]
    if propagate:
        # W^T grad with the inner loop over a row of W (contiguous); each sum in the order j = 0, 1, ...
        # four rows at a time, each sum still in the order j = 0, 1, ... (the one-row loop's value, bit for bit)
        for i in range(n_in):
            grad_next[i] = 0.0
        j = 0
        while j + 4 <= n_out:
            g0 = grad[j]
            g1 = grad[j + 1]
            g2 = grad[j + 2]
            g3 = grad[j + 3]
            r0 = start + j * n_in
            r1 = r0 + n_in
            r2 = r1 + n_in
            r3 = r2 + n_in
            for i in range(n_in):
                t = grad_next[i]
                t += theta[r0 + i] * g0
                t += theta[r1 + i] * g1
                t += theta[r2 + i] * g2
                t += theta[r3 + i] * g3
                grad_next[i] = t
            j += 4
        for jj in range(j, n_out):
            g = grad[jj]
            row = start + jj * n_in
            for i in range(n_in):
                grad_next[i] += theta[row + i] * g
        base = base_activation(activation)
        for i in range(n_in):
            grad[i] = grad_next[i] * activation_derivative(base, acts[off + i])
        if activation >= LAYER_NORM:
            layer_norm_backward(grad, n_in, acts, stats_in)


@kernel
def is_paper_network(sizes):
    """The paper's network, (cos q, sin q, qdot) -> 10 -> [mu, sigma]: the layer kernels get its sizes as
    constants (the compiler unrolls their loops); any other network runs the same kernels with runtime sizes."""
    return sizes.shape[0] == 3 and sizes[0] == 3 and sizes[1] == 10 and sizes[2] == 2


@kernel
def mlp_forward(theta, sizes, activation, acts):
    """Forward pass of the flat-parameter MLP. ``acts`` holds every layer's input then the output
    pre-activations, concatenated (``sum(sizes)`` entries), then, with :data:`LAYER_NORM`, each hidden layer's
    normalisation statistics (length :func:`acts_size`); its first ``sizes[0]`` entries are the input.

    Layer ``l`` maps ``sizes[l]`` to ``sizes[l+1]`` units with ``W_l`` (row-major ``(out, in)``) then ``b_l``
    in ``theta``; hidden layers use ``activation`` (after layer normalisation with :data:`LAYER_NORM`), the
    output is linear.
    """
    if activation < LAYER_NORM and is_paper_network(sizes):
        dense_forward(theta, 0, 3, 10, activation, True, acts, 0, 0)
        dense_forward(theta, 40, 10, 2, activation, False, acts, 3, 0)
        return
    n_layers = sizes.shape[0] - 1
    p = 0
    off = 0
    stats = output_offset(sizes) + sizes[n_layers]
    for layer in range(n_layers):
        n_in = sizes[layer]
        n_out = sizes[layer + 1]
        dense_forward(theta, p, n_in, n_out, activation, layer < n_layers - 1, acts, off, stats)
        p += n_in * n_out + n_out
        off += n_in
        stats += n_out + 1


@kernel
def mlp_backward(theta, sizes, activation, acts, grad, grad_next, psi):
    """``psi = d(scalar)/d theta`` from ``grad`` = d(scalar)/d output (first ``sizes[-1]`` entries; overwritten),
    by the chain rule through :func:`mlp_forward`'s ``acts``. ``grad_next``: scratch of ``max(sizes)``."""
    if activation < LAYER_NORM and is_paper_network(sizes):
        dense_backward(theta, 40, 10, 2, activation, acts, 3, grad, grad_next, psi, True, 0)
        dense_backward(theta, 0, 3, 10, activation, acts, 0, grad, grad_next, psi, False, 0)
        return
    n_layers = sizes.shape[0] - 1
    p_end = psi.shape[0]
    off_end = output_offset(sizes)
    stats_end = acts_size(sizes, activation)  # the end of the last hidden layer's statistics (if normalised)
    for layer in range(n_layers - 1, -1, -1):
        n_in = sizes[layer]
        n_out = sizes[layer + 1]
        start = p_end - n_out - n_in * n_out
        off = off_end - n_in
        stats_in = stats_end - n_in - 1  # the input's statistics: hidden layer ``layer`` (``layer`` > 0)
        dense_backward(theta, start, n_in, n_out, activation, acts, off, grad, grad_next, psi, layer > 0, stats_in)
        p_end = start
        off_end = off
        stats_end = stats_in


@kernel
def critic_value(v, x, sizes, activation, acts, grad, grad_next, grad_v, with_gradient):
    """The critic network's value ``V(x) = v_out . h(x) + b_out`` (:func:`mlp_forward` with one linear output
    unit, the value head, over the hidden layers ``h``) of the input ``x`` (the Fourier features or the
    standardised observation), and, if ``with_gradient``, ``grad_v = dV/dv`` over all its weights (the
    critic trace's increment, :func:`mlp_backward` with ``dV/d out = 1``)."""
    n_in = sizes[0]
    for j in range(n_in):
        acts[j] = x[j]
    mlp_forward(v, sizes, activation, acts)
    value = acts[output_offset(sizes)]
    if with_gradient:
        grad[0] = 1.0
        mlp_backward(v, sizes, activation, acts, grad, grad_next, grad_v)
    return value


@kernel
def gaussian_head(o_mu, o_sigma, sigma0):
    """``(mean, std, unit)`` of one Gaussian action dimension: ``tanh(o_mu)``, ``sigmoid(o_sigma) + sigma0``."""
    unit = sigmoid(o_sigma)
    return math.tanh(o_mu), unit + sigma0, unit


@kernel
def softmax(units, probs):
    """``probs = softmax(units)`` (shifted by the maximum; ``probs`` may be longer than ``units``)."""
    n = units.shape[0]
    top = units[0]
    for j in range(1, n):
        top = max(top, units[j])
    total = 0.0
    for j in range(n):
        probs[j] = math.exp(units[j] - top)
        total += probs[j]
    for j in range(n):
        probs[j] = probs[j] / total


@kernel
def network_input(obs, angle_dims, other_dims, obs_norm, acts):
    """The network input in ``acts[:in]``: ``cos`` then ``sin`` of each angle dimension, then the others —
    raw, or standardised by the running statistics if ``obs_norm = (normalize, count, mean, M2)`` says so
    (:func:`sb3_i2nac.kernels.basis.standardize`)."""
    na = angle_dims.shape[0]
    for j in range(na):
        acts[j] = math.cos(obs[angle_dims[j]])
        acts[na + j] = math.sin(obs[angle_dims[j]])
    normalize, count, mean, m2 = obs_norm
    if normalize:
        standardize(obs, other_dims, count, mean, m2, acts, 2 * na)
    else:
        for j in range(other_dims.shape[0]):
            acts[2 * na + j] = obs[other_dims[j]]


@kernel
def policy_sample(theta, obs, noise, sizes, activation, gaussian, sigma0, angle_dims, other_dims, obs_norm,
                  acts, grad, grad_next, action, psi):  # fmt: skip
    """Sample an action of ``pi(.|s; theta)`` with the given noise and compute ``psi = grad_theta log pi``.

    Gaussian head (``gaussian``; output ``[o_mu, o_sigma]``): ``mu = tanh(o_mu)``, ``sigma = sigmoid(o_sigma)
    + sigma0``, ``a = mu + sigma noise``; ``d log pi / d o`` is Remark 1's ``psi_mu = (a - mu)/sigma^2`` and
    ``psi_sigma = ((a - mu)^2 - sigma^2)/sigma^3`` times ``tanh'`` and ``sigmoid'``. Softmax head: inverse-CDF
    sample with the uniform ``noise[0]`` (``a = #{i < n-1 : cdf_i <= u}``), ``d log pi / d o = onehot(a) - p``.
    Returns the sum of sigma over action dimensions (0 for softmax); ``action`` gets the sample (normalised
    range; the index as a float for softmax).
    """
    network_input(obs, angle_dims, other_dims, obs_norm, acts)
    mlp_forward(theta, sizes, activation, acts)
    n_out = sizes[sizes.shape[0] - 1]
    out = output_offset(sizes)
    std_sum = 0.0
    if gaussian:
        dim = n_out // 2
        for j in range(dim):
            mean, std, unit = gaussian_head(acts[out + j], acts[out + dim + j], sigma0)
            a = mean + std * noise[j]
            action[j] = a
            diff = a - mean
            var = std * std
            grad[j] = diff / var * (1.0 - mean * mean)
            grad[dim + j] = (diff * diff - var) / (var * std) * unit * (1.0 - unit)
            std_sum += std
    else:
        softmax(acts[out : out + n_out], grad)  # probabilities, then d log pi / d o in place
        cdf = 0.0
        index = 0
        for j in range(n_out - 1):
            cdf += grad[j]
            if cdf <= noise[0]:
                index += 1
        action[0] = float(index)
        for j in range(n_out):
            grad[j] = (1.0 if j == index else 0.0) - grad[j]
    mlp_backward(theta, sizes, activation, acts, grad, grad_next, psi)
    return std_sum


#: 0.5 log(2 pi): the constant of a unit Gaussian's -log density
HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


@kernel
def neg_log_prob(acts, sizes, gaussian, sigma0, noise, action):
    """``-log pi(a|s)`` of the sample :func:`policy_sample` just drew (its output units still in ``acts``):
    Gaussian ``sum_j log sigma_j + noise_j^2 / 2 + log(2 pi) / 2`` (``(a_j - mu_j) / sigma_j = noise_j``;
    the density of the unclipped sample), softmax ``logsumexp(o) - o_a``."""
    n_out = sizes[sizes.shape[0] - 1]
    out = output_offset(sizes)
    total = 0.0
    if gaussian:
        dim = n_out // 2
        for j in range(dim):
            std = gaussian_head(acts[out + j], acts[out + dim + j], sigma0)[1]
            total += math.log(std) + 0.5 * noise[j] * noise[j] + HALF_LOG_2PI
    else:
        top = acts[out]
        for j in range(1, n_out):
            top = max(top, acts[out + j])
        sum_exp = 0.0
        for j in range(n_out):
            sum_exp += math.exp(acts[out + j] - top)
        total = top + math.log(sum_exp) - acts[out + int(action[0])]
    return total


@kernel
def init_theta(key, sizes, init_scale, sparsity, out):
    """Initial parameters: hidden weights ``U(-1/sqrt(fan_in), 1/sqrt(fan_in))`` (PyTorch's default), output
    weights that times ``init_scale``, biases zero; uniform ``i`` is element ``i`` of the key's init stream.
    ``sparsity`` > 0: each weight is zero with that probability (uniform ``i`` of the key's sparse stream
    below it), as Stream AC(lambda)'s sparse initialisation zeroes that fraction of each unit's inputs."""
    n_layers = sizes.shape[0] - 1
    p = 0
    for layer in range(n_layers):
        n_in = sizes[layer]
        n_out = sizes[layer + 1]
        bound = 1.0 / math.sqrt(n_in)
        scale = init_scale if layer == n_layers - 1 else 1.0
        for i in range(n_in * n_out):
            out[p + i] = (uniform(key, STREAM_INIT, p + i) * 2.0 - 1.0) * bound * scale
            if sparsity > 0.0 and uniform(key, STREAM_SPARSE, p + i) < sparsity:
                out[p + i] = 0.0
        for j in range(n_out):
            out[p + n_in * n_out + j] = 0.0
        p += n_in * n_out + n_out
