"""Running a grid: shards through the population engine, into a resumable results store.

The store is a folder::

    DIR/manifest.json            the grid's config and fingerprint (a rerun must match it)
    DIR/shards/shard_00000.npz   one file per finished shard, written atomically (temp file + rename)

A shard file holds, for its runs (global run indices ``runs``): ``rewards`` (runs x episodes, average
reward per step, nan after a divergence), ``diverged_episode`` (-1: never), ``diverged_quantity`` (index
into :data:`~sb3_i2nac.sweep.engine.QUANTITIES`, -1: never). A killed run loses at most the shards in
flight; rerun with the same arguments, it recomputes only the missing shards, and since a shard's
random streams depend on the grid file alone, the results are bit-for-bit those of an uninterrupted run.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from sb3_i2nac.sweep.engine import Population
from sb3_i2nac.sweep.grid import Grid, parse_grid

SHARD_KEYS = ("runs", "rewards", "diverged_episode", "diverged_quantity")
#: drop frozen learners from a shard's computation once at most this fraction of the computed ones is active
COMPACT_BELOW = 0.9


class StoreMismatchError(ValueError):
    """The output folder holds results of a different grid."""


def shard_path(out: Path, shard: int) -> Path:
    return Path(out) / "shards" / f"shard_{shard:05d}.npz"


def population_for(grid: Grid, runs: np.ndarray, seed: int, device: str = "cpu", compile: bool = False) -> Population:
    """The population engine for the given global runs of the grid (their step sizes and critics, the grid's
    settings)."""
    hp = grid.hyperparameters(runs)
    return Population(
        hp["alpha"],
        hp["alpha_v"],
        hp["alpha_theta"],
        hp["beta"],
        grid.learner_spec(),
        seed,
        device,
        compile=compile,
        critic=hp["critic"],
    )


def run_shard(
    grid: Grid,
    shard: int,
    device: str = "cpu",
    on_episode: Callable[[int], None] | None = None,
    compile: bool = False,
    compact: bool = True,
) -> dict[str, np.ndarray]:
    """Run one shard to the end; returns its arrays (see the module doc). Pure function of (grid, shard)."""
    runs = grid.shard_runs(shard)
    population = population_for(grid, runs, grid.shard_seed(shard), device, compile)
    rewards = np.full((len(runs), grid.episodes), np.nan)
    for episode in range(grid.episodes):
        if population.num_learners == 0:
            break  # every learner is frozen: the remaining episodes stay nan
        rewards[:, episode] = population.run_episode().cpu().numpy()
        if compact and int(population.active.sum()) <= COMPACT_BELOW * population.num_learners:
            population.compact()  # frozen learners cost nothing from here on (results unchanged)
        if on_episode is not None:
            on_episode(len(runs))
    diverged_episode, diverged_quantity = population.divergence_record()
    return {
        "runs": runs,
        "rewards": rewards,
        "diverged_episode": diverged_episode.cpu().numpy(),
        "diverged_quantity": diverged_quantity.cpu().numpy(),
    }


def write_atomic(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write an ``.npz`` so that the file either does not exist or is complete."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def open_store(grid: Grid, out: Path) -> None:
    """Create the store, or check that an existing one belongs to the same grid.

    Temp files left by a run killed while writing a shard are removed (one driver per store at a time).
    """
    out = Path(out)
    manifest = out / "manifest.json"
    for stale in (out / "shards").glob("*.tmp"):
        stale.unlink(missing_ok=True)
    record = {"fingerprint": grid.fingerprint(), "num_shards": grid.num_shards, "config": grid.config}
    if manifest.exists():
        old = json.loads(manifest.read_text())
        if old.get("fingerprint") != record["fingerprint"]:
            raise StoreMismatchError(
                f"{out} holds results of a different grid (fingerprint {old.get('fingerprint')}, this grid "
                f"{record['fingerprint']}); use another --out folder"
            )
        return
    out.mkdir(parents=True, exist_ok=True)
    tmp = manifest.with_suffix(".tmp")
    tmp.write_text(json.dumps(record, indent=2) + "\n")  # keep the file order: it orders the runs
    os.replace(tmp, manifest)


def missing_shards(grid: Grid, out: Path) -> list[int]:
    return [i for i in range(grid.num_shards) if not shard_path(out, i).exists()]


def shards_to_run(grid: Grid, out: Path, shards: Iterable[int] | None = None) -> list[int]:
    """The shards still missing from the store: all of the grid's, or those of ``shards`` (each once, in order).

    Raises ``ValueError`` for an index outside the grid (it would write a shard file with no runs).
    """
    if shards is None:
        return missing_shards(grid, out)
    shards = list(dict.fromkeys(int(i) for i in shards))
    outside = [i for i in shards if not 0 <= i < grid.num_shards]
    if outside:
        raise ValueError(f"shards {outside} are not in the grid (shards 0..{grid.num_shards - 1})")
    return [i for i in shards if not shard_path(out, i).exists()]


def run_grid(
    grid: Grid,
    out: str | Path,
    device: str = "cpu",
    progress: bool = True,
    shards: Iterable[int] | None = None,
    workers: int = 1,
    compile: bool = False,
) -> list[int]:
    """Run every missing shard (or the given ones) of the grid into ``out``; returns the shards run.

    ``workers > 1`` runs that many shards at once in worker processes; a shard's result does not depend on
    where it ran. Every shard runs on ONE torch thread, also in this process (the thread count is restored
    afterwards): parallelism comes from ``workers`` (or Ray), and several multi-threaded processes on the
    same cores make inductor's OpenMP kernels spin against each other (measured: 3-7x slower per step).
    """
    out = Path(out)
    todo = shards_to_run(grid, out, shards)
    open_store(grid, out)
    steps_per_episode = grid.learner_spec().episode_steps
    total = sum(len(grid.shard_runs(i)) for i in todo) * grid.episodes * steps_per_episode
    bar = _progress(total, progress)
    try:
        if workers <= 1:
            threads = th.get_num_threads()
            th.set_num_threads(1)
            try:
                for shard in todo:
                    result = run_shard(grid, shard, device, lambda k: bar.update(k * steps_per_episode), compile)
                    write_atomic(shard_path(out, shard), result)
            finally:
                th.set_num_threads(threads)
        else:
            _run_parallel(grid, out, todo, device, workers, compile, bar)
    finally:
        bar.close()
    return todo


def _worker(args: tuple) -> int:
    config, out, shard, device, compile = args
    th.set_num_threads(1)
    grid = parse_grid(config)
    write_atomic(shard_path(out, shard), run_shard(grid, shard, device, compile=compile))
    return shard


def _run_parallel(grid: Grid, out: Path, todo: list[int], device: str, workers: int, compile: bool, bar: Any) -> None:
    import multiprocessing as mp

    steps = grid.episodes * grid.learner_spec().episode_steps
    ctx = mp.get_context("spawn")
    with ctx.Pool(workers) as pool:
        jobs = [(grid.config, out, shard, device, compile) for shard in todo]
        for shard in pool.imap_unordered(_worker, jobs):
            bar.update(len(grid.shard_runs(shard)) * steps)


def load_results(out: str | Path, grid: Grid | None = None) -> dict[str, Any]:
    """All finished shards of a store, concatenated in run order, with the manifest's config."""
    out = Path(out)
    manifest = json.loads((out / "manifest.json").read_text())
    parts: dict[str, list[np.ndarray]] = {key: [] for key in SHARD_KEYS}
    for i in range(manifest["num_shards"]):
        path = shard_path(out, i)
        if not path.exists():
            continue
        with np.load(path) as data:
            for key in SHARD_KEYS:
                parts[key].append(data[key])
    if not parts["runs"]:
        raise FileNotFoundError(f"{out} holds no finished shard yet")
    arrays = {key: np.concatenate(value) for key, value in parts.items()}
    arrays["config"] = manifest["config"]
    arrays["num_shards"] = manifest["num_shards"]
    arrays["finished_shards"] = len(parts["runs"])
    return arrays


class _Quiet:
    def update(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def _progress(total: int, enabled: bool) -> Any:
    if not enabled:
        return _Quiet()
    from tqdm import tqdm

    return tqdm(total=total, unit=" learner-steps", unit_scale=True, smoothing=0.1, mininterval=1.0)


def measure_throughput(grid: Grid, num_learners: int, steps: int, device: str = "cpu", compile: bool = False) -> float:
    """Learner-steps per second of the engine on the grid's first ``num_learners`` runs (for benchmarks)."""
    population = population_for(grid, np.arange(num_learners) % grid.num_runs, 0, device, compile)
    population.reset_episode()
    for _ in range(10):
        population.step()
    if population.device.type == "cuda":
        th.cuda.synchronize()
    start = time.perf_counter()
    for _ in range(steps):
        population.step()
    if population.device.type == "cuda":
        th.cuda.synchronize()
    return num_learners * steps / (time.perf_counter() - start)
