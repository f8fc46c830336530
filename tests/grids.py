"""The tiny step-size grid the sweep tests share (imported by test_sweep and test_ray)."""

from __future__ import annotations

import copy
from typing import Any

# 6 sets (NTD at two alphas, I2NAC at two alphas x two beta rules) x 2 runs; NTD at alpha = 1 diverges in its
# first episode (I2NAC at alpha = 1 does not)
TINY: dict[str, Any] = {
    "name": "tiny",
    "episodes": 3,
    "runs": 2,
    "seed": 1,
    "shard_size": 5,
    "learner": {"warmup_episodes": 1, "episode_steps": 50},
    "algorithms": {
        "NTD": {"alpha": [1.0, 1e-2], "alpha_v": [1e-3], "alpha_theta": [1e-3]},
        "I2NAC": {"alpha": [1.0, 1e-2], "alpha_v": [1e-3], "alpha_theta": [1e-3], "beta": ["alpha", 1]},
    },
}


def tiny(**changes: Any) -> dict[str, Any]:
    """A copy of :data:`TINY` with top-level keys replaced."""
    config = copy.deepcopy(TINY)
    config.update(copy.deepcopy(changes))
    return config
