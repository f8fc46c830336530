"""One shard of a grid: its population, its run to the end with checkpoints, and the code that computed it.

A shard is a slice of the grid's runs (:meth:`~sb3_i2nac.sweep.grid.Grid.shard_runs`) computed by one
population (:func:`population_for`); :func:`run_shard` is a pure function of (grid, shard): the same arrays
(:data:`SHARD_KEYS`) wherever, on however many threads, and however often checkpointed and resumed it ran.
Where those arrays are written: :mod:`sb3_i2nac.sweep.store`; the checkpoints' file:
:mod:`sb3_i2nac.sweep.checkpoint`. Who runs the shards: :mod:`sb3_i2nac.sweep.executors`. The engine (numba, torch)
is imported by the first population (:func:`population_for`): the store, and the report through it, import this
module without loading it.

The code fingerprint (:func:`code_fingerprint`) names the code a result depends on: a checkpoint is resumed
only by the code that wrote it, a stored shard is stamped with it (:func:`computed_by`), and a Ray task
refuses to run on a node whose code differs from the driver's.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sb3_i2nac.sweep.checkpoint import Checkpoint
from sb3_i2nac.sweep.grid import Grid

if TYPE_CHECKING:
    from sb3_i2nac.sweep.engine import Population

#: what a shard's result says it is: its grid's fingerprint and its index (with ``runs`` and ``run_keys``, the
#: store's check that a shard file belongs where it lies; shards stored before they existed lack them)
IDENTITY_KEYS = ("grid_fingerprint", "shard")
#: the final parameters of every run (nan rows for a diverged one): what ``i2nac-sweep export`` turns into a model;
#: shards stored before they existed lack them
FINAL_KEYS = ("final_theta", "final_w", "final_v")
#: the arrays with a row per run (``runs``: global run indices, ``run_keys``: their random-stream keys)
RUN_ARRAYS = ("runs", "run_keys", "rewards", "diverged_episode", "diverged_quantity", *FINAL_KEYS)
#: the arrays of a shard's result (the store's shard file holds them, stamped with ``code``)
SHARD_KEYS = (*IDENTITY_KEYS, *RUN_ARRAYS)
#: drop frozen learners from a shard's computation once at most this fraction of the computed ones is active
COMPACT_BELOW = 0.9
#: seconds between two checkpoints of a shard in flight (``i2nac-sweep run --checkpoint-seconds``)
CHECKPOINT_SECONDS = 120.0


def _hash_sources() -> str:
    import envs
    import sb3_i2nac

    numba_version = importlib.metadata.version("numba")  # numba.__version__, without importing numba
    digest = hashlib.sha256(f"numba {numba_version} numpy {np.__version__}".encode())
    for package in (sb3_i2nac, envs):
        root = Path(package.__file__).parent
        for path in sorted(root.rglob("*.py")):
            digest.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


#: the sources as this process imported them (hashed at import: an edit made while a sweep runs does not
#: change what its checkpoints say they were computed with)
_CODE_FINGERPRINT = _hash_sources()


def code_fingerprint() -> str:
    """Hash of the code a shard's result depends on: our sources (as imported), numba and numpy versions.

    Other code computes other numbers: a Ray task refuses to run on a node whose fingerprint differs from the
    driver's, and a shard's checkpoint is resumed only by the code that wrote it.
    """
    return _CODE_FINGERPRINT


def computed_by() -> str:
    """Provenance of a result: ``"<code fingerprint> on cpu"``. The compiled kernels run on the CPU; the
    stamp keeps the device after the fingerprint as stored shards and checkpoints hold it (those of the torch
    engine say "on cpu" or "on cuda"), so a store's older stamps read as before."""
    return f"{code_fingerprint()} on cpu"


def checkpoint_identity(grid: Grid, shard: int) -> dict[str, str]:
    """What a shard's checkpoint must say it is to be resumed: its grid, code, shard and episode count."""
    return {"grid": grid.fingerprint(), "code": computed_by(), "shard": str(shard), "episodes": str(grid.episodes)}


def population_for(grid: Grid, runs: np.ndarray) -> Population:
    """The population engine for the given global runs of the grid (their step sizes, critics and random-stream
    keys, the grid's settings). The engine (numba, torch) is imported here, by the first population: the store's
    readers and the report import this module without loading it."""
    from sb3_i2nac.sweep.engine import Population

    hp = grid.hyperparameters(runs)
    return Population(
        hp["alpha"],
        hp["alpha_v"],
        hp["alpha_theta"],
        hp["beta"],
        grid.learner_spec(),
        critic=hp["critic"],
        keys=grid.run_keys(runs),
    )


def run_shard(
    grid: Grid,
    shard: int,
    on_episode: Callable[[int], None] | None = None,
    compact: bool = True,
    checkpoint: Path | None = None,
    checkpoint_seconds: float = CHECKPOINT_SECONDS,
) -> dict[str, np.ndarray]:
    """Run one shard to the end; returns its arrays (:data:`SHARD_KEYS`, described in
    :mod:`sb3_i2nac.sweep.store`). Pure function of (grid, shard).

    ``checkpoint``: a file to continue from (if it holds this shard's checkpoint) and to write the shard's
    state to, atomically, after every episode that ends ``checkpoint_seconds`` or more after the last write
    (0: after every episode). The caller removes it once the result is stored. The result does not depend on
    whether, when or how often the shard was checkpointed and resumed.
    """
    runs = grid.shard_runs(shard)
    population = population_for(grid, runs)
    rewards = np.full((len(runs), grid.episodes), np.nan)
    if checkpoint is not None:
        checkpoint = Path(checkpoint)
        _resume(checkpoint, grid, shard, population, rewards)
    last_write = time.monotonic()
    for episode in range(population.episode, grid.episodes):
        if population.num_learners == 0:
            break  # every learner is frozen: the remaining episodes stay nan
        rewards[:, episode] = population.run_episode()
        if compact and int(population.active.sum()) <= COMPACT_BELOW * population.num_learners:
            population.compact()  # frozen learners cost nothing from here on (results unchanged)
        if checkpoint is not None and episode + 1 < grid.episodes:
            if time.monotonic() - last_write >= checkpoint_seconds:
                identity = checkpoint_identity(grid, shard)
                Checkpoint.of(population, rewards, identity).write(checkpoint)
                last_write = time.monotonic()
        if on_episode is not None:
            on_episode(len(runs))
    diverged_episode, diverged_quantity = population.divergence_record()
    finals = {}
    for key, name in zip(FINAL_KEYS, ("theta", "w", "v"), strict=True):
        values = getattr(population, name)
        final = np.full((len(runs), values.shape[1]), np.nan)
        keep = population.active
        final[population.members[keep]] = values[keep]
        finals[key] = final
    return {
        "grid_fingerprint": np.array(grid.fingerprint()),
        "shard": np.array(shard, dtype=np.int64),
        "runs": runs,
        "run_keys": grid.run_keys(runs),
        "rewards": rewards,
        "diverged_episode": diverged_episode,
        "diverged_quantity": diverged_quantity,
        **finals,
    }


def _resume(path: Path, grid: Grid, shard: int, population: Population, rewards: np.ndarray) -> None:
    """Load ``path`` into ``population`` and ``rewards`` if it is this shard's checkpoint; else warn and leave
    both untouched (the shard starts over): every check runs before anything is loaded."""
    if not path.exists():
        return
    try:
        found = Checkpoint.read(path)
        expected = checkpoint_identity(grid, shard)
        if found.identity != expected:
            differ = sorted(key for key in expected if found.identity.get(key) != expected[key])
            raise ValueError(f"it was written for another {', '.join(differ)} ({found.identity} vs {expected})")
        if found.rewards.shape != (len(rewards), found.episode):
            raise ValueError(
                f"its rewards have shape {found.rewards.shape}, expected ({len(rewards)}, {found.episode})"
            )
        population.load_state_dict(found.state)
    except Checkpoint.UNREADABLE as err:
        warnings.warn(f"shard {shard}: not resuming the checkpoint {path}: {err}; the shard starts over", stacklevel=3)
        return
    rewards[:, : found.episode] = found.rewards
