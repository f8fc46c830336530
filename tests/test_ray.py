"""The Ray executor: same results as the local run, lost workers retried, a killed driver resumed.

Each test runs a real local Ray runtime (loopback, 2 CPUs) with its own ``RAY_TMPDIR``; the processes of
that runtime are found by their open files in that folder and are killed (by pid) after the test, since a
SIGKILLed driver leaves some of Ray's helper processes behind.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import tiny

from sb3_i2nac.sweep import ray_executor
from sb3_i2nac.sweep.cli import main as cli_main
from sb3_i2nac.sweep.executors import run_grid
from sb3_i2nac.sweep.grid import load_grid
from sb3_i2nac.sweep.shard import SHARD_KEYS
from sb3_i2nac.sweep.store import shard_path

needs_ray = pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray is not installed (.[ray])")
needs_proc = pytest.mark.skipif(not Path("/proc/self/fd").exists(), reason="finds Ray's processes through /proc")

# 12 runs in 4 shards of 3 learners; a shard takes about a second (1 to 3 learners that do not diverge x 4 episodes
# of 100 000 steps on one numba thread), so a test can kill a process mid-shard
GRID = tiny(name="ray-test", episodes=4, shard_size=3, learner={"warmup_episodes": 1, "episode_steps": 100_000})
NUM_SHARDS = 4


@pytest.fixture(scope="module")
def grid_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("ray_grid") / "grid.yml"
    path.write_text(yaml.safe_dump(GRID))
    return path


@pytest.fixture(scope="module")
def local_store(grid_file, tmp_path_factory) -> Path:
    """The grid run by the local executor: what every Ray run must reproduce."""
    out = tmp_path_factory.mktemp("ray_local") / "store"
    run_grid(load_grid(grid_file), out, progress=False)
    return out


def _ray_processes(folder: str) -> list[int]:
    """Processes (other than this one) with a file open in ``folder``: the Ray runtimes started in it."""
    pids = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) == os.getpid():
            continue
        try:
            if any(os.readlink(f"/proc/{entry}/fd/{fd}").startswith(folder) for fd in os.listdir(f"/proc/{entry}/fd")):
                pids.append(int(entry))
        except OSError:  # gone, or not ours to look at
            continue
    return pids


def _wait_gone(folder: str, timeout: float) -> list[int]:
    deadline = time.time() + timeout
    while (left := _ray_processes(folder)) and time.time() < deadline:
        time.sleep(0.2)
    return left


@pytest.fixture
def ray_dir(monkeypatch):
    """A fresh RAY_TMPDIR (short: Ray's socket paths must fit in 107 bytes); cleans up the runtimes started in it."""
    folder = tempfile.mkdtemp(prefix="ray", dir="/tmp")
    monkeypatch.setenv("RAY_TMPDIR", folder)
    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "0")
    yield folder
    if "ray" in sys.modules and sys.modules["ray"].is_initialized():
        sys.modules["ray"].shutdown()
    for pid in _wait_gone(folder, 10):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    _wait_gone(folder, 10)
    shutil.rmtree(folder, ignore_errors=True)


def _cli(grid_file: Path, out: Path, *flags: str) -> list[str]:
    return [sys.executable, "-m", "sb3_i2nac.sweep.cli", "run", str(grid_file), "--out", str(out), "--no-progress",
            "--executor", "ray", "--ray-num-cpus", "2", *flags]  # fmt: skip


def _assert_same_store(a: Path, b: Path, leftovers: frozenset[str] = frozenset()) -> None:
    """Same manifest, same shard files, same arrays (dtype and bits): nothing downstream can tell them apart.

    ``leftovers``: temp files that a SIGKILL during a write may leave in ``b`` (ignored by every reader).
    """
    assert (a / "manifest.json").read_bytes() == (b / "manifest.json").read_bytes()
    names = sorted(p.name for p in (a / "shards").iterdir())
    assert names == [shard_path(a, i).name for i in range(NUM_SHARDS)]  # every shard once
    assert sorted(p.name for p in (b / "shards").iterdir() if p.name not in leftovers) == names  # no other file
    for name in names:
        with np.load(a / "shards" / name) as x, np.load(b / "shards" / name) as y:
            assert sorted(x.files) == sorted(y.files) == sorted([*SHARD_KEYS, "code"])  # "code": store_shard's stamp
            for key in x.files:
                assert x[key].dtype == y[key].dtype, (name, key)
                np.testing.assert_array_equal(x[key], y[key], err_msg=f"{name}: {key}")


@needs_ray
@needs_proc
def test_ray_cli_run_equals_the_local_run(grid_file, local_store, ray_dir, tmp_path):
    """Through the CLI, with tasks of 3 shards (batches [0, 1, 2], [3]); the other tests run 1 shard per task."""
    out = tmp_path / "ray"
    res = subprocess.run(_cli(grid_file, out, "--shards-per-worker", "3"), capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert f'"shards_run": {NUM_SHARDS}' in res.stdout
    _assert_same_store(local_store, out)
    assert _wait_gone(ray_dir, 15) == []  # the driver stopped the runtime it started


@needs_ray
@needs_proc
def test_a_killed_ray_worker_is_retried(grid_file, local_store, ray_dir, tmp_path):
    """SIGKILL a worker process while it runs a shard: Ray reruns that task; every shard is stored once."""
    title = f"ray::{ray_executor.run_shards_task.__name__}".encode()
    killed: list[int] = []
    stop = threading.Event()

    def kill_first_busy_worker() -> None:
        while not stop.is_set():
            for entry in os.listdir("/proc"):
                try:
                    busy = entry.isdigit() and Path(f"/proc/{entry}/cmdline").read_bytes().startswith(title)
                except OSError:
                    continue
                if busy and int(entry) in _ray_processes(ray_dir):  # a worker of this test's runtime, mid-task
                    os.kill(int(entry), signal.SIGKILL)
                    killed.append(int(entry))
                    return
            time.sleep(0.01)

    killer = threading.Thread(target=kill_first_busy_worker, daemon=True)
    killer.start()
    stored: list[tuple[int, int]] = []
    try:
        done = ray_executor.run_grid_ray(
            load_grid(grid_file), tmp_path / "ray", progress=False, num_cpus=2,
            on_shard=lambda shard, info: stored.append((shard, info["pid"])),
        )  # fmt: skip
    finally:
        stop.set()
        killer.join()
    assert len(killed) == 1, "no worker was seen running a shard"
    # the killed worker was mid-task, yet every shard arrived, none from it: its task ran again elsewhere
    assert sorted(shard for shard, _ in stored) == done == list(range(NUM_SHARDS))
    assert killed[0] not in {pid for _, pid in stored}
    _assert_same_store(local_store, tmp_path / "ray")


@needs_ray
@needs_proc
def test_a_killed_ray_driver_resumes(grid_file, local_store, ray_dir, tmp_path):
    out = tmp_path / "ray"
    proc = subprocess.Popen(_cli(grid_file, out), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 180
    while not list((out / "shards").glob("*.npz")) and time.time() < deadline and proc.poll() is None:
        time.sleep(0.02)
    proc.kill()
    proc.wait()
    finished = sorted(p.name for p in (out / "shards").glob("*.npz"))
    assert 1 <= len(finished) < NUM_SHARDS, finished  # killed mid-run
    mtimes = {name: (out / "shards" / name).stat().st_mtime_ns for name in finished}
    leftovers = frozenset(p.name for p in (out / "shards").glob("*.tmp"))  # killed while writing a shard
    for pid in _wait_gone(ray_dir, 5):  # what the dead driver's runtime left behind
        os.kill(pid, signal.SIGKILL)

    res = subprocess.run(_cli(grid_file, out), capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert f'"shards_run": {NUM_SHARDS - len(finished)}' in res.stdout  # only the unfinished shards recomputed
    for name, mtime in mtimes.items():
        assert (out / "shards" / name).stat().st_mtime_ns == mtime
    _assert_same_store(local_store, out, leftovers)


@needs_ray
@needs_proc
def test_an_error_in_a_task_fails_loudly_and_stores_nothing_wrong(grid_file, ray_dir, tmp_path, monkeypatch):
    """A worker whose code differs from the driver's refuses to compute; the run ends naming every shard."""
    monkeypatch.setattr(ray_executor, "code_fingerprint", lambda: "not-this-code")  # the driver's view only
    with pytest.raises(ray_executor.ShardsFailedError, match="other code than the driver") as err:
        ray_executor.run_grid_ray(load_grid(grid_file), tmp_path / "ray", progress=False, num_cpus=2)
    assert sorted(err.value.failures) == list(range(NUM_SHARDS))
    assert (tmp_path / "ray" / "manifest.json").exists() and not list((tmp_path / "ray").glob("shards/*"))


def test_cli_without_ray_fails_before_compute(grid_file, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    out = tmp_path / "o"
    assert cli_main(["run", str(grid_file), "--out", str(out), "--executor", "ray"]) == 1
    assert 'needs Ray: pip install -e ".[ray]" (from a clone of the repository)' in capsys.readouterr().err
    assert not out.exists()


def test_the_install_hint_is_the_from_a_clone_form(capsys):
    """The package is installed from a clone (it is not on PyPI): the error and ``run --help`` say so."""
    assert ray_executor.INSTALL_HINT == 'pip install -e ".[ray]" (from a clone of the repository)'
    with pytest.raises(SystemExit):
        cli_main(["run", "--help"])
    help_text = capsys.readouterr().out
    assert f"needs Ray: {ray_executor.INSTALL_HINT}" in help_text and "sb3-i2nac[" not in help_text


def test_cli_ray_options_are_checked_before_compute(grid_file, tmp_path, capsys):
    bad = tmp_path / "bad.yml"
    bad.write_text(yaml.safe_dump({**GRID, "runs": 0}))
    assert cli_main(["run", str(bad), "--out", str(tmp_path / "o"), "--executor", "ray"]) == 2
    assert "runs" in capsys.readouterr().err
    for flags in (
        ["--address", "auto"],  # without --executor ray
        ["--executor", "ray", "--workers", "2"],
        ["--executor", "ray", "--address", "auto", "--ray-num-cpus", "2"],
        ["--executor", "ray", "--shards-per-worker", "0"],
        ["--executor", "ray", "--threads", "2"],  # Ray tasks run one numba thread each
    ):
        with pytest.raises(SystemExit) as exit_:
            cli_main(["run", str(grid_file), "--out", str(tmp_path / "o"), *flags])
        assert exit_.value.code == 2, flags
    assert not (tmp_path / "o").exists()
