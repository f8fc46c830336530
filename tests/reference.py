"""A plain torch reference of the policy network, used by the tests only as an independent oracle.

Copied from the array-generic code the compiled kernels replaced (``git show HEAD:sb3_i2nac/policies.py``
before the move to :mod:`sb3_i2nac.kernels`), reduced to torch: the forward pass over a flat ``theta``, the
Gaussian and softmax heads and ``log pi``. Torch autograd of :func:`log_prob` is what the kernels' hand-derived
``psi`` is checked against. It deliberately uses the old formulas (``sigmoid(x) = (1 + tanh(x / 2)) / 2``,
batched matrix products, ``log_softmax``-free softmax), so the two agree only to rounding (~1e-15 relative).

Everything takes numpy arrays or torch tensors and computes in float64 torch; ``theta`` may be shared
(shape ``(P,)``) or per sample (``(*batch, P)``).
"""

from __future__ import annotations

import math
from typing import Any

import torch as th

LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


def as_f64(x: Any) -> th.Tensor:
    """``x`` as a float64 tensor (a tensor keeps its autograd graph)."""
    if isinstance(x, th.Tensor):
        return x.to(th.float64)
    return th.as_tensor(x, dtype=th.float64)


def sigmoid(x: th.Tensor) -> th.Tensor:
    return 0.5 * (1.0 + th.tanh(0.5 * x))


def activate(name: str, x: th.Tensor) -> th.Tensor:
    if name == "sigmoid":
        return sigmoid(x)
    if name == "tanh":
        return th.tanh(x)
    if name == "relu":
        return x * (x > 0)
    if name == "leaky_relu":
        return th.nn.functional.leaky_relu(x, 0.01)
    raise AssertionError(name)


def layers(sizes: tuple[int, ...], theta: th.Tensor) -> list[tuple[th.Tensor, th.Tensor]]:
    """Views ``(W, b)`` into ``theta`` of shape ``(*batch, P)``: ``W`` is ``(*batch, out, in)`` (row-major)."""
    batch = tuple(theta.shape[:-1])
    out, start = [], 0
    for n_in, n_out in zip(sizes[:-1], sizes[1:], strict=True):
        weight = theta[..., start : start + n_in * n_out].reshape(*batch, n_out, n_in)
        start += n_in * n_out
        bias = theta[..., start : start + n_out]
        start += n_out
        out.append((weight, bias))
    assert start == theta.shape[-1], "theta does not match the layer sizes"
    return out


def mlp_forward(
    sizes: tuple[int, ...], activation: str, theta: Any, x: Any, layer_norm: bool = False
) -> tuple[th.Tensor, list[th.Tensor]]:
    """``(output pre-activations, inputs of every layer)``; hidden layers use ``activation`` (after torch's
    ``layer_norm`` without gain or bias, eps 1e-5, if ``layer_norm``), the output is linear."""
    theta, h = as_f64(theta), as_f64(x)
    weights = layers(sizes, theta)
    inputs = []
    for i, (weight, bias) in enumerate(weights):
        inputs.append(h)
        o = (weight @ h[..., None])[..., 0] + bias
        if i < len(weights) - 1 and layer_norm:
            o = th.nn.functional.layer_norm(o, (o.shape[-1],))
        h = activate(activation, o) if i < len(weights) - 1 else o
    return h, inputs


def network_input(obs: Any, angle_dims: tuple[int, ...]) -> th.Tensor:
    """``cos`` then ``sin`` of every angle dimension, then the other dimensions in order."""
    obs = as_f64(obs)
    if not angle_dims:
        return obs
    others = [i for i in range(obs.shape[-1]) if i not in angle_dims]
    angles = obs[..., list(angle_dims)]
    return th.cat([th.cos(angles), th.sin(angles), obs[..., others]], dim=-1)


def gaussian_head(out: th.Tensor, sigma0: float) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
    """``(mean, std, sigmoid unit)`` from the output ``[o_mu, o_sigma]``: ``tanh``, ``sigmoid + sigma0``."""
    dim = out.shape[-1] // 2
    unit = sigmoid(out[..., dim:])
    return th.tanh(out[..., :dim]), unit + sigma0, unit


def softmax(out: th.Tensor) -> th.Tensor:
    ex = th.exp(out - out.amax(-1, keepdim=True))
    return ex / ex.sum(-1)[..., None]


def gaussian_log_prob(action: Any, mean: th.Tensor, std: th.Tensor) -> th.Tensor:
    z = (as_f64(action) - mean) / std
    return th.sum(-th.log(std) - 0.5 * z * z - LOG_SQRT_2PI, dim=-1)


def categorical_log_prob(action: Any, probs: th.Tensor) -> th.Tensor:
    index = th.as_tensor(action).long()[..., None]
    return th.log(th.gather(probs, -1, index)[..., 0])


def distribution_params(policy: Any, theta: Any, obs: Any) -> tuple[th.Tensor, ...]:
    """``(mean, std, unit)`` (Box) or ``(probs,)`` (Discrete) of an :class:`~sb3_i2nac.policies.I2NACPolicy`,
    from its public description only (layer sizes, activation, angle dimensions, sigma0)."""
    x = network_input(obs, tuple(policy.angle_dims))
    out, _ = mlp_forward(tuple(policy.layout.sizes), policy.layout.activation, theta, x, policy.layout.layer_norm)
    if policy.is_discrete:
        return (softmax(out),)
    return gaussian_head(out, policy.sigma0)


def log_prob(policy: Any, theta: Any, obs: Any, action: Any) -> th.Tensor:
    """``log pi(a|s; theta)``; ``action`` in the normalised range (Box) or integer indices (Discrete)."""
    params = distribution_params(policy, theta, obs)
    if policy.is_discrete:
        return categorical_log_prob(action, params[0])
    return gaussian_log_prob(action, params[0], params[1])
