"""Fourier basis for linear value functions (Konidaris, Osentoski & Thomas, AAAI 2011).

The order-``n`` Fourier basis over ``x in [0, 1]^d`` has one feature ``cos(pi * c . x)`` per coefficient
vector ``c in {0, ..., n}^d``: ``(n + 1)^d`` features (order 7 on the paper's 2-D pendulum: 64).
The observation is mapped to ``[0, 1]^d`` per dimension:

- a dimension with finite bounds ``[low, high]`` (from the observation space, or given by the user with
  ``bounds``) maps linearly, ``x = (s - low) / (high - low)``, clipped to ``[0, 1]``;
- a dimension with an infinite bound (CartPole's velocities, ...) is standardised with running statistics
  and squashed, ``x = (1 + tanh((s - mean) / (2 * std))) / 2``; the statistics (count, mean, variance,
  updated at every training step like SB3's ``VecNormalize``) are part of the saved model.

When the full basis would exceed ``max_features``, the coupling is limited as Konidaris et al. suggest:
only coefficient vectors with at most ``k`` non-zero entries are kept, with ``k`` the largest value whose
basis fits (``coupling="auto"``), or the ``coupling`` given. If even ``k = 1`` does not fit, construction
fails with an error that says what to lower.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import torch as th
from torch import nn

from sb3_i2nac import kernels as K

#: default cap on the number of Fourier features (one source of truth for the policy and the algorithm)
DEFAULT_MAX_FEATURES = 1024


def num_coupled_features(dim: int, order: int, coupling: int) -> int:
    """Number of coefficient vectors in ``{0..order}^dim`` with at most ``coupling`` non-zero entries."""
    return sum(math.comb(dim, j) * order**j for j in range(min(coupling, dim) + 1))


def fourier_coefficients(dim: int, order: int, coupling: int | None = None) -> np.ndarray:
    """Coefficient matrix ``C`` (features x dim) of the order-``order`` Fourier basis.

    :param dim: observation dimension d >= 1
    :param order: basis order n >= 0
    :param coupling: keep only vectors with at most this many non-zero entries (``None``: all, the full basis)
    :return: integer array, one row per feature, in lexicographic order (the constant feature first)
    """
    if dim < 1:
        raise ValueError(f"Fourier basis: observation dimension must be >= 1, got {dim}")
    if order < 0:
        raise ValueError(f"fourier_order must be >= 0, got {order}")
    if coupling is not None and coupling < 1:
        raise ValueError(f"fourier_coupling must be >= 1 or None, got {coupling}")
    rows = [
        c
        for c in itertools.product(range(order + 1), repeat=dim)
        if coupling is None or sum(1 for ci in c if ci != 0) <= coupling
    ]
    return np.asarray(rows, dtype=np.float64).reshape(len(rows), dim)


def choose_coupling(dim: int, order: int, coupling: int | str | None, max_features: int) -> int | None:
    """Resolve ``coupling`` ("auto", an int or None) to the value used; raise if the basis is too large."""
    full = (order + 1) ** dim
    if coupling == "auto":
        if full <= max_features:
            return None
        k = 0
        while k < dim and num_coupled_features(dim, order, k + 1) <= max_features:
            k += 1
        if k == 0:
            raise ValueError(
                f"the Fourier basis of order {order} over {dim} observation dimensions has "
                f"{num_coupled_features(dim, order, 1)} features even with coupling 1, more than "
                f"max_fourier_features={max_features}: lower fourier_order or raise max_fourier_features"
            )
        return k
    if coupling is not None and (isinstance(coupling, bool) or not isinstance(coupling, (int, np.integer))):
        raise ValueError(f"fourier_coupling must be 'auto', None or an int >= 1, got {coupling!r}")
    coupling = None if coupling is None else int(coupling)
    size = full if coupling is None else num_coupled_features(dim, order, coupling)
    if size > max_features:
        raise ValueError(
            f"the Fourier basis (order {order}, {dim} dimensions, coupling {coupling}) has {size} features, more "
            f"than max_fourier_features={max_features}: use fourier_coupling='auto' or a smaller int, lower "
            "fourier_order, or raise max_fourier_features"
        )
    return coupling


def fourier_features(x01: Any, coefficients: Any) -> np.ndarray:
    """Fourier features ``phi_i(x) = cos(pi * c_i . x)`` of normalised inputs, batched (the kernel
    :func:`sb3_i2nac.kernels.fourier_features`).

    :param x01: inputs in ``[0, 1]^d``, shape ``(*batch, d)``
    :param coefficients: ``C``, shape ``(features, d)``, non-negative integers (:func:`fourier_coefficients`)
    :return: shape ``(*batch, features)``, float64
    """
    x01 = np.asarray(x01, dtype=np.float64)
    coefficients = _integer_coefficients(coefficients)
    rows = np.ascontiguousarray(x01.reshape(-1, x01.shape[-1]))
    d = rows.shape[1]
    phi = np.empty((rows.shape[0], coefficients.shape[0]))
    ones = np.ones(d, dtype=np.bool_)
    zeros = np.zeros(d)
    # inputs already in [0, 1]: the identity normalisation (low 0, width 1, every dimension bounded)
    K.fourier_rows(rows, coefficients, zeros, np.ones(d), ones, False, np.zeros(1), zeros, zeros, rows.copy(), phi)
    return phi.reshape(*x01.shape[:-1], coefficients.shape[0])


def _integer_coefficients(coefficients: Any) -> np.ndarray:
    c = np.asarray(coefficients)
    ints = np.ascontiguousarray(np.rint(c).astype(np.int64))
    if c.ndim != 2 or not np.array_equal(ints, c) or (ints < 0).any():
        raise ValueError("Fourier coefficients must be a 2-D array of non-negative integers")
    return ints


class FourierBasis(nn.Module):
    """Fourier value-function features over a Box observation space, with the normalisation above.

    The running statistics of the normaliser are buffers saved with the policy; the coefficient matrix and
    the bounds are rebuilt from the space (non-persistent buffers: ``get_parameters`` holds only learned
    state). The kernels read and write them through numpy views that share their memory (:meth:`arrays`), so
    the running statistics the SB3 driver updates at every step are what is saved.

    :param low: observation lower bounds (may hold ``-inf``)
    :param high: observation upper bounds (may hold ``inf``)
    :param order: Fourier order n (paper: 7)
    :param coupling: "auto", ``None`` (full basis) or the maximum number of non-zero coefficients
    :param max_features: cap for ``coupling="auto"`` and for an explicit basis
    :param bounds: optional ``(low, high)`` overriding the space's bounds (e.g. to make a dimension bounded)
    """

    def __init__(
        self,
        low: np.ndarray,
        high: np.ndarray,
        order: int = 7,
        coupling: int | str | None = "auto",
        max_features: int = DEFAULT_MAX_FEATURES,
        bounds: tuple[Any, Any] | None = None,
    ) -> None:
        super().__init__()
        low = np.asarray(low, dtype=np.float64).reshape(-1)
        high = np.asarray(high, dtype=np.float64).reshape(-1)
        if bounds is not None:
            low = np.broadcast_to(np.asarray(bounds[0], dtype=np.float64), low.shape).copy()
            high = np.broadcast_to(np.asarray(bounds[1], dtype=np.float64), high.shape).copy()
            if not np.all(high > low):
                raise ValueError(f"fourier_bounds: every high must exceed its low, got low={low}, high={high}")
        if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 0:
            raise ValueError(f"fourier_order must be an int >= 0, got {order!r}")
        dim = low.shape[0]
        self.order = int(order)
        self.coupling = choose_coupling(dim, self.order, coupling, max_features)
        finite = np.isfinite(low) & np.isfinite(high)
        width = np.where(finite, high - low, 1.0)
        # constants of the basis, rebuilt from the space and the arguments: not saved, not parameters
        constants = {
            "coefficients": fourier_coefficients(dim, self.order, self.coupling),
            "low": np.where(finite, low, 0.0),
            "inv_width": 1.0 / width,
            "bounded": finite,
        }
        for name, value in constants.items():
            self.register_buffer(name, th.as_tensor(value), persistent=False)
        # running statistics for unbounded dimensions (count, mean, M2 of Welford's algorithm)
        self.register_buffer("count", th.zeros((), dtype=th.float64))
        self.register_buffer("mean", th.zeros(dim, dtype=th.float64))
        self.register_buffer("m2", th.zeros(dim, dtype=th.float64))
        self._has_unbounded = not bool(finite.all())  # fixed at construction (a plain bool: no sync, compiles)

    #: the buffers that are rebuilt, not loaded (files saved before they left the state dict still hold them)
    CONSTANTS = ("coefficients", "low", "inv_width", "bounded")

    def _load_from_state_dict(self, state_dict: dict, prefix: str, *args: Any, **kwargs: Any) -> None:
        """Accept the basis' constants in old files (they were saved until 0.1.0's compiled step), if they equal
        the ones rebuilt from the space; the running statistics load as usual."""
        for name in self.CONSTANTS:
            saved = state_dict.pop(prefix + name, None)
            if saved is not None and not th.equal(saved.to(getattr(self, name).dtype), getattr(self, name)):
                raise ValueError(
                    f"the saved Fourier basis' {name} differs from the one this observation space and these "
                    "arguments give (another space, order or coupling?)"
                )
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)

    @property
    def num_features(self) -> int:
        return int(self.coefficients.shape[0])

    @property
    def has_unbounded(self) -> bool:
        return self._has_unbounded

    def arrays(self) -> dict[str, np.ndarray]:
        """The kernels' arguments: numpy arrays sharing memory with the (CPU) buffers (``count`` as a 1-element
        view, ``coefficients`` as int64), cached until the buffers are replaced."""
        views = self.__dict__.get("_np_views")
        if views is None:
            views = {name: getattr(self, name).numpy() for name in ("low", "inv_width", "bounded", "mean", "m2")}
            views["count"] = self.count.numpy().reshape(1)
            views["coefficients"] = _integer_coefficients(self.coefficients.numpy())
            self.__dict__["_np_views"] = views
        return views

    def _kernel_args(self) -> tuple:
        a = self.arrays()
        return (a["coefficients"], a["low"], a["inv_width"], a["bounded"], self._has_unbounded, a["count"],
                a["mean"], a["m2"])  # fmt: skip

    def _apply(self, fn: Any, *args: Any, **kwargs: Any) -> FourierBasis:
        self.__dict__.pop("_np_views", None)  # .to()/.double() may replace the buffers
        return super()._apply(fn, *args, **kwargs)

    def update_statistics(self, obs: np.ndarray) -> None:
        """Welford update of the running mean/variance with a batch of observations ``(n, d)``."""
        if not self._has_unbounded:
            return
        a = self.arrays()
        rows = np.ascontiguousarray(np.atleast_2d(np.asarray(obs, dtype=np.float64)))
        K.welford_rows(rows, a["count"], a["mean"], a["m2"])

    def _rows(self, obs: Any) -> tuple[np.ndarray, np.ndarray, tuple]:
        obs = np.asarray(obs, dtype=np.float64)
        rows = np.ascontiguousarray(obs.reshape(-1, obs.shape[-1]))
        x01 = np.empty_like(rows)
        phi = np.empty((rows.shape[0], self.num_features))
        K.fourier_rows(rows, *self._kernel_args(), x01, phi)
        return x01, phi, obs.shape[:-1]

    def normalize(self, obs: Any) -> np.ndarray:
        """Map observations ``(*batch, d)`` to ``[0, 1]^d`` (:func:`~sb3_i2nac.kernels.fourier_normalize`)."""
        x01, _, batch = self._rows(obs)
        return x01.reshape(*batch, -1)

    def features(self, obs: Any) -> np.ndarray:
        """Fourier features of raw observations ``(*batch, d)``: shape ``(*batch, features)``, float64."""
        _, phi, batch = self._rows(obs)
        return phi.reshape(*batch, self.num_features)
