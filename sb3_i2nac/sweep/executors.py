"""Who runs a grid's shards: :func:`run_grid`, the one entry point, on the local executor or on Ray.

The local executor runs the missing shards one after another in this process (``workers=1``, on ``threads``
numba threads) or in a pool of ``workers`` processes (one numba thread each); each shard is checkpointed
while in flight and stored as soon as it is done (:mod:`sb3_i2nac.sweep.store`), so a killed run loses at
most the episodes since the last checkpoints. A watchdog in every worker process ends it once its driver is
gone, and a worker that dies stops the sweep (:class:`WorkerDiedError`) instead of hanging it.
``executor="ray"`` hands the shards to :func:`~sb3_i2nac.sweep.ray_executor.run_grid_ray` instead.

Which options go together, and their ranges, is checked once, by :func:`check_options` (``i2nac-sweep run``
calls it before it loads the grid, with its flags' names for the messages).
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numba

from sb3_i2nac.sweep.grid import Grid, parse_grid
from sb3_i2nac.sweep.progress import progress_bar
from sb3_i2nac.sweep.ray_executor import check_ray_options, run_grid_ray
from sb3_i2nac.sweep.shard import CHECKPOINT_SECONDS, run_shard
from sb3_i2nac.sweep.store import (
    check_shard_indices,
    checkpoint_episodes,
    lock_store,
    open_store,
    partial_path,
    start_shards,
    store_shard,
)

#: the executors :func:`run_grid` dispatches to
EXECUTORS = ("local", "ray")


class WorkerDiedError(RuntimeError):
    """A sweep worker process died (or never started); the rerun of the same command continues."""


def check_options(
    executor: str = "local",
    *,
    workers: int | None = None,
    threads: int | None = None,
    checkpoint_seconds: float | None = None,
    continue_from: Any = None,
    address: str | None = None,
    num_cpus: int | None = None,
    shards_per_task: int | None = None,
    max_retries: int | None = None,
    on_shard: Any = None,
    names: Mapping[str, str] | None = None,
) -> None:
    """Raise ``ValueError`` for :func:`run_grid` options (``None``: not given) that do not go with the executor
    or with each other, or are out of range; ``continue_from`` is :func:`~sb3_i2nac.sweep.store.continue_store`'s
    source (local executor only). ``names`` spells the options in the messages (the CLI's flags; default: the
    keywords)."""
    say = (lambda key: names.get(key, key)) if names else (lambda key: key)
    if executor not in EXECUTORS:
        raise ValueError(f"{say('executor')} must be one of {list(EXECUTORS)}, got {executor!r}")
    ray_only = {
        "address": address,
        "num_cpus": num_cpus,
        "shards_per_task": shards_per_task,
        "max_retries": max_retries,
        "on_shard": on_shard,
    }
    given = [say(key) for key, value in ray_only.items() if value is not None]
    if executor != "ray" and given:
        raise ValueError(f"{', '.join(given)} need(s) {say('executor')} ray")
    if executor == "ray" and checkpoint_seconds is not None:
        raise ValueError(f"{say('checkpoint_seconds')} is for the local executor (Ray tasks return whole shards)")
    if checkpoint_seconds is not None and not checkpoint_seconds >= 0:
        raise ValueError(f"{say('checkpoint_seconds')} must be >= 0, got {checkpoint_seconds}")
    if executor == "ray" and continue_from is not None:
        raise ValueError(f"{say('continue_from')} is for the local executor (it continues the shards' checkpoints)")
    if executor == "ray" and workers is not None:
        raise ValueError(f"{say('workers')} is for the local executor; the Ray runtime's CPUs set the parallelism")
    if executor == "ray":
        check_ray_options(address, num_cpus, shards_per_task, max_retries, names)
    if threads is not None and (executor == "ray" or (workers or 1) > 1):
        raise ValueError(f"{say('threads')} is for one local worker (more workers, or Ray tasks, run one thread each)")
    for key, value in (("workers", workers), ("threads", threads)):
        if value is not None and value < 1:
            raise ValueError(f"{say(key)} must be >= 1, got {value}")


def run_grid(
    grid: Grid,
    out: str | Path,
    progress: bool = True,
    shards: Iterable[int] | None = None,
    workers: int | None = None,
    checkpoint_seconds: float | None = None,
    threads: int | None = None,
    executor: str = "local",
    address: str | None = None,
    num_cpus: int | None = None,
    shards_per_task: int | None = None,
    max_retries: int | None = None,
    on_shard: Callable[[int, dict[str, Any]], None] | None = None,
) -> list[int]:
    """Run every missing shard (or the given ones) of the grid into the store ``out``; returns the shards run.

    ``executor="local"``: shards in flight are checkpointed every ``checkpoint_seconds`` (default
    :data:`~sb3_i2nac.sweep.shard.CHECKPOINT_SECONDS`) into ``out/partial/`` and continued from there by the
    next run (see :mod:`sb3_i2nac.sweep.store`). ``workers > 1`` runs that many shards at once in worker
    processes, each on one numba thread; with one worker (the default) the shard's learners run on ``threads``
    numba threads (default: numba's, the core count; the setting is restored afterwards).

    ``executor="ray"``: Ray tasks (:func:`~sb3_i2nac.sweep.ray_executor.run_grid_ray`, which documents
    ``address``, ``num_cpus``, ``shards_per_task`` (default 1), ``max_retries`` (default 3) and ``on_shard``).

    A run's result does not depend on the executor, nor on where, or on how many threads, it ran. Options that
    do not go with the executor raise ``ValueError`` (:func:`check_options`) before anything is written.

    The run holds the store's lock throughout (:func:`~sb3_i2nac.sweep.store.lock_store`): a store another run
    is writing raises :class:`~sb3_i2nac.sweep.store.StoreInUseError` before anything is read or written. A
    shard whose file is unusable (unreadable, or not this grid's shard) is recomputed, with a warning naming it.
    """
    check_options(
        executor,
        workers=workers,
        threads=threads,
        checkpoint_seconds=checkpoint_seconds,
        address=address,
        num_cpus=num_cpus,
        shards_per_task=shards_per_task,
        max_retries=max_retries,
        on_shard=on_shard,
    )
    if executor == "ray":
        return run_grid_ray(
            grid,
            out,
            progress=progress,
            shards=shards,
            address=address,
            shards_per_task=1 if shards_per_task is None else shards_per_task,
            num_cpus=num_cpus,
            max_retries=3 if max_retries is None else max_retries,
            on_shard=on_shard,
        )
    checkpoint_seconds = CHECKPOINT_SECONDS if checkpoint_seconds is None else checkpoint_seconds
    out = Path(out)
    chosen = check_shard_indices(grid, shards)  # before anything is written
    with lock_store(out):
        open_store(grid, out)
        todo = start_shards(grid, out, chosen)
        steps_per_episode = grid.learner_spec().episode_steps
        # learner-steps still to compute: a checkpointed shard continues where it stopped
        left = {
            i: len(grid.shard_runs(i)) * (grid.episodes - checkpoint_episodes(out, i)) * steps_per_episode for i in todo
        }
        bar = progress_bar(sum(left.values()), progress)
        try:
            if (workers or 1) <= 1:
                _run_serial(grid, out, todo, threads, checkpoint_seconds, bar)
            else:
                _run_parallel(grid, out, todo, workers, checkpoint_seconds, bar, left)
        finally:
            bar.close()
    return todo


def _run_serial(
    grid: Grid,
    out: Path,
    todo: list[int],
    threads: int | None,
    checkpoint_seconds: float,
    bar: Any,
) -> None:
    """Shards one after another in this process, on ``threads`` numba threads (None: the setting as it is)."""
    steps_per_episode = grid.learner_spec().episode_steps
    before = numba.get_num_threads()
    numba.set_num_threads(before if threads is None else int(threads))
    try:
        for shard in todo:
            result = run_shard(
                grid,
                shard,
                lambda k: bar.update(k * steps_per_episode),
                checkpoint=partial_path(out, shard),
                checkpoint_seconds=checkpoint_seconds,
            )
            store_shard(grid, out, shard, result)
    finally:
        numba.set_num_threads(before)


#: a worker process's queue for progress messages ``(shard, learner-steps)``, set by the pool's initializer
_PROGRESS: Any = None


def _init_worker(progress: Any, driver: int) -> None:
    global _PROGRESS
    _PROGRESS = progress
    numba.set_num_threads(1)  # parallelism comes from the workers
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the driver's: it stops the workers
    _exit_with_parent(driver)


def _exit_with_parent(driver: int, poll_seconds: float = 1.0) -> None:
    """End this worker process once its driver (pid ``driver``, passed in by the driver itself) is gone: killed,
    the worker is re-parented. Otherwise an orphan would go on computing a shard that the rerun computes again; its
    checkpoint keeps the work. The pid comes from the driver, not from ``os.getppid()`` here: a worker still
    importing torch when the driver was killed would read its new parent and watch that one forever."""
    import threading

    def watch() -> None:
        while os.getppid() == driver:
            time.sleep(poll_seconds)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _worker(args: tuple) -> int:
    config, out, shard, checkpoint_seconds = args  # one numba thread: set by _init_worker
    grid = parse_grid(config)
    steps = grid.learner_spec().episode_steps
    progress = _PROGRESS
    result = run_shard(
        grid,
        shard,
        None if progress is None else lambda k: progress.put((shard, k * steps)),  # after every episode
        checkpoint=partial_path(out, shard),
        checkpoint_seconds=checkpoint_seconds,
    )
    store_shard(grid, out, shard, result)
    return shard


def _run_parallel(
    grid: Grid,
    out: Path,
    todo: list[int],
    workers: int,
    checkpoint_seconds: float,
    bar: Any,
    left: dict[int, int],
) -> None:
    """Shards in a pool of worker processes; the bar moves after every episode of every worker.

    A ``ProcessPoolExecutor``, not a ``multiprocessing.Pool``: when a worker dies (killed, out of memory) or
    fails to start, a Pool replaces it and waits for the lost task forever; the executor marks itself broken,
    and the sweep stops with :class:`WorkerDiedError` (the other workers are stopped too; every shard in flight
    keeps its last checkpoint)."""
    import multiprocessing as mp
    import queue as queue_module
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    ctx = mp.get_context("spawn")
    progress = ctx.Queue()
    shown = dict.fromkeys(todo, 0)  # learner-steps shown per shard
    pool = ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker, initargs=(progress, os.getpid()))
    try:
        pending = {shard: pool.submit(_worker, (grid.config, out, shard, checkpoint_seconds)) for shard in todo}
        while pending:
            try:
                shard, steps = progress.get(timeout=0.5)
                if shard in pending:  # a message can arrive after its shard's result
                    steps = min(steps, left[shard] - shown[shard])
                    shown[shard] += steps
                    bar.update(steps)
            except queue_module.Empty:
                pass
            for shard in [s for s, job in pending.items() if job.done()]:
                try:
                    pending[shard].result()  # a worker's exception is raised here
                except BrokenProcessPool:
                    raise WorkerDiedError(
                        f"a worker process ended abruptly (killed, e.g. out of memory, or it failed to start: see "
                        f"any traceback above) while shards {sorted(pending)} were unfinished; the finished shards "
                        f"are stored and the ones in flight keep their last checkpoint in {out / 'partial'}: rerun "
                        "the same command to continue"
                    ) from None
                del pending[shard]
                bar.update(left[shard] - shown[shard])  # the rest of the shard (e.g. all frozen early)
                shown[shard] = left[shard]
    finally:
        # stop the workers now (an error or Ctrl-C must not wait for shards of an hour): what they did since
        # their last checkpoint is lost, nothing else. _processes is the executor's (CPython 3.9-3.13) map of them.
        for process in list((getattr(pool, "_processes", None) or {}).values()):
            process.terminate()
        pool.shutdown(wait=True, cancel_futures=True)
