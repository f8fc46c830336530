"""sb3_i2nac: Implicit Incremental Natural Actor Critic (I2NAC) and INAC/NTD for Stable-Baselines3.

Importing the package also registers the paper's pendulum, ``PendulumSwingUp-v0`` (see :mod:`envs`; that
registration imports gymnasium's registry only). The public names are imported lazily, on first use (PEP 562),
so that reading a grid file or writing a report from CSV files (:mod:`sb3_i2nac.sweep.grid`,
:mod:`sb3_i2nac.sweep.report`) loads neither torch, numba nor Stable-Baselines3:
``from sb3_i2nac import I2NAC`` and ``sb3_i2nac.I2NAC`` import the algorithm when they are asked for.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

import envs as _envs  # noqa: F401  (registers PendulumSwingUp-v0)

if TYPE_CHECKING:
    from sb3_i2nac.config import DEFAULTS, Ramp
    from sb3_i2nac.i2nac import I2NAC, INAC
    from sb3_i2nac.policies import I2NACPolicy, MlpPolicy
    from sb3_i2nac.updates import DivergenceError

__version__ = "0.1.0"

__all__ = ["DEFAULTS", "I2NAC", "INAC", "DivergenceError", "I2NACPolicy", "MlpPolicy", "Ramp", "__version__"]

#: where each public name is defined (imported on first access)
_LAZY = {
    "DEFAULTS": "sb3_i2nac.config",
    "Ramp": "sb3_i2nac.config",
    "I2NAC": "sb3_i2nac.i2nac",
    "INAC": "sb3_i2nac.i2nac",
    "I2NACPolicy": "sb3_i2nac.policies",
    "MlpPolicy": "sb3_i2nac.policies",
    "DivergenceError": "sb3_i2nac.updates",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
