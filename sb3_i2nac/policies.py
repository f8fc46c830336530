"""Policies of the incremental natural actor-critic family, with hand-derived compatible features.

The policy is a small fully connected network whose parameters are one flat vector ``theta`` (so that the
NPG estimate ``w`` and the compatible features ``psi = grad_theta log pi(a|s)`` are vectors of the same
length, as in eq. (1) of the paper). The forward pass and ``psi`` for one sample are written once, as the
compiled kernels of :mod:`sb3_i2nac.kernels` (backward pass derived by hand), which both drivers run at every
step; the functions here are their numpy face (any leading batch shape). Tests check ``psi`` against finite
differences of ``log pi`` and against torch autograd.

Action distributions:

- Box actions (any dimension): diagonal Gaussian with state-dependent mean and standard deviation (the
  paper's network): the output layer has ``2 * action_dim`` units, ``mean = tanh(o_mu)`` in the normalised
  action range ``[-1, 1]``, ``std = sigmoid(o_sigma) + sigma0``. Samples are drawn in the normalised range,
  ``psi`` is that of the unclipped sample, and the env receives the sample rescaled to the space's bounds
  and clipped (SB3's algorithms take only Box action spaces with finite bounds).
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
from functools import cached_property
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.utils import is_vectorized_observation
from torch import nn

from sb3_i2nac import kernels as K
from sb3_i2nac.fourier import DEFAULT_MAX_FEATURES, FourierBasis

Array = Any

ACTIVATIONS = ("sigmoid", "tanh", "relu", "leaky_relu")  # kernel codes: their index
#: the paper's hidden layers (``net_arch=None``)
DEFAULT_NET_ARCH = (10,)
#: what the critic network takes as input (kernel codes: their index): the Fourier features of the observation,
#: or the standardised observation itself
CRITIC_FEATURES = ("fourier", "observation")
#: what ``predict(deterministic=True)`` returns for a Box (see :class:`I2NACPolicy`)
DETERMINISTIC_ACTIONS = ("mean", "expected")


def activation_name(activation_fn: Any) -> str:
    """An activation as its name in :data:`ACTIVATIONS`: the name itself, or SB3's form, a torch module class
    (``nn.Sigmoid``, ``nn.Tanh``, ``nn.ReLU``, ``nn.LeakyReLU`` with its default slope 0.01)."""
    if isinstance(activation_fn, type) and issubclass(activation_fn, nn.Module):
        name = {nn.Sigmoid: "sigmoid", nn.Tanh: "tanh", nn.ReLU: "relu", nn.LeakyReLU: "leaky_relu"}.get(activation_fn)
        if name is None:
            raise ValueError(
                f"activation_fn {activation_fn.__name__} has no compiled kernel; use one of {ACTIVATIONS} "
                "(or nn.Sigmoid, nn.Tanh, nn.ReLU, nn.LeakyReLU)"
            )
        return name
    if activation_fn not in ACTIVATIONS:
        raise ValueError(
            f"activation_fn must be one of {ACTIVATIONS} (or nn.Sigmoid/Tanh/ReLU/LeakyReLU), got {activation_fn!r}"
        )
    return str(activation_fn)


def split_net_arch(net_arch: Any) -> tuple[list[int], list[int]]:
    """``(policy hidden layers, critic hidden layers)`` from ``net_arch``: ``None`` (the paper's ``[10]`` and
    its linear critic), a list (the policy's layers; the critic stays linear), or SB3's
    ``dict(pi=[...], vf=[...])`` (``vf``: the critic network's hidden layers, ``[]`` for the linear critic)."""
    if isinstance(net_arch, dict):
        unknown = set(net_arch) - {"pi", "vf"}
        if unknown:
            raise ValueError(f"net_arch as a dict takes the keys 'pi' and 'vf', got {sorted(unknown)}")
        pi, vf = net_arch.get("pi", DEFAULT_NET_ARCH), net_arch.get("vf", ())
    else:
        pi, vf = (DEFAULT_NET_ARCH if net_arch is None else net_arch), ()
    layers = []
    for name, sizes in (("pi", pi), ("vf", vf)):
        try:
            sizes = [int(n) if int(n) == n else None for n in sizes]
        except (TypeError, ValueError):
            raise ValueError(f"net_arch: {name} must be a list of layer sizes, got {sizes!r}") from None
        if any(n is None or n < 1 for n in sizes):
            raise ValueError(f"net_arch: every hidden layer needs an int >= 1 units, got {name}={sizes}")
        layers.append(sizes)
    if not layers[0] and net_arch is not None:
        raise ValueError("net_arch: the policy needs at least one hidden layer (pi)")
    return layers[0], layers[1]


@dataclass(frozen=True)
class MlpLayout:
    """Where each layer's weights sit in the flat parameter vector ``theta``.

    Layer ``i`` maps ``sizes[i]`` inputs to ``sizes[i + 1]`` outputs: ``W_i`` (row-major, shape
    ``(out, in)``) followed by ``b_i``. Hidden layers use ``activation`` (after layer normalisation if
    ``layer_norm``); the output layer is linear (the distribution head applies its own squashing).
    """

    sizes: tuple[int, ...]
    activation: str
    layer_norm: bool = False

    @property
    def num_params(self) -> int:
        return sum((i + 1) * o for i, o in zip(self.sizes[:-1], self.sizes[1:], strict=True))

    @property
    def kernel_sizes(self) -> np.ndarray:
        return np.array(self.sizes, dtype=np.int64)

    @property
    def activation_code(self) -> int:
        """The kernels' code: the activation's index in :data:`ACTIVATIONS`, plus
        :data:`sb3_i2nac.kernels.LAYER_NORM` if the hidden layers are normalised."""
        return ACTIVATIONS.index(self.activation) + (K.LAYER_NORM if self.layer_norm else 0)

    @cached_property
    def acts_size(self) -> int:
        """Length of the kernels' per-row scratch ``acts`` (:func:`sb3_i2nac.kernels.acts_size`; computed once:
        ``predict`` allocates it at every call)."""
        return int(K.acts_size(self.kernel_sizes, self.activation_code))


def _theta_rows(theta: np.ndarray, batch: tuple[int, ...], n: int) -> np.ndarray:
    """``theta`` shared (shape ``(P,)``) or per sample (``(*batch, P)``) as ``n`` contiguous rows."""
    theta = np.asarray(theta, dtype=np.float64)
    return np.ascontiguousarray(np.broadcast_to(theta, (*batch, theta.shape[-1])).reshape(n, -1))


def mlp_forward(layout: MlpLayout, theta: Array, x: Array) -> tuple[np.ndarray, list[np.ndarray]]:
    """Forward pass (the kernel :func:`sb3_i2nac.kernels.mlp_forward`) for inputs ``x`` of shape ``(*batch, in)``.

    :param theta: the flat parameters, shared (shape ``(P,)``) or per sample (``(*batch, P)``)
    :return: ``(output pre-activations, inputs of every layer)``, each ``(*batch, size)``
    """
    x = np.asarray(x, dtype=np.float64)
    batch = x.shape[:-1]
    n = int(np.prod(batch, dtype=np.int64))
    acts = np.empty((n, layout.acts_size))
    acts[:, : layout.sizes[0]] = x.reshape(n, -1)
    K.mlp_forward_rows(_theta_rows(theta, batch, n), layout.kernel_sizes, layout.activation_code, acts)
    bounds = np.cumsum((0, *layout.sizes))  # the layer inputs and the output (then any normalisation statistics)
    pieces = [acts[:, a:b].reshape(*batch, b - a) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    return pieces[-1], pieces[:-1]


def mlp_backward(layout: MlpLayout, theta: Array, inputs: list[Array], grad_out: Array) -> np.ndarray:
    """Gradient w.r.t. the flat ``theta`` of a scalar whose gradient w.r.t. the output is ``grad_out``
    (the kernel :func:`sb3_i2nac.kernels.mlp_backward`); ``inputs``: :func:`mlp_forward`'s layer inputs, of
    which the first, the network's input, is used (the forward pass is rerun: layer normalisation's statistics
    are not among the inputs).

    :return: shape ``(*batch, P)``, laid out like ``theta``
    """
    grad_out = np.asarray(grad_out, dtype=np.float64)
    batch = grad_out.shape[:-1]
    n = int(np.prod(batch, dtype=np.int64))
    acts = np.empty((n, layout.acts_size))
    acts[:, : layout.sizes[0]] = np.asarray(inputs[0], dtype=np.float64).reshape(n, -1)
    theta_rows = _theta_rows(theta, batch, n)
    K.mlp_forward_rows(theta_rows, layout.kernel_sizes, layout.activation_code, acts)
    grad = np.zeros((n, max(layout.sizes)))
    grad[:, : layout.sizes[-1]] = grad_out.reshape(n, -1)
    psi = np.empty((n, layout.num_params))
    K.mlp_backward_rows(theta_rows, layout.kernel_sizes, layout.activation_code, acts, grad, psi)
    return psi.reshape(*batch, layout.num_params)


LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


def gaussian_log_prob(action: Array, mean: Array, std: Array) -> np.ndarray:
    """``log pi(a|s)`` of the diagonal Gaussian (summed over action dimensions)."""
    z = (action - mean) / std
    return np.sum(-np.log(std) - 0.5 * z * z - LOG_SQRT_2PI, axis=-1)


def categorical_log_prob(action: Array, probs: Array) -> np.ndarray:
    index = np.asarray(action).astype(np.int64)[..., None]
    return np.log(np.take_along_axis(probs, index, axis=-1)[..., 0])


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
    :param net_arch: hidden layer sizes (``None``: the default ``[10]``, the paper's) of the policy, or SB3's
        ``dict(pi=[...], vf=[...])``: ``vf`` are the hidden layers of a critic network between the critic's
        input and its linear value head (default none: the paper's linear critic over Fourier features)
    :param activation_fn: hidden activation of both networks: "sigmoid" (paper), "tanh", "relu" or
        "leaky_relu" (or SB3's ``nn.Sigmoid``, ``nn.Tanh``, ``nn.ReLU``, ``nn.LeakyReLU``)
    :param layer_norm: normalise every hidden layer's pre-activations of both networks (layer normalisation
        without a learned gain or bias, before the activation; Stream AC(lambda)'s networks)
    :param normalize_input: feed the policy network the observation standardised by its running mean and
        standard deviation (the one normaliser of the critic's basis, saved with the model) instead of raw
    :param critic_features: the critic network's input: "fourier" (the Fourier features) or "observation"
        (the standardised observation); only with ``vf`` layers
    :param init_sparsity: fraction of each network's initial weights set to zero (Stream AC(lambda)'s sparse
        initialisation uses 0.9), in [0, 1)
    :param sigma0: constant added to the standard deviation unit (paper: 0.01), > 0
    :param angle_dims: observation indices fed to the network as ``(cos, sin)``; "auto" (see module doc)
    :param fourier_order: order of the Fourier critic basis (paper: 7)
    :param fourier_coupling: "auto", None (full basis) or max non-zero coefficients per feature
    :param fourier_bounds: optional ``(low, high)`` for the critic's normalisation, overriding the space's
    :param max_fourier_features: cap on the critic's feature count
    :param init_scale: scale of the initial output-layer weights of the policy (hidden layers use PyTorch's
        default; the critic network's value head too)
    :param deterministic_action: the Box action of ``predict(deterministic=True)``: "mean" (the Gaussian's mean
        ``mu``, then clipped: SB3's convention) or "expected" (the mean of the action the env receives from the
        sampled policy, ``E[clip(mu + sigma eps)]`` over the bounds, :func:`expected_clipped_action`; docs/math.md,
        "The deterministic action"). Training is the same either way.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Any = None,
        net_arch: list[int] | tuple[int, ...] | None = None,
        activation_fn: str = "sigmoid",
        sigma0: float = 0.01,
        angle_dims: str | list[int] = "auto",
        fourier_order: int = 7,
        fourier_coupling: int | str | None = "auto",
        fourier_bounds: tuple[Any, Any] | None = None,
        max_fourier_features: int = DEFAULT_MAX_FEATURES,
        init_scale: float = 0.1,
        normalize_input: bool = False,
        critic_features: str = "fourier",
        init_sparsity: float = 0.0,
        layer_norm: bool = False,
        deterministic_action: str = "mean",
        use_sde: bool = False,
    ) -> None:
        check_spaces(observation_space, action_space)
        if use_sde:
            raise ValueError("use_sde is not supported by I2NAC/INAC policies")
        super().__init__(observation_space, action_space, squash_output=False)
        pi_arch, vf_arch = split_net_arch(net_arch)
        activation_fn = activation_name(activation_fn)
        if critic_features not in CRITIC_FEATURES:
            raise ValueError(f"critic_features must be one of {CRITIC_FEATURES}, got {critic_features!r}")
        if not isinstance(normalize_input, (bool, np.bool_)):
            raise ValueError(f"normalize_input must be True or False, got {normalize_input!r}")
        if not isinstance(layer_norm, (bool, np.bool_)):
            raise ValueError(f"layer_norm must be True or False, got {layer_norm!r}")
        if isinstance(init_sparsity, bool) or not (0.0 <= float(init_sparsity) < 1.0):
            raise ValueError(f"init_sparsity must be a number in [0, 1), got {init_sparsity!r}")
        if not sigma0 > 0:
            raise ValueError(f"sigma0 must be > 0 (it keeps psi finite), got {sigma0}")
        if deterministic_action not in DETERMINISTIC_ACTIONS:
            raise ValueError(
                f"deterministic_action must be one of {DETERMINISTIC_ACTIONS}, got {deterministic_action!r}"
            )
        if not (np.isfinite(init_scale) and init_scale >= 0):
            raise ValueError(f"init_scale must be a finite number >= 0, got {init_scale}")
        self.net_arch = pi_arch
        self.critic_net_arch = vf_arch
        self.activation_fn = activation_fn
        self.normalize_input = bool(normalize_input)
        self.critic_features = critic_features
        self.init_sparsity = float(init_sparsity)
        self.layer_norm = bool(layer_norm)
        self.deterministic_action = deterministic_action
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
        self.layout = MlpLayout((self.input_dim, *pi_arch, out_dim), activation_fn, self.layer_norm)
        self.theta = nn.Parameter(self.initial_theta(), requires_grad=False)

        self.value_basis = FourierBasis(
            observation_space.low,
            observation_space.high,
            order=fourier_order,
            coupling=fourier_coupling,
            max_features=max_fourier_features,
            bounds=fourier_bounds,
        )
        # the critic: the paper's linear weights over the features (zero), or a network's flat parameters
        self.critic_layout: MlpLayout | None = None
        if vf_arch:
            n_in = self.value_basis.num_features if critic_features == "fourier" else obs_dim
            self.critic_layout = MlpLayout((n_in, *vf_arch, 1), activation_fn, self.layer_norm)
            key = np.array([int(th.randint(0, 2**62, ()))], dtype=np.uint64)
            v0 = np.empty((1, self.critic_layout.num_params))
            K.init_theta_rows(key, self.critic_layout.kernel_sizes, 1.0, self.init_sparsity, v0)
            initial_v = th.as_tensor(v0[0])
        else:
            initial_v = th.zeros(self.value_basis.num_features, dtype=th.float64)
        self.value_weights = nn.Parameter(initial_v, requires_grad=False)

    def initial_theta(self, keys: Any = None) -> th.Tensor:
        """Initial parameters (the kernel :func:`sb3_i2nac.kernels.init_theta`): hidden weights
        ``U(-1/sqrt(fan_in), 1/sqrt(fan_in))`` (PyTorch's default), output weights that times ``init_scale``,
        biases zero. ``keys``: the random streams' keys, one row per key (shape ``batch``); ``None``: one key
        drawn from torch's global generator (seeded by SB3's ``set_random_seed``), shape ``(P,)``."""
        single = keys is None
        if single:
            keys = np.array([int(th.randint(0, 2**62, ()))], dtype=np.uint64)
        keys = np.asarray(keys, dtype=np.uint64)
        out = np.empty((keys.size, self.num_params))
        K.init_theta_rows(keys.reshape(-1), self.layout.kernel_sizes, self.init_scale, self.init_sparsity, out)
        return th.as_tensor(out[0] if single else out.reshape(*keys.shape, self.num_params))

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.pop("normalize_images", None)  # not an option of this policy (vector observations only)
        data.update(
            net_arch=dict(pi=self.net_arch, vf=self.critic_net_arch) if self.critic_net_arch else self.net_arch,
            activation_fn=self.activation_fn,
            normalize_input=self.normalize_input,
            critic_features=self.critic_features,
            init_sparsity=self.init_sparsity,
            layer_norm=self.layer_norm,
            deterministic_action=self.deterministic_action,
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

    @property
    def num_critic_params(self) -> int:
        """Length of the critic's parameters ``v`` (and of its trace ``z``)."""
        return int(self.value_weights.shape[0])

    # --- the kernels' view of this policy, and their numpy face ---

    def kernel_args(self) -> K.PolicyNet:
        """The network's description as the kernels take it (:class:`~sb3_i2nac.kernels.PolicyNet`): sizes,
        activation code, gaussian, sigma0, angle dims, other dims and ``(normalize, count, mean, M2)``, the input
        normaliser's running statistics, views of the critic basis' buffers (one normaliser for both)."""
        args = self.__dict__.get("_kernel_args")
        if args is None:
            stats = self.value_basis.arrays()
            args = K.PolicyNet(
                self.layout.kernel_sizes,
                self.layout.activation_code,
                not self.is_discrete,
                self.sigma0,
                np.array(self._angle_index, dtype=np.int64),
                np.array(self._other_index, dtype=np.int64),
                (self.normalize_input, stats["count"], stats["mean"], stats["m2"]),
            )
            self.__dict__["_kernel_args"] = args
        return args

    def critic_kernel_args(self) -> K.CriticNet:
        """The critic's description as :func:`sb3_i2nac.i2nac_kernels.sb3_update` takes it
        (:class:`~sb3_i2nac.kernels.CriticNet`); ``sizes`` empty for the linear critic."""
        layout = self.critic_layout
        sizes = np.zeros(0, dtype=np.int64) if layout is None else layout.kernel_sizes
        code = 0 if layout is None else layout.activation_code
        features = CRITIC_FEATURES.index(self.critic_features)
        return K.CriticNet(sizes, code, features, np.arange(self.obs_dim, dtype=np.int64))

    @property
    def tracks_observations(self) -> bool:
        """Whether a network standardises its input (the running statistics are then kept on every space)."""
        return self.normalize_input or (self.critic_layout is not None and self.critic_features == "observation")

    def _apply(self, fn: Any, *args: Any, **kwargs: Any) -> I2NACPolicy:
        self.__dict__.pop("_kernel_args", None)  # .to()/.double() may replace the normaliser's buffers
        return super()._apply(fn, *args, **kwargs)

    def _rows(self, theta: Array, obs: Array) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
        obs = np.asarray(obs, dtype=np.float64)
        batch = obs.shape[:-1]
        n = int(np.prod(batch, dtype=np.int64))
        return _theta_rows(theta, batch, n), np.ascontiguousarray(obs.reshape(n, -1)), batch

    def network_input(self, obs: Array) -> np.ndarray:
        """Network input: each angle dimension replaced by ``(cos, sin)`` of it, placed first."""
        obs = np.asarray(obs, dtype=np.float64)
        if not self.angle_dims:
            return obs
        angles = obs[..., self._angle_index]
        return np.concatenate([np.cos(angles), np.sin(angles), obs[..., self._other_index]], axis=-1)

    def distribution_params(self, theta: Array, obs: Array) -> tuple[np.ndarray, ...]:
        """``(mean, std, unit)`` (Gaussian; ``unit`` is the sigmoid before ``+ sigma0``) or ``(probs,)``
        (softmax) for observations ``(*batch, obs_dim)``; ``theta`` shared or per sample."""
        theta_rows, rows, batch = self._rows(theta, obs)
        n_out = self.layout.sizes[-1]
        acts = np.empty((rows.shape[0], self.layout.acts_size))
        width = n_out if self.is_discrete else 3 * self.action_dim
        params = np.empty((rows.shape[0], width))
        K.distribution_rows(theta_rows, rows, *self.kernel_args(), acts, params)
        if self.is_discrete:
            return (params.reshape(*batch, n_out),)
        dim = self.action_dim
        return tuple(params[:, i * dim : (i + 1) * dim].reshape(*batch, dim) for i in range(3))

    def log_prob(self, theta: Array, obs: Array, action: Array) -> np.ndarray:
        """``log pi(a|s; theta)``; ``action`` in the normalised range (Box) or integer indices (Discrete)."""
        params = self.distribution_params(theta, obs)
        if self.is_discrete:
            return categorical_log_prob(action, params[0])
        return gaussian_log_prob(np.asarray(action, dtype=np.float64), params[0], params[1])

    def sample_and_psi(self, theta: Array, obs: Array, noise: Array) -> tuple[np.ndarray, np.ndarray, tuple]:
        """Sample an action from ``pi(.|s)`` with the given noise and return ``(action, psi, dist params)``
        (the kernel :func:`sb3_i2nac.kernels.policy_sample`, the drivers' own).

        ``noise``: standard normal of shape ``(*batch, action_dim)`` (Box) or uniform [0, 1) of shape
        ``batch`` (Discrete, inverse-CDF sampling). The action has shape ``(*batch, action_dim)`` (Box) or
        ``batch`` (Discrete, int64).
        """
        theta_rows, rows, batch = self._rows(theta, obs)
        n = rows.shape[0]
        noise_rows = np.ascontiguousarray(np.asarray(noise, dtype=np.float64).reshape(n, -1))
        action = np.empty((n, self.action_dim))
        psi = np.empty((n, self.num_params))
        acts = np.empty((n, self.layout.acts_size))
        K.policy_rows(theta_rows, rows, noise_rows, *self.kernel_args(), action, psi, acts)
        params = self.distribution_params(theta, obs)
        psi = psi.reshape(*batch, self.num_params)
        if self.is_discrete:
            return action[:, 0].astype(np.int64).reshape(batch), psi, params
        return action.reshape(*batch, self.action_dim), psi, params

    def to_env_action(self, action: np.ndarray) -> np.ndarray:
        """Map a normalised sample to the env's action space (rescale to the bounds, then clip)."""
        if self.is_discrete:
            return action
        return np.clip(self._action_center + self._action_half_range * action, self._action_low, self._action_high)

    # --- what SB3 calls (predict, evaluation, callbacks): torch in and out, the kernels inside ---

    def _obs64(self, observation: th.Tensor) -> np.ndarray:
        return observation.detach().cpu().numpy().reshape(observation.shape[0], -1).astype(np.float64)

    def _actions(self, obs: np.ndarray, deterministic: bool) -> np.ndarray:
        """The actions for float64 observation rows ``(n, obs_dim)``: the mean (deterministic) or a sample
        (noise from torch's global generator, as SB3's policies draw it), in the env's units (float32; not yet
        clipped) or the Discrete index (int64, the most probable one if deterministic)."""
        n, dim = obs.shape[0], self.action_dim
        theta = np.ascontiguousarray(np.broadcast_to(self.theta.detach().numpy(), (n, self.num_params)))
        params = np.empty((n, self.layout.sizes[-1] if self.is_discrete else 3 * dim))
        K.distribution_rows(theta, obs, *self.kernel_args(), np.empty((n, self.layout.acts_size)), params)
        if self.is_discrete:
            probs = th.as_tensor(params)
            return (probs.argmax(-1) if deterministic else th.multinomial(probs, 1)[..., 0]).numpy()
        mean, std = params[:, :dim], params[:, dim : 2 * dim]
        if not deterministic:
            action = mean + std * th.randn(mean.shape, dtype=th.float64).numpy()
        elif self.deterministic_action == "expected":
            action = expected_clipped_action(mean, std)
        else:
            action = mean
        return (self._action_center + self._action_half_range * action).astype(np.float32)

    def _predict(self, observation: th.Tensor, deterministic: bool = False) -> th.Tensor:
        return th.as_tensor(self._actions(self._obs64(observation), deterministic))

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """SB3's ``predict`` (the same checks and the same actions, clipped to a Box's bounds), with the
        observation kept in numpy from end to end: the network is a compiled kernel, so SB3's round trip
        through torch tensors was most of the time of a prediction (evaluations, ``EvalCallback``, enjoy)."""
        if not isinstance(observation, np.ndarray):  # tuples, dicts, lists: SB3's own path and messages
            return super().predict(observation, state, episode_start, deterministic)
        if self.training:
            self.set_training_mode(False)
        vectorized = is_vectorized_observation(observation, self.observation_space)
        rows = observation.reshape((-1, *self.observation_space.shape)).astype(np.float64)
        if not np.isfinite(rows).all():
            bad = np.flatnonzero(~np.isfinite(rows.reshape(rows.shape[0], -1)).all(axis=1)).tolist()
            raise ValueError(f"predict() got a non-finite observation (rows {bad}): the policy's action would be NaN")
        actions = self._actions(rows, deterministic).reshape((-1, *self.action_space.shape))
        if not self.is_discrete:
            actions = np.clip(actions, self.action_space.low, self.action_space.high)
        return (actions if vectorized else actions.squeeze(axis=0)), state

    def forward(self, obs: th.Tensor, deterministic: bool = False) -> th.Tensor:
        return self._predict(obs, deterministic)

    def values(self, obs: Array) -> np.ndarray:
        """The critic's ``V(s)`` of observations ``(*batch, obs_dim)``: ``v . phi(s)`` (linear) or the critic
        network's value (:func:`sb3_i2nac.kernels.critic_rows`), shape ``batch``."""
        obs = np.asarray(obs, dtype=np.float64)
        rows = np.ascontiguousarray(obs.reshape(-1, self.obs_dim))
        phi = self.value_basis.features(rows)
        v = self.value_weights.detach().numpy()
        if self.critic_layout is None:
            return (phi @ v).reshape(obs.shape[:-1])
        if self.critic_features == "fourier":
            x = phi
        else:
            x = self.value_basis.standardize(rows)
        values = np.empty(rows.shape[0])
        grads = np.empty((rows.shape[0], self.critic_layout.num_params))
        sizes = self.critic_layout.kernel_sizes
        acts = np.empty(self.critic_layout.acts_size)
        K.critic_rows(v, x, sizes, self.critic_layout.activation_code, acts, values, grads)
        return values.reshape(obs.shape[:-1])

    def predict_values(self, obs: th.Tensor) -> th.Tensor:
        """Critic ``V(s)`` (:meth:`values`) for a batch of observations: shape ``(batch, 1)``."""
        return th.as_tensor(self.values(self._obs64(obs)))[..., None]


def expected_clipped_action(mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """``E[clip(a, -1, 1)]`` for ``a ~ N(mean, std^2)`` elementwise: the mean of the action the env receives from
    the sampled policy, in the normalised range (docs/math.md, "The deterministic action"). With ``l = (-1 -
    mean) / std`` and ``u = (1 - mean) / std``: ``mean (Phi(u) - Phi(l)) + std (phi(l) - phi(u)) - Phi(l) + 1 -
    Phi(u)``; ``clip(mean, -1, 1)`` as ``std -> 0``."""
    mu, sd = th.as_tensor(np.asarray(mean, dtype=np.float64)), th.as_tensor(np.asarray(std, dtype=np.float64))
    lo, hi = (-1.0 - mu) / sd, (1.0 - mu) / sd

    def cdf(x: th.Tensor) -> th.Tensor:
        return 0.5 * th.erfc(-x / math.sqrt(2.0))

    def pdf(x: th.Tensor) -> th.Tensor:
        return th.exp(-0.5 * x * x) / math.sqrt(2.0 * math.pi)

    inside = mu * (cdf(hi) - cdf(lo)) + sd * (pdf(lo) - pdf(hi))
    return (inside - cdf(lo) + cdf(-hi)).numpy()  # (1 - Phi(u) = Phi(-u), exact in the tail)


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
