"""The population's keys and records as plain numpy, readable without the engine (numba, torch).

What the grid, the store and the report need of the population engine (:mod:`sb3_i2nac.sweep.engine`, which
imports them from here): a learner's random-stream key (:func:`learner_key`), the names of the divergence
codes (:data:`QUANTITIES`) and a population's divergence record from its saved state
(:func:`divergence_record_of`, e.g. a shard's checkpoint). So reading a grid, a store or a ``sets.csv`` never
loads the compiled kernels.
"""

from __future__ import annotations

import hashlib
from typing import Any

import numpy as np

from sb3_i2nac.config import QUANTITIES  # the divergence codes' names, defined once

__all__ = ["QUANTITIES", "divergence_record_of", "learner_key"]


def learner_key(*parts: Any) -> int:
    """A learner's 64-bit stream key from any parts (e.g. grid seed, step sizes, repetition): a hash of
    their ``repr``, the same on every machine and Python version."""
    digest = hashlib.sha256(":".join(repr(p) for p in parts).encode()).digest()
    return int.from_bytes(digest[:8], "little")


def divergence_record_of(state: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`~sb3_i2nac.sweep.engine.Population.divergence_record` from a population's
    :meth:`~sb3_i2nac.sweep.engine.Population.state_dict` (e.g. a shard's checkpoint): learners dropped by
    :meth:`~sb3_i2nac.sweep.engine.Population.compact` keep theirs in ``_final_episode`` and
    ``_final_quantity``, the computed ones (rows ``members``) in ``diverged_episode`` and ``diverged_quantity``."""
    episode, quantity = np.array(state["_final_episode"]), np.array(state["_final_quantity"])
    episode[state["members"]] = state["diverged_episode"]
    quantity[state["members"]] = state["diverged_quantity"]
    return episode, quantity
