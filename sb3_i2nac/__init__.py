"""sb3_i2nac: Implicit Incremental Natural Actor Critic (I2NAC) and INAC/NTD for Stable-Baselines3.

Importing the package also registers the paper's pendulum, ``PendulumSwingUp-v0`` (see :mod:`envs`).
"""

import envs as _envs  # noqa: F401  (registers PendulumSwingUp-v0)
from sb3_i2nac.config import DEFAULTS, Ramp
from sb3_i2nac.i2nac import I2NAC, INAC
from sb3_i2nac.policies import I2NACPolicy, MlpPolicy
from sb3_i2nac.updates import DivergenceError

__version__ = "0.1.0"

__all__ = ["DEFAULTS", "I2NAC", "INAC", "DivergenceError", "I2NACPolicy", "MlpPolicy", "Ramp", "__version__"]
