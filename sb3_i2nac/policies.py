"""Policies of the incremental natural actor-critic family, with hand-derived compatible features.

The policy is a small fully connected network whose parameters are one flat vector ``theta`` (so that the
NPG estimate ``w`` and the compatible features ``psi = grad_theta log pi(a|s)`` are vectors of the same
length, as in eq. (1) of the paper). The forward pass and ``psi`` for one sample are written once, as
array-generic functions (numpy or torch, any leading batch shape), with the backward pass derived by hand:
the SB3 driver calls them with numpy on the CPU at every environment step, the population engine with
torch tensors of shape ``(K, ...)``. A test checks ``psi`` against finite differences of ``log pi``.

Action distributions:

- Box actions (any dimension): diagonal Gaussian with state-dependent mean and standard deviation (the
  paper's network): the output layer has ``2 * action_dim`` units, ``mean = tanh(o_mu)`` in the normalised
  action range ``[-1, 1]``, ``std = sigmoid(o_sigma) + sigma0``. Samples are drawn in the normalised range,
  ``psi`` is that of the unclipped sample, and the env receives the sample rescaled to the space's bounds
  and clipped (unbounded spaces receive it unscaled).
- Discrete actions: softmax over the output units.

Angle embedding: the network input replaces each observation dimension listed in ``angle_dims`` by
``(cos, sin)`` of it. ``angle_dims="auto"`` picks the dimensions whose bounds are exactly ``[-pi, pi]``, so
the paper's pendulum (observation ``(q, qdot)``) gets the paper's input ``(cos q, sin q, qdot)``, while envs
that already observe ``cos``/``sin`` (Pendulum-v1, Acrobot-v1) are left as they are.

The critic's linear weights ``v`` over a Fourier basis (:mod:`sb3_i2nac.fourier`) live in the policy too, so
``predict_values`` works as in SB3 and ``v`` and the normaliser are saved with the policy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from torch import nn

from sb3_i2nac._array import ops
from sb3_i2nac.fourier import DEFAULT_MAX_FEATURES, FourierBasis

Array = Any

ACTIVATIONS = ("sigmoid", "tanh", "relu")


def sigmoid(x: Array) -> Array:
    """Logistic function, as ``(1 + tanh(x / 2)) / 2`` (no overflow for large ``|x|``)."""
    return 0.5 * (1.0 + ops(x).tanh(0.5 * x))


def activate(name: str, x: Array) -> Array:
    if name == "sigmoid":
        return sigmoid(x)
    if name == "tanh":
        return ops(x).tanh(x)
    return x * (x > 0)


def activation_derivative(name: str, y: Array) -> Array:
    """Derivative of the activation, written in terms of its output ``y``."""
    if name == "sigmoid":
        return y * (1.0 - y)
    if name == "tanh":
        return 1.0 - y * y
    return 1.0 * (y > 0)


@dataclass(frozen=True)
class MlpLayout:
    """Where each layer's weights sit in the flat parameter vector ``theta``.

    Layer ``i`` maps ``sizes[i]`` inputs to ``sizes[i + 1]`` outputs: ``W_i`` (row-major, shape
    ``(out, in)``) followed by ``b_i``. Hidden layers use ``activation``; the output layer is linear (the
    distribution head applies its own squashing).
    """

    sizes: tuple[int, ...]
    activation: str

    @property
    def num_params(self) -> int:
        return sum((i + 1) * o for i, o in zip(self.sizes[:-1], self.sizes[1:], strict=True))

    def layers(self, theta: Array) -> list[tuple[Array, Array]]:
        """Views ``(W, b)`` into ``theta`` of shape ``(*batch, P)``: ``W`` is ``(*batch, out, in)``."""
        batch = tuple(theta.shape[:-1])
        out, start = [], 0
        for n_in, n_out in zip(self.sizes[:-1], self.sizes[1:], strict=True):
            weight = theta[..., start : start + n_in * n_out].reshape(*batch, n_out, n_in)
            start += n_in * n_out
            bias = theta[..., start : start + n_out]
            start += n_out
            out.append((weight, bias))
        return out


def mlp_forward(layout: MlpLayout, layers: list[tuple[Array, Array]], x: Array) -> tuple[Array, list[Array]]:
    """Forward pass: ``(output pre-activations, inputs of every layer)`` for ``x`` of shape ``(*batch, in)``.

    ``layers`` is ``layout.layers(theta)``; ``theta`` may be shared (shape ``(P,)``) or per sample
    (shape ``(*batch, P)``).
    """
    inputs = []
    h = x
    last = len(layers) - 1
    for i, (weight, bias) in enumerate(layers):
        inputs.append(h)
        o = (weight @ h[..., None])[..., 0] + bias
        h = activate(layout.activation, o) if i < last else o
    return h, inputs


def mlp_backward(layout: MlpLayout, layers: list[tuple[Array, Array]], inputs: list[Array], grad_out: Array) -> Array:
    """Gradient w.r.t. the flat ``theta`` of a scalar whose gradient w.r.t. the output is ``grad_out``.

    :return: shape ``(*batch, P)``, laid out like ``theta``
    """
    xp = ops(grad_out)
    batch = tuple(grad_out.shape[:-1])
    pieces: list[Array] = []
    g = grad_out
    for i in range(len(layers) - 1, -1, -1):
        weight, _ = layers[i]
        h = inputs[i]
        pieces.append(g)  # d/d b_i
        pieces.append((g[..., :, None] * h[..., None, :]).reshape(*batch, -1))  # d/d W_i (outer product)
        if i > 0:
            g = (weight.mT @ g[..., None])[..., 0] * activation_derivative(layout.activation, h)
    return xp.concat(pieces[::-1], axis=-1)


# --- distribution heads: log pi and its gradient w.r.t. the network output ---------------------------------

LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


def gaussian_head(out: Array, sigma0: float) -> tuple[Array, Array, Array]:
    """``(mean, std, sigmoid unit)`` of the diagonal Gaussian from the output ``[o_mu, o_sigma]``."""
    dim = out.shape[-1] // 2
    unit = sigmoid(out[..., dim:])
    return ops(out).tanh(out[..., :dim]), unit + sigma0, unit


def gaussian_log_prob(action: Array, mean: Array, std: Array) -> Array:
    """``log pi(a|s)`` of the diagonal Gaussian (summed over action dimensions)."""
    xp = ops(action)
    z = (action - mean) / std
    return xp.sum(-xp.log(std) - 0.5 * z * z - LOG_SQRT_2PI, axis=-1)


def gaussian_grad_out(action: Array, mean: Array, std: Array, unit: Array) -> Array:
    """``d log pi / d [o_mu, o_sigma]``: Remark 1's ``psi_mu = (a - mu)/sigma^2``,
    ``psi_sigma = ((a - mu)^2 - sigma^2)/sigma^3``, times ``tanh'`` and ``sigmoid'``."""
    diff = action - mean
    var = std * std
    d_mean = diff / var * (1.0 - mean * mean)
    d_std = (diff * diff - var) / (var * std) * unit * (1.0 - unit)
    return ops(action).concat([d_mean, d_std], axis=-1)


def softmax(out: Array) -> Array:
    xp = ops(out)
    shifted = out - (out.max(-1, keepdims=True) if xp.name == "numpy" else out.amax(-1, keepdim=True))
    ex = xp.exp(shifted)
    return ex / ex.sum(-1)[..., None]


def categorical_grad_out(action: Array, probs: Array) -> Array:
    """``d log softmax(o)_a / d o = onehot(a) - p``; ``action`` holds integer indices, shape ``batch``."""
    n = probs.shape[-1]
    xp = ops(probs)
    if xp.name == "numpy":
        onehot = (np.arange(n) == np.asarray(action)[..., None]).astype(probs.dtype)
    else:
        onehot = (th.arange(n, device=probs.device) == action[..., None]).to(probs.dtype)
    return onehot - probs


def categorical_log_prob(action: Array, probs: Array) -> Array:
    xp = ops(probs)
    if xp.name == "numpy":
        picked = np.take_along_axis(probs, np.asarray(action)[..., None].astype(np.int64), axis=-1)[..., 0]
    else:
        picked = th.gather(probs, -1, action[..., None].long())[..., 0]
    return xp.log(picked)


# --- the SB3 policy --------------------------------------------------------------------------------------


def resolve_angle_dims(observation_space: spaces.Box, angle_dims: str | list[int] | tuple[int, ...]) -> tuple:
    """The observation dimensions embedded as ``(cos, sin)``: "auto" = those bounded exactly by ``[-pi, pi]``."""
    low = np.asarray(observation_space.low, dtype=np.float64).reshape(-1)
    high = np.asarray(observation_space.high, dtype=np.float64).reshape(-1)
    if angle_dims == "auto":
        return tuple(
            int(i)
            for i in range(low.shape[0])
            if np.isclose(low[i], -np.pi, atol=1e-6) and np.isclose(high[i], np.pi, atol=1e-6)
        )
    if isinstance(angle_dims, str):
        raise ValueError(f"angle_dims must be 'auto' or a list of observation indices, got {angle_dims!r}")
    dims = tuple(int(i) for i in angle_dims)
    for i in dims:
        if not 0 <= i < low.shape[0]:
            raise ValueError(f"angle_dims: index {i} is outside the observation's {low.shape[0]} dimensions")
    return dims


class I2NACPolicy(BasePolicy):
    """The actor (flat-parameter MLP, Gaussian or softmax head) and the Fourier critic of I2NAC/INAC.

    Default: the paper's network — one hidden layer of 10 sigmoid units; mean head tanh; standard deviation
    head sigmoid + sigma0 (0.01), both state dependent.

    :param observation_space: a 1-D Box
    :param action_space: a Box (diagonal Gaussian) or Discrete (softmax)
    :param lr_schedule: unused (the step sizes belong to the algorithm); kept for SB3's signature
    :param net_arch: hidden layer sizes (default ``[10]``, the paper's)
    :param activation_fn: hidden activation: "sigmoid" (paper), "tanh" or "relu"
    :param sigma0: constant added to the standard deviation unit (paper: 0.01), > 0
    :param angle_dims: observation indices fed to the network as ``(cos, sin)``; "auto" (see module doc)
    :param fourier_order: order of the Fourier critic basis (paper: 7)
    :param fourier_coupling: "auto", None (full basis) or max non-zero coefficients per feature
    :param fourier_bounds: optional ``(low, high)`` for the critic's normalisation, overriding the space's
    :param max_fourier_features: cap on the critic's feature count
    :param init_scale: scale of the initial output-layer weights (hidden layers use PyTorch's default)
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Any = None,
        net_arch: list[int] | tuple[int, ...] = (10,),
        activation_fn: str = "sigmoid",
        sigma0: float = 0.01,
        angle_dims: str | list[int] = "auto",
        fourier_order: int = 7,
        fourier_coupling: int | str | None = "auto",
        fourier_bounds: tuple[Any, Any] | None = None,
        max_fourier_features: int = DEFAULT_MAX_FEATURES,
        init_scale: float = 0.1,
        use_sde: bool = False,
    ) -> None:
        check_spaces(observation_space, action_space)
        if use_sde:
            raise ValueError("use_sde is not supported by I2NAC/INAC policies")
        super().__init__(observation_space, action_space, squash_output=False)
        net_arch = [int(n) for n in net_arch]
        if any(n < 1 for n in net_arch):
            raise ValueError(f"net_arch: every hidden layer needs >= 1 unit, got {net_arch}")
        if activation_fn not in ACTIVATIONS:
            raise ValueError(f"activation_fn must be one of {ACTIVATIONS}, got {activation_fn!r}")
        if not sigma0 > 0:
            raise ValueError(f"sigma0 must be > 0 (it keeps psi finite), got {sigma0}")
        self.net_arch = net_arch
        self.activation_fn = activation_fn
        self.sigma0 = float(sigma0)
        self.angle_dims_arg = angle_dims
        self.angle_dims = resolve_angle_dims(observation_space, angle_dims)
        self.fourier_order = fourier_order
        self.fourier_coupling = fourier_coupling
        self.fourier_bounds = fourier_bounds
        self.max_fourier_features = max_fourier_features
        self.init_scale = float(init_scale)

        obs_dim = int(np.prod(observation_space.shape))
        self.obs_dim = obs_dim
        self._angle_index = list(self.angle_dims)
        self._other_index = [i for i in range(obs_dim) if i not in self.angle_dims]
        self.input_dim = obs_dim + len(self.angle_dims)
        self.is_discrete = isinstance(action_space, spaces.Discrete)
        if self.is_discrete:
            self.action_dim = 1
            out_dim = int(action_space.n)
        else:
            self.action_dim = int(np.prod(action_space.shape))
            out_dim = 2 * self.action_dim
            low = np.asarray(action_space.low, dtype=np.float64)
            high = np.asarray(action_space.high, dtype=np.float64)
            finite = np.isfinite(low) & np.isfinite(high)
            # env action = center + half_range * a for bounded dims; a itself for unbounded ones
            low0, high0 = np.where(finite, low, 0.0), np.where(finite, high, 0.0)
            self._action_center = (low0 + high0) / 2.0
            self._action_half_range = np.where(finite, (high0 - low0) / 2.0, 1.0)
            self._action_low, self._action_high = low, high
        self.layout = MlpLayout((self.input_dim, *net_arch, out_dim), activation_fn)
        self.theta = nn.Parameter(self.initial_theta(), requires_grad=False)

        self.value_basis = FourierBasis(
            observation_space.low,
            observation_space.high,
            order=fourier_order,
            coupling=fourier_coupling,
            max_features=max_fourier_features,
            bounds=fourier_bounds,
        )
        self.value_weights = nn.Parameter(
            th.zeros(self.value_basis.num_features, dtype=th.float64), requires_grad=False
        )

    def initial_theta(
        self, batch: tuple[int, ...] = (), generator: th.Generator | None = None, device: Any = None
    ) -> th.Tensor:
        """Draw initial parameters, shape ``(*batch, P)``: hidden weights ``U(-1/sqrt(fan_in), 1/sqrt(fan_in))``
        (PyTorch's default), output weights that times ``init_scale``, biases zero."""
        pieces = []
        n_layers = len(self.layout.sizes) - 1
        for i, (n_in, n_out) in enumerate(zip(self.layout.sizes[:-1], self.layout.sizes[1:], strict=True)):
            bound = 1.0 / math.sqrt(n_in)
            scale = self.init_scale if i == n_layers - 1 else 1.0
            u = th.rand(*batch, n_out * n_in, dtype=th.float64, generator=generator, device=device)
            pieces.append((u * 2 - 1) * bound * scale)
            pieces.append(th.zeros(*batch, n_out, dtype=th.float64, device=device))
        return th.cat(pieces, dim=-1)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.pop("normalize_images", None)  # not an option of this policy (vector observations only)
        data.update(
            net_arch=self.net_arch,
            activation_fn=self.activation_fn,
            sigma0=self.sigma0,
            angle_dims=self.angle_dims_arg,
            fourier_order=self.fourier_order,
            fourier_coupling=self.fourier_coupling,
            fourier_bounds=self.fourier_bounds,
            max_fourier_features=self.max_fourier_features,
            init_scale=self.init_scale,
        )
        return data

    @property
    def num_params(self) -> int:
        """Length of theta (and of w and psi)."""
        return self.layout.num_params

    # --- array-generic pieces (numpy or torch) ---

    def network_input(self, obs: Array) -> Array:
        """Network input: each angle dimension replaced by ``(cos, sin)`` of it, placed first."""
        if not self.angle_dims:
            return obs
        xp = ops(obs)
        angles = obs[..., self._angle_index]
        return xp.concat([xp.cos(angles), xp.sin(angles), obs[..., self._other_index]], axis=-1)

    def distribution_params(self, theta: Array, obs: Array) -> tuple[tuple[Array, ...], list[Array], list]:
        """``((mean, std, unit) or (probs,), layer inputs, layers)`` for observations ``(*batch, obs_dim)``."""
        layers = self.layout.layers(theta)
        out, inputs = mlp_forward(self.layout, layers, self.network_input(obs))
        if self.is_discrete:
            return (softmax(out),), inputs, layers
        return gaussian_head(out, self.sigma0), inputs, layers

    def log_prob(self, theta: Array, obs: Array, action: Array) -> Array:
        """``log pi(a|s; theta)``; ``action`` in the normalised range (Box) or integer indices (Discrete)."""
        params, _, _ = self.distribution_params(theta, obs)
        if self.is_discrete:
            return categorical_log_prob(action, params[0])
        return gaussian_log_prob(action, params[0], params[1])

    def compatible_features(self, layers: list, params: tuple[Array, ...], inputs: list[Array], action: Array):
        """``psi = grad_theta log pi(a|s; theta)`` for one sample per batch entry, eqs. (1)-(2).

        ``layers``, ``params``, ``inputs``: what :meth:`distribution_params` returned for the sample's state.
        """
        if self.is_discrete:
            grad_out = categorical_grad_out(action, params[0])
        else:
            grad_out = gaussian_grad_out(action, *params)
        return mlp_backward(self.layout, layers, inputs, grad_out)

    def sample_and_psi(self, theta: Array, obs: Array, noise: Array) -> tuple[Array, Array, tuple[Array, ...]]:
        """Sample an action from ``pi(.|s)`` with the given noise and return ``(action, psi, dist params)``.

        ``noise``: standard normal of shape ``(*batch, action_dim)`` (Box) or uniform [0, 1) of shape
        ``batch`` (Discrete, inverse-CDF sampling).
        """
        params, inputs, layers = self.distribution_params(theta, obs)
        if self.is_discrete:
            probs = params[0]
            cdf = probs.cumsum(-1)
            action = ops(probs).sum(1 * (cdf[..., :-1] <= noise[..., None]), axis=-1)
        else:
            action = params[0] + params[1] * noise
        return action, self.compatible_features(layers, params, inputs, action), params

    def to_env_action(self, action: np.ndarray) -> np.ndarray:
        """Map a normalised sample to the env's action space (rescale to the bounds, then clip)."""
        if self.is_discrete:
            return action
        return np.clip(self._action_center + self._action_half_range * action, self._action_low, self._action_high)

    # --- torch side used by SB3 (predict, evaluation, callbacks) ---

    def _obs64(self, observation: th.Tensor) -> th.Tensor:
        return observation.reshape(observation.shape[0], -1).to(th.float64)

    def _predict(self, observation: th.Tensor, deterministic: bool = False) -> th.Tensor:
        obs = self._obs64(observation)
        params, _, _ = self.distribution_params(self.theta, obs)
        if self.is_discrete:
            probs = params[0]
            if deterministic:
                return probs.argmax(-1)
            return th.multinomial(probs, 1)[..., 0]
        action = params[0] if deterministic else params[0] + params[1] * th.randn_like(params[0])
        center = th.as_tensor(self._action_center, device=action.device)
        half = th.as_tensor(self._action_half_range, device=action.device)
        return (center + half * action).to(th.float32)

    def forward(self, obs: th.Tensor, deterministic: bool = False) -> th.Tensor:
        return self._predict(obs, deterministic)

    def predict_values(self, obs: th.Tensor) -> th.Tensor:
        """Critic ``V(s) = v . phi(s)`` for a batch of observations: shape ``(batch, 1)``."""
        phi = self.value_basis.features(self._obs64(obs))
        return (phi @ self.value_weights)[..., None]


def check_spaces(observation_space: spaces.Space, action_space: spaces.Space) -> None:
    """Raise a clear error for spaces I2NAC/INAC do not support (see the README's "Can I use?")."""
    if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) != 1:
        raise ValueError(
            f"I2NAC/INAC support 1-D Box observation spaces only, got {observation_space}; "
            "flatten or wrap the env (e.g. gymnasium.wrappers.FlattenObservation)"
        )
    if not isinstance(action_space, (spaces.Box, spaces.Discrete)) or (
        isinstance(action_space, spaces.Box) and len(action_space.shape) != 1
    ):
        raise ValueError(f"I2NAC/INAC support 1-D Box and Discrete action spaces only, got {action_space}")


MlpPolicy = I2NACPolicy
