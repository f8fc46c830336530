"""A store that cannot lie: shard files that say what they are and are checked by every reader, a folder
without a manifest adopted only by its own grid, and one writer at a time (the store's lock)."""

from __future__ import annotations

import json
import shutil
import signal
import stat
import struct
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import TINY, straight_run_and_cli, write_tiny

from sb3_i2nac.sweep.cli import main as cli_main
from sb3_i2nac.sweep.executors import run_grid
from sb3_i2nac.sweep.grid import load_grid, parse_grid
from sb3_i2nac.sweep.report import write_report
from sb3_i2nac.sweep.shard import RUN_ARRAYS
from sb3_i2nac.sweep.store import (
    LOCK_FILE,
    StoreInUseError,
    StoreMismatchError,
    load_results,
    lock_store,
    shard_path,
    store_status,
)


def _one_line(err: str) -> str:
    """The one line a CLI failure prints (no traceback)."""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def _arrays(out: Path, shard: int) -> dict[str, np.ndarray]:
    with np.load(shard_path(out, shard)) as data:
        return {key: data[key] for key in data.files}


def _assert_same_results(a: Path, b: Path) -> None:
    x, y = load_results(a), load_results(b)
    for key in RUN_ARRAYS:
        np.testing.assert_array_equal(x[key], y[key], err_msg=key)


def test_a_store_without_manifest_is_adopted_only_by_its_own_grid(tmp_path, capsys):
    """Finding 1: a store that lost its manifest.json was taken over by any grid of as many shards (shards_run
    0, the old results reported under the new config). Its shard files now say whose they are."""
    path = write_tiny(tmp_path)
    store = tmp_path / "store"
    assert cli_main(["run", str(path), "--out", str(store), "--no-progress"]) == 0
    (store / "manifest.json").unlink()
    before = {p.name: p.stat().st_mtime_ns for p in (store / "shards").iterdir()}
    assert load_grid(path, episodes=4).num_shards == load_grid(path).num_shards
    capsys.readouterr()
    code = cli_main(["run", str(path), "--out", str(store), "--no-progress", "--episodes", "4"])
    line = _one_line(capsys.readouterr().err.split("\n", 1)[1])  # after the "grid tiny: ..." line
    assert code == 2 and "has no manifest.json but holds 3 shard or checkpoint file(s) of the grid" in line
    assert "shards/shard_00000.npz" in line and "use another --out" in line
    assert not (store / "manifest.json").exists()  # nothing written, nothing removed
    assert {p.name: p.stat().st_mtime_ns for p in (store / "shards").iterdir()} == before
    # its own grid adopts it: nothing recomputed, the manifest written again
    assert cli_main(["run", str(path), "--out", str(store), "--no-progress"]) == 0
    assert '"shards_run": 0' in capsys.readouterr().out
    assert json.loads((store / "manifest.json").read_text())["fingerprint"] == load_grid(path).fingerprint()
    assert {p.name: p.stat().st_mtime_ns for p in (store / "shards").iterdir()} == before


def test_a_shard_of_another_grid_is_counted_missing_and_recomputed(tmp_path):
    """A shard file copied in from a store of another grid of the same shape (another seed): every reader
    refuses it by its fingerprint; the next run recomputes it."""
    grid, other = parse_grid(TINY), parse_grid(TINY, seed=2)
    run_grid(grid, tmp_path / "store", progress=False)
    run_grid(other, tmp_path / "other", progress=False)
    shutil.copytree(tmp_path / "store", tmp_path / "kept")
    shutil.copy(shard_path(tmp_path / "other", 0), shard_path(tmp_path / "store", 0))
    status = store_status(tmp_path / "store")
    assert status["finished_shards"] == grid.num_shards - 1
    [bad] = status["unusable_shards"]
    assert bad["shard"] == 0 and f"another grid (fingerprint {other.fingerprint()}" in bad["reason"]
    assert load_results(tmp_path / "store")["unusable_shards"].keys() == {0}
    with pytest.warns(UserWarning, match=r"shard_00000.npz: holds results of another grid .* recomputing it"):
        assert run_grid(grid, tmp_path / "store", progress=False) == [0]
    _assert_same_results(tmp_path / "kept", tmp_path / "store")


def test_a_shard_in_the_wrong_slot_is_named_counted_missing_and_recomputed(tmp_path, capsys):
    """Finding 2: a valid shard copied into another slot made report count its runs twice (2 diverged runs in a
    set of 1 run) and exit 0. Now it is named, counted as missing, and the next run recomputes it."""
    path = write_tiny(tmp_path, runs=1, shard_size=3)  # 6 sets of 1 run; NTD at alpha = 1 (set 0) diverges
    grid = load_grid(path)
    store, without = tmp_path / "store", tmp_path / "without"
    run_grid(grid, store, progress=False)
    shutil.copytree(store, tmp_path / "kept")
    shutil.copy(shard_path(store, 0), shard_path(store, 1))  # shard 0's file in shard 1's place
    shutil.copytree(store, without)
    shard_path(without, 1).unlink()
    write_report(without)

    assert cli_main(["report", str(store)]) == 0
    err = capsys.readouterr().err
    assert "shard_00001.npz: holds shard 0's results, not shard 1's; counted as missing" in _one_line(err)
    assert (store / "table1.csv").read_text() == (without / "table1.csv").read_text()
    assert (store / "sets.csv").read_text() == (without / "sets.csv").read_text()
    assert "**1 shard file(s) unusable**" in (store / "table1.md").read_text()
    status = store_status(store)
    assert status["finished_shards"] == 1 and [b["shard"] for b in status["unusable_shards"]] == [1]

    assert cli_main(["run", str(path), "--out", str(store), "--no-progress"]) == 0
    out = capsys.readouterr()
    assert '"shards_run": 1' in out.out and "shard_00001.npz: holds shard 0's results" in out.err
    _assert_same_results(tmp_path / "kept", store)
    assert store_status(store)["unusable_shards"] == []


def _corrupt_inside(path: Path, entry: str) -> None:
    """Flip a byte in the data of one entry of an .npz (past its local header and its .npy header)."""
    with zipfile.ZipFile(path) as archive:
        info = archive.getinfo(entry)
    raw = bytearray(path.read_bytes())
    name_length, extra_length = struct.unpack("<HH", raw[info.header_offset + 26 : info.header_offset + 30])
    data = info.header_offset + 30 + name_length + extra_length
    raw[data + 128 + info.file_size // 2] ^= 0xFF  # an .npy header is 128 bytes here
    path.write_bytes(bytes(raw))


def test_a_truncated_or_corrupt_shard_is_reported_then_recomputed_bit_equal(tmp_path, capsys):
    """Finding 8: a truncated or corrupt shard file counted as finished in status, was skipped by run, and
    killed report and export with a BadZipFile traceback not naming it."""
    path = write_tiny(tmp_path)
    store = tmp_path / "store"
    run_grid(load_grid(path), store, progress=False)
    shutil.copytree(store, tmp_path / "kept")
    kept = [_arrays(store, i) for i in range(3)]
    truncated, corrupt = shard_path(store, 1), shard_path(store, 2)
    truncated.write_bytes(truncated.read_bytes()[: truncated.stat().st_size // 2])
    _corrupt_inside(corrupt, "rewards.npy")

    assert cli_main(["status", str(store)]) == 0
    out = capsys.readouterr()
    status = json.loads(out.out)
    assert status["finished_shards"] == 1
    assert [(b["shard"], b["reason"].split(" (")[0]) for b in status["unusable_shards"]] == [
        (1, "unreadable"),
        (2, "unreadable"),
    ]
    assert "CRC" in status["unusable_shards"][1]["reason"]  # a flipped byte fails its entry's checksum
    assert f"{truncated}: unreadable" in out.err and f"{corrupt}: unreadable" in out.err

    assert cli_main(["report", str(store)]) == 0
    err = capsys.readouterr().err
    assert f"{truncated}: unreadable (BadZipFile" in err and f"{corrupt}: unreadable (BadZipFile" in err
    assert "Traceback" not in err
    assert "Finished shards: 1 of 3" in (store / "table1.md").read_text()

    assert cli_main(["export", str(store), "--set", "3", "--run", "1", "--out", str(tmp_path / "m.zip")]) == 2
    line = _one_line(capsys.readouterr().err)
    assert f"{truncated}: unreadable" in line and "rerun the grid" in line  # set 3, run 1: run 7, in shard 1

    assert cli_main(["run", str(path), "--out", str(store), "--no-progress"]) == 0
    out = capsys.readouterr()
    assert '"shards_run": 2' in out.out
    assert f"i2nac-sweep: warning: {truncated}: unreadable" in out.err  # one line per recomputed file
    for i in range(3):  # bit for bit the shards of before, identity and provenance included
        again = _arrays(store, i)
        assert again.keys() == kept[i].keys()
        for key, value in kept[i].items():
            assert again[key].dtype == value.dtype, key
            np.testing.assert_array_equal(again[key], value, err_msg=f"shard {i}: {key}")
    _assert_same_results(tmp_path / "kept", store)


def test_shard_files_say_what_they_are_and_have_the_manifests_mode(tmp_path):
    """Each shard file holds its grid's fingerprint, its index and its runs' keys; and it is created with the
    manifest's mode (0644 under umask 022), not mkstemp's 0600 (finding 10)."""
    grid = parse_grid(TINY)
    run_grid(grid, tmp_path, progress=False)
    for i in range(grid.num_shards):
        data = _arrays(tmp_path, i)
        assert str(data["grid_fingerprint"]) == grid.fingerprint() and int(data["shard"]) == i
        np.testing.assert_array_equal(data["runs"], grid.shard_runs(i))
        np.testing.assert_array_equal(data["run_keys"], grid.run_keys(grid.shard_runs(i)))
    mode = stat.S_IMODE((tmp_path / "manifest.json").stat().st_mode)
    assert {stat.S_IMODE(shard_path(tmp_path, i).stat().st_mode) for i in range(grid.num_shards)} == {mode}
    assert mode & 0o044  # readable by others, as the manifest (umask 022)


def test_a_second_writer_is_refused_while_the_first_runs_and_the_first_is_unharmed(tmp_path, capsys):
    """Finding 7: a second run into a store in use deleted the first one's temp files (its os.replace then
    crashed) even when it was then refused for another grid, and two identical runs each computed every shard.
    Now the first run holds the store's lock: a second one is refused before it touches anything."""
    learner = {"warmup_episodes": 1, "episode_steps": 30_000}  # one shard of 12 runs, about 0.3 s per episode
    straight, store, cmd = straight_run_and_cli(tmp_path, episodes=10, shard_size=20, learner=learner)
    first = subprocess.Popen(
        [*cmd, "--checkpoint-seconds", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        deadline = time.time() + 120
        while not (store / "partial" / "shard_00000.npz").exists() and time.time() < deadline:
            time.sleep(0.02)
        assert first.poll() is None, "the first run ended before the second one could try"
        grid_file = cmd[cmd.index("run") + 1]
        for extra in ([], ["--episodes", "11"]):  # the same grid, and another one
            capsys.readouterr()
            code = cli_main(["run", grid_file, "--out", str(store), "--no-progress", *extra])
            err = capsys.readouterr().err.strip().splitlines()[-1]
            assert code == 2 and f"{store} is in use by another i2nac-sweep run (pid {first.pid} on " in err, err
            assert f"lock {store / LOCK_FILE}" in err
        assert first.poll() is None, "the first run ended while the second one tried: the test proved nothing"
        with pytest.raises(StoreInUseError):
            run_grid(parse_grid(TINY), store, progress=False)  # the API too
        out, err = first.communicate(timeout=300)
    finally:
        first.kill()
    assert first.returncode == 0, err
    assert '"shards_run": 1' in out
    _assert_same_results(straight, store)
    assert (
        run_grid(parse_grid(json.loads((store / "manifest.json").read_text())["config"]), store, progress=False) == []
    )


def test_the_lock_is_held_for_the_block_reentrant_and_released(tmp_path):
    """lock_store: another process is refused while this one holds the lock (also for a store of another
    grid: before anything is read), this process may take it again, and it is free once the block ends."""
    probe = (
        "import sys\nfrom sb3_i2nac.sweep.store import lock_store, StoreInUseError\n"
        "try:\n    with lock_store(sys.argv[1]):\n        print('locked')\n"
        "except StoreInUseError as err:\n    print('refused', err)\n"
    )
    with lock_store(tmp_path):
        with lock_store(tmp_path):  # re-entrant
            pass
        held = subprocess.run([sys.executable, "-c", probe, str(tmp_path)], capture_output=True, text=True, timeout=60)
        assert held.stdout.startswith("refused") and "in use by another i2nac-sweep run (pid" in held.stdout
    free = subprocess.run([sys.executable, "-c", probe, str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert free.stdout.strip() == "locked", free.stderr
    # open_store refuses a store of another grid naming the keys that differ
    run_grid(parse_grid(TINY), tmp_path / "store", progress=False, shards=[0])
    with pytest.raises(StoreMismatchError, match=r"differing: episodes \(3 there, 5 here\); fingerprint "):
        run_grid(parse_grid(TINY, episodes=5), tmp_path / "store", progress=False)


def _ctrl_c_as_in_a_terminal() -> None:
    """In the child before exec: SIGINT at its default and unblocked, as a command started from a terminal has
    it (a child inherits an ignored or blocked SIGINT, and Python then installs no KeyboardInterrupt handler; in
    the full suite an earlier test's libraries can leave the pytest process so, and the run ignored the Ctrl-C)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def test_ctrl_c_during_run_says_how_to_resume(tmp_path):
    """Finding 9: Ctrl-C during run printed a traceback. Now one line says to rerun the same command, and
    the rerun resumes from the last checkpoint to the results of an uninterrupted run."""
    learner = {"warmup_episodes": 1, "episode_steps": 30_000}
    straight, store, cmd = straight_run_and_cli(tmp_path, episodes=8, shard_size=20, learner=learner)
    proc = subprocess.Popen(
        [*cmd, "--checkpoint-seconds", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_ctrl_c_as_in_a_terminal,
    )
    try:
        deadline = time.time() + 120
        while not (store / "partial" / "shard_00000.npz").exists() and time.time() < deadline:
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert err.strip().splitlines()[-1] == (
        "i2nac-sweep: interrupted; rerun the same command to resume from the last checkpoint"
    )
    assert (store / "partial" / "shard_00000.npz").exists()
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    _assert_same_results(straight, store)
