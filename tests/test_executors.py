"""The local executors: threads, worker processes, progress, and the watchdog of killed drivers and workers."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np
import pytest
from conftest import TINY, Stop, stop_after, write_tiny

from sb3_i2nac.sweep.executors import run_grid
from sb3_i2nac.sweep.grid import parse_grid
from sb3_i2nac.sweep.shard import run_shard
from sb3_i2nac.sweep.store import load_results, partial_path


def test_parallel_workers_give_the_same_results(tmp_path):
    grid = parse_grid(TINY)
    run_grid(grid, tmp_path / "one", progress=False)
    run_grid(grid, tmp_path / "two", progress=False, workers=2)
    a, b = load_results(tmp_path / "one"), load_results(tmp_path / "two")
    for key in ("runs", "rewards", "diverged_episode", "diverged_quantity"):
        np.testing.assert_array_equal(a[key], b[key])


def test_run_grid_sets_the_numba_threads_and_restores_the_setting(tmp_path, monkeypatch):
    import sb3_i2nac.sweep.executors as executors

    seen = []
    real = executors.run_shard

    def spy(*args, **kwargs):
        seen.append(numba.get_num_threads())
        return real(*args, **kwargs)

    monkeypatch.setattr(executors, "run_shard", spy)
    before = numba.get_num_threads()
    numba.set_num_threads(2)
    try:
        grid = parse_grid(TINY)
        run_grid(grid, tmp_path / "one", progress=False, shards=[0, 1], threads=1)
        assert seen == [1, 1] and numba.get_num_threads() == 2
        numba.set_num_threads(1)
        run_grid(grid, tmp_path / "default", progress=False, shards=[0])  # threads=None: the setting as it is
        assert seen == [1, 1, 1] and numba.get_num_threads() == 1
        run_grid(grid, tmp_path / "two", progress=False, shards=[0, 1], threads=2)
        assert seen == [1, 1, 1, 2, 2] and numba.get_num_threads() == 1
    finally:
        numba.set_num_threads(before)
    a, b = load_results(tmp_path / "one"), load_results(tmp_path / "two")  # 1 or 2 threads: the same numbers
    for key in ("runs", "rewards", "diverged_episode", "diverged_quantity"):
        np.testing.assert_array_equal(a[key], b[key])


def test_run_grid_rejects_shards_outside_the_grid_and_runs_each_once(tmp_path):
    grid = parse_grid(TINY)
    with pytest.raises(ValueError, match=rf"shards \[{grid.num_shards}\] are not in the grid"):
        run_grid(grid, tmp_path, progress=False, shards=[0, grid.num_shards])
    assert not (tmp_path / "shards").exists()
    assert run_grid(grid, tmp_path, progress=False, shards=[1, 1, 0]) == [1, 0]


class _Bar:
    def __init__(self, total: int) -> None:
        self.total, self.updates = total, []

    def update(self, n: int) -> None:
        self.updates.append(n)

    def close(self) -> None:
        pass


def test_progress_of_worker_processes_adds_up_and_moves_every_episode(tmp_path, monkeypatch):
    import queue

    import sb3_i2nac.sweep.executors as executors

    bars = []
    monkeypatch.setattr(executors, "progress_bar", lambda total, enabled: bars.append(_Bar(total)) or bars[-1])
    grid = parse_grid(TINY)
    run_grid(grid, tmp_path / "two", progress=True, workers=2)
    steps = grid.learner_spec().episode_steps
    assert bars[0].total == grid.num_runs * grid.episodes * steps == sum(bars[0].updates)
    # inside a worker: one message (shard, learner-steps) per episode
    messages = queue.Queue()
    monkeypatch.setattr(executors, "_PROGRESS", messages)
    executors._worker((grid.config, tmp_path / "one", 1, 120.0))
    got = [messages.get_nowait() for _ in range(messages.qsize())]
    assert got == [(1, len(grid.shard_runs(1)) * steps)] * grid.episodes


def _children(pid: int, marker: str) -> list[int]:
    """Live child processes of ``pid`` whose command line holds ``marker`` (from /proc)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            cmdline = (stat.parent / "cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z" and marker in cmdline:
            found.append(int(stat.parent.name))
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _two_workers_computing(tmp_path: Path, out: Path) -> tuple[subprocess.Popen, list[int]]:
    """A CLI run with 2 worker processes on shards that take about a minute (4 to 6 learners that do not diverge
    x 200 episodes of 50 000 steps), once its first checkpoint exists."""
    learner = {"warmup_episodes": 1, "episode_steps": 50_000}
    path = write_tiny(tmp_path, episodes=200, shard_size=6, learner=learner)
    cmd = [sys.executable, "-m", "sb3_i2nac.sweep.cli", "run", str(path), "--out", str(out), "--no-progress"]
    cmd += ["--workers", "2", "--checkpoint-seconds", "0"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while not (out / "partial" / "shard_00000.npz").exists() and time.time() < deadline:
        time.sleep(0.02)
    return proc, _children(proc.pid, "spawn_main")


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_workers_of_a_killed_driver_stop(tmp_path):
    # an orphaned worker would still be computing its shard long after the kill
    resumed = tmp_path / "resumed"
    proc, workers = _two_workers_computing(tmp_path, resumed)
    proc.kill()
    proc.wait()
    assert len(workers) == 2
    deadline = time.time() + 60  # generous: a worker may still be importing on a loaded machine
    while any(_alive(pid) for pid in workers) and time.time() < deadline:
        time.sleep(0.1)
    assert not any(_alive(pid) for pid in workers)  # no orphan goes on computing its shard
    assert not list((resumed / "shards").glob("*.npz"))


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_a_killed_worker_stops_the_sweep_loudly(tmp_path):
    # a multiprocessing.Pool would replace the dead worker and wait for its shard forever
    out = tmp_path / "out"
    proc, workers = _two_workers_computing(tmp_path, out)
    assert len(workers) == 2
    os.kill(workers[0], 9)
    try:
        _, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 1
    assert "worker process ended abruptly" in stderr and "rerun the same command" in stderr
    deadline = time.time() + 30
    while any(_alive(pid) for pid in workers) and time.time() < deadline:
        time.sleep(0.1)
    assert not any(_alive(pid) for pid in workers)  # the other worker was stopped too
    assert list((out / "partial").glob("shard_*.npz"))  # the work in flight is kept for the rerun


_WATCHED_WORKER = """
import sys, time
from sb3_i2nac.sweep.executors import _exit_with_parent
_exit_with_parent(int(sys.argv[1]), poll_seconds=0.05)
time.sleep(float(sys.argv[2]))
"""


def test_a_worker_started_after_its_driver_died_exits():
    # the race CI hit: the driver is killed while a worker is still importing; the worker must not adopt its new
    # parent as the one to watch
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead_driver = int(gone.stdout)
    orphan = subprocess.run([sys.executable, "-c", _WATCHED_WORKER, str(dead_driver), "60"], timeout=50)
    assert orphan.returncode == 1  # exited by the watchdog long before its 60 s sleep
    kept = subprocess.run([sys.executable, "-c", _WATCHED_WORKER, str(os.getpid()), "0.5"], timeout=50)
    assert kept.returncode == 0  # its driver (this process) is alive: it ran to its end


def test_worker_processes_continue_a_checkpoint(tmp_path):
    grid = parse_grid(TINY, episodes=5)
    straight = tmp_path / "straight"
    run_grid(grid, straight, progress=False)
    checkpoint = partial_path(tmp_path / "two", 0)
    with pytest.raises(Stop):  # shard 0 stopped after 2 episodes, its checkpoint in the store
        run_shard(grid, 0, on_episode=stop_after(2), checkpoint=checkpoint, checkpoint_seconds=0)
    run_grid(grid, tmp_path / "two", progress=False, workers=2)
    assert not list((tmp_path / "two" / "partial").iterdir())
    a, b = load_results(straight), load_results(tmp_path / "two")
    for key in ("runs", "rewards", "diverged_episode", "diverged_quantity"):
        np.testing.assert_array_equal(a[key], b[key])


def test_run_grid_refuses_options_of_the_other_executor_before_anything_is_written(tmp_path):
    grid, out = parse_grid(TINY), tmp_path / "out"
    for options, message in (
        (dict(address="auto"), r"address need\(s\) executor ray"),
        (dict(executor="ray", workers=2), "workers is for the local executor"),
        (dict(executor="ray", checkpoint_seconds=0), "checkpoint_seconds is for the local executor"),
        (dict(executor="ray", num_cpus=2, address="auto"), "num_cpus sizes a local Ray runtime"),
        (dict(executor="ray", shards_per_task=0), "shards_per_task must be >= 1"),
        (dict(workers=2, threads=2), "threads is for one local worker"),
        (dict(executor="dask"), "executor must be one of"),
    ):
        with pytest.raises(ValueError, match=message):
            run_grid(grid, out, progress=False, **options)
    assert not out.exists()
