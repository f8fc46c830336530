"""A tiny array namespace, so that one function body serves numpy arrays and torch tensors.

The update rules, the Fourier basis, the policy network and the pendulum dynamics are written once
against the operations below; the SB3 driver calls them with numpy arrays (fast for one learner on the
CPU), the population engine with torch tensors of any leading batch shape (CPU or CUDA).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th


class _NumpyOps:
    name = "numpy"
    exp = staticmethod(np.exp)
    log = staticmethod(np.log)
    tanh = staticmethod(np.tanh)
    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    sqrt = staticmethod(np.sqrt)
    abs = staticmethod(np.abs)
    isfinite = staticmethod(np.isfinite)
    where = staticmethod(np.where)
    maximum = staticmethod(np.maximum)
    minimum = staticmethod(np.minimum)

    @staticmethod
    def clip(x: Any, low: Any, high: Any) -> Any:
        return np.minimum(np.maximum(x, low), high)  # two ufunc calls: cheaper than np.clip on tiny arrays

    @staticmethod
    def concat(xs: list[Any], axis: int = -1) -> Any:
        return np.concatenate(xs, axis=axis)

    @staticmethod
    def sum(x: Any, axis: int = -1) -> Any:
        return x.sum(axis=axis)

    @staticmethod
    def all_finite(x: Any, axis: int = -1) -> Any:
        return np.isfinite(x).all(axis=axis)


class _TorchOps:
    name = "torch"
    exp = staticmethod(th.exp)
    log = staticmethod(th.log)
    tanh = staticmethod(th.tanh)
    sin = staticmethod(th.sin)
    cos = staticmethod(th.cos)
    sqrt = staticmethod(th.sqrt)
    abs = staticmethod(th.abs)
    isfinite = staticmethod(th.isfinite)
    where = staticmethod(th.where)
    maximum = staticmethod(th.maximum)
    minimum = staticmethod(th.minimum)

    @staticmethod
    def clip(x: Any, low: Any, high: Any) -> Any:
        return th.clamp(x, low, high)

    @staticmethod
    def concat(xs: list[Any], axis: int = -1) -> Any:
        return th.cat(xs, dim=axis)

    @staticmethod
    def sum(x: Any, axis: int = -1) -> Any:
        return x.sum(dim=axis)

    @staticmethod
    def all_finite(x: Any, axis: int = -1) -> Any:
        return th.isfinite(x).all(dim=axis)


NUMPY = _NumpyOps()
TORCH = _TorchOps()


def ops(*xs: Any) -> _NumpyOps | _TorchOps:
    """The namespace for the arrays given: torch if any is a tensor, numpy otherwise."""
    for x in xs:
        if type(x) is not np.ndarray and isinstance(x, th.Tensor):
            return TORCH
    return NUMPY


def col(x: Any) -> Any:
    """Give a per-sample scalar (shape ``batch``) a trailing axis so it broadcasts over a vector axis.

    Python floats and 0-d arrays are returned unchanged.
    """
    if isinstance(x, (np.ndarray, th.Tensor)) and x.ndim > 0:
        return x[..., None]
    return x
