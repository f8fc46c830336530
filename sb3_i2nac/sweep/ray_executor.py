"""Running a grid's shards as Ray tasks, on a local runtime or on a cluster.

Each batch of ``shards_per_task`` shards (default 1) is one Ray task; the task computes its shards with
:func:`~sb3_i2nac.sweep.shard.run_shard` (a pure function of the grid and the shard index) and *returns*
their arrays. The driver — the process that runs :func:`run_grid_ray` (or
:func:`~sb3_i2nac.sweep.executors.run_grid` with ``executor="ray"``) — checks each result against the
grid and writes it into the store with :func:`~sb3_i2nac.sweep.store.store_shard` as soon as its task is
done. So the driver's store is the one source of truth, the cluster needs no shared filesystem, and a
shard is written at most once per run, however often its task was retried.

Failures:

* A worker process or node that dies (SIGKILL, out-of-memory kill, preempted node) is a *system* failure:
  Ray reruns the task, up to ``max_retries`` times. A shard's result depends on the grid file alone, so a
  retried shard gives the same arrays.
* An exception raised by our code is *not* retried (``retry_exceptions=False``): the computation is
  deterministic, a rerun would raise again. It is reported at once; the other tasks go on and are stored,
  and the run ends with :class:`ShardsFailedError` naming the failed shards.
* A killed driver loses the shards in flight (Ray ends a job's tasks with its driver); rerun the same
  command and only the shards missing from the store are computed.
"""

from __future__ import annotations

import os
import socket
import sys
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from sb3_i2nac.sweep.grid import Grid, parse_grid
from sb3_i2nac.sweep.progress import progress_bar
from sb3_i2nac.sweep.shard import SHARD_KEYS, code_fingerprint, run_shard
from sb3_i2nac.sweep.store import (
    check_shard_indices,
    lock_store,
    open_store,
    result_problem,
    start_shards,
    store_shard,
)

INSTALL_HINT = 'pip install -e ".[ray]" (from a clone of the repository)'


class RayNotInstalledError(ImportError):
    """``--executor ray`` without Ray installed."""


class ShardsFailedError(RuntimeError):
    """Some shards failed for good (an error in a task, or a worker lost more often than ``max_retries``)."""

    def __init__(self, failures: dict[int, str]):
        self.failures = dict(sorted(failures.items()))
        lines = "\n".join(f"  shard {shard}: {why}" for shard, why in self.failures.items())
        super().__init__(
            f"{len(failures)} shard(s) failed; the finished ones are stored, a rerun computes only the missing "
            f"ones:\n{lines}"
        )


def require_ray() -> Any:
    """The ``ray`` module, or :class:`RayNotInstalledError` with the install command."""
    try:
        import ray
    except ImportError as err:
        raise RayNotInstalledError(f"the Ray executor needs Ray: {INSTALL_HINT} ({err})") from None
    return ray


def check_ray_options(
    address: str | None = None,
    num_cpus: int | None = None,
    shards_per_task: int | None = None,
    max_retries: int | None = None,
    names: Mapping[str, str] | None = None,
) -> None:
    """Raise ``ValueError`` for options of :func:`run_grid_ray` (``None``: not given) that are out of range or
    do not go together; ``names`` spells them in the messages (the CLI's flags; default: the keywords)."""
    say = (lambda key: names.get(key, key)) if names else (lambda key: key)
    if num_cpus is not None and address is not None:
        raise ValueError(f"{say('num_cpus')} sizes a local Ray runtime; a cluster ({say('address')}) has its own CPUs")
    for key, value, low in (
        ("shards_per_task", shards_per_task, 1),
        ("num_cpus", num_cpus, 1),
        ("max_retries", max_retries, -1),
    ):
        if value is not None and value < low:
            raise ValueError(f"{say(key)} must be >= {low}, got {value}")


def run_shards_task(
    config: dict[str, Any], shards: list[int], fingerprint: str
) -> list[tuple[int, dict[str, np.ndarray], dict[str, Any]]]:
    """The Ray task: run the shards one after another; returns (shard, arrays, where it ran) for each."""
    import numba

    here = code_fingerprint()
    if here != fingerprint:
        raise RuntimeError(
            f"this worker ({socket.gethostname()}) runs other code than the driver (code fingerprint {here}, "
            f"driver {fingerprint}): install the same sb3-i2nac, numba and numpy on every node"
        )
    numba.set_num_threads(1)  # one Ray CPU, one thread (as the local --workers processes)
    grid = parse_grid(config)
    out = []
    for shard in shards:
        start = time.perf_counter()
        arrays = run_shard(grid, shard)
        info = {"node": socket.gethostname(), "pid": os.getpid(), "seconds": time.perf_counter() - start}
        out.append((shard, arrays, info))
    return out


def check_result(grid: Grid, shard: int, arrays: dict[str, np.ndarray]) -> None:
    """Refuse to store a result that is not this grid's shard (its keys, grid, index, runs, run keys, shapes)."""
    if set(arrays) != set(SHARD_KEYS):
        raise ValueError(f"shard {shard}: result has keys {sorted(arrays)}, expected {sorted(SHARD_KEYS)}")
    problem = result_problem(grid, shard, arrays)
    if problem is not None:
        raise ValueError(f"shard {shard}: the result {problem}")


def run_grid_ray(
    grid: Grid,
    out: str | Path,
    progress: bool = True,
    shards: Iterable[int] | None = None,
    address: str | None = None,
    shards_per_task: int = 1,
    num_cpus: int | None = None,
    max_retries: int = 3,
    on_shard: Callable[[int, dict[str, Any]], None] | None = None,
) -> list[int]:
    """Run every missing shard (or the given ones) of the grid into ``out`` as Ray tasks; returns the shards run.

    :param address: ``None`` starts a local Ray runtime for this run (``num_cpus`` CPUs, default all) and
        stops it at the end; ``"auto"``, ``"HOST:PORT"`` or ``"ray://HOST:PORT"`` connects to a running
        cluster (every node needs this package, numba and numpy in the driver's versions). If Ray is already
        initialised in this process, that runtime is used and left running.
    :param shards_per_task: shards one task runs one after another in the same worker process. More per task
        amortises the worker's start-up (imports, loading the compiled kernels) at the price of coarser fault
        tolerance: the results of a task reach the store when all its shards are done, and a lost worker costs
        the task's whole batch (recomputed by the retry). Results per shard are the same for any value.
    :param max_retries: reruns of a task whose worker process or node died (-1: no limit).
    :param on_shard: called with (shard, {"node", "pid", "seconds"}) after each shard is stored.
    """
    check_ray_options(address, num_cpus, shards_per_task, max_retries)
    out = Path(out)
    chosen = check_shard_indices(grid, shards)  # validates shards before Ray is touched
    ray = require_ray()
    owned = not ray.is_initialized()
    if not owned and (address is not None or num_cpus is not None):
        raise RuntimeError("Ray is already initialised in this process: do not pass address or num_cpus")
    with lock_store(out):  # the driver is the store's one writer
        open_store(grid, out)
        todo = start_shards(grid, out, chosen)
        if not todo:
            return []
        if owned:
            if address is None:
                ray.init(address="local", num_cpus=num_cpus, include_dashboard=False)
            else:
                ray.init(address=address)
        try:
            local = owned and address is None
            return _submit_and_store(
                ray,
                grid,
                out,
                todo,
                shards_per_task,
                max_retries,
                progress,
                on_shard,
                local,
            )
        finally:
            if owned:
                ray.shutdown()


def _submit_and_store(
    ray: Any,
    grid: Grid,
    out: Path,
    todo: list[int],
    shards_per_task: int,
    max_retries: int,
    progress: bool,
    on_shard: Callable[[int, dict[str, Any]], None] | None,
    local: bool,
) -> list[int]:
    task = ray.remote(num_cpus=1, max_retries=max_retries, retry_exceptions=False)(run_shards_task)
    fingerprint = code_fingerprint()
    config_ref = ray.put(grid.config)
    batches = [todo[i : i + shards_per_task] for i in range(0, len(todo), shards_per_task)]
    pending = {task.remote(config_ref, batch, fingerprint): batch for batch in batches}

    steps = grid.episodes * grid.learner_spec().episode_steps
    bar = progress_bar(sum(len(grid.shard_runs(i)) for i in todo) * steps, progress)
    stored: set[int] = set()
    failures: dict[int, str] = {}
    try:
        while pending:
            [ref], _ = ray.wait(list(pending), num_returns=1)
            batch = pending.pop(ref)
            try:
                results = ray.get(ref)
                if sorted(shard for shard, _, _ in results) != sorted(batch):
                    raise ValueError(f"task for shards {batch} returned shards {[s for s, _, _ in results]}")
                for shard, arrays, _ in results:
                    check_result(grid, shard, arrays)
            except Exception as err:  # an error in a task, a worker lost too often, or a malformed result
                why = _describe(err)
                print(f"i2nac-sweep: shard(s) {batch} failed: {why}", file=sys.stderr)
                failures.update(dict.fromkeys(batch, why))
                continue
            for shard, arrays, info in results:
                if shard in stored:
                    raise RuntimeError(f"shard {shard} arrived twice")  # cannot happen: one task per shard
                store_shard(grid, out, shard, arrays)
                stored.add(shard)
                bar.update(len(arrays["runs"]) * steps)
                if on_shard is not None:
                    on_shard(shard, info)
            del results
    finally:
        bar.close()
    if failures:
        raise ShardsFailedError(failures)
    return sorted(stored)


def _describe(err: BaseException) -> str:
    """One line for an error from a task (Ray wraps the task's exception; keep its last line)."""
    cause = getattr(err, "cause", None)
    if isinstance(cause, BaseException):
        return f"{type(cause).__name__}: {cause}"
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[-1] if text else ''}"
