"""The results store: resuming a killed run, continuing to more episodes, status, provenance, export."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import TINY, Stop, kill_once_it_writes, stop_after, straight_run_and_cli

from sb3_i2nac import I2NAC
from sb3_i2nac.sweep.cli import main as cli_main
from sb3_i2nac.sweep.executors import run_grid
from sb3_i2nac.sweep.grid import parse_grid
from sb3_i2nac.sweep.report import write_report
from sb3_i2nac.sweep.shard import RUN_ARRAYS, run_shard
from sb3_i2nac.sweep.store import (
    Checkpoint,
    StoreMismatchError,
    checkpoint_episodes,
    continue_store,
    load_results,
    open_store,
    partial_path,
    shard_path,
    store_status,
)


def test_killed_run_resumes_to_identical_results(tmp_path):
    # a grid whose shards take about a second each, so the run can be killed between shard files
    learner = {"warmup_episodes": 1, "episode_steps": 100_000}
    straight, resumed, cmd = straight_run_and_cli(tmp_path, episodes=4, shard_size=3, learner=learner)
    kill_once_it_writes(cmd, shard_path(resumed, 0))
    finished = sorted(p.name for p in (resumed / "shards").glob("*.npz"))
    assert 1 <= len(finished) < 4, finished  # killed mid-run
    # a kill during a write leaves at most a temp file, never a partial .npz; the rerun removes temp files
    for p in (resumed / "shards").glob("*.npz"):
        with np.load(p) as data:
            assert data["rewards"].shape[1] == 4
    mtimes = {p.name: p.stat().st_mtime_ns for p in (resumed / "shards").glob("*.npz")}

    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert f'"shards_run": {4 - len(finished)}' in out.stdout  # only the unfinished work is recomputed
    for name, mtime in mtimes.items():
        assert (resumed / "shards" / name).stat().st_mtime_ns == mtime
    assert not list((resumed / "shards").glob("*.tmp"))
    a, b = load_results(straight), load_results(resumed)
    for key in ("runs", "rewards", "diverged_episode", "diverged_quantity"):
        np.testing.assert_array_equal(a[key], b[key])


def _tiny_file(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.yml"
    path.write_text(yaml.safe_dump(TINY, sort_keys=False))  # the file's order orders the runs
    return path


def test_a_store_continued_to_more_episodes_equals_the_longer_run(tmp_path):
    """--continue-from: a finished 3-episode store continued to 6 episodes equals the 6-episode grid run from
    the start (rewards, divergence records, final states), and only the new episodes are computed."""
    short, long = parse_grid(TINY), parse_grid(TINY, episodes=6)
    run_grid(short, tmp_path / "short", progress=False)
    run_grid(long, tmp_path / "straight", progress=False)
    seeded = continue_store(long, tmp_path / "continued", tmp_path / "short")
    assert seeded == list(range(long.num_shards))
    with np.load(partial_path(tmp_path / "continued", 0)) as data:
        assert int(data["population/episode"]) == 3
    code = cli_main(["run", "--no-progress", "--episodes", "6", "--out", str(tmp_path / "continued"),
                     "--continue-from", str(tmp_path / "short"), str(_tiny_file(tmp_path))])  # fmt: skip
    assert code == 0
    a, b = load_results(tmp_path / "straight"), load_results(tmp_path / "continued")
    assert (a["diverged_episode"] >= 0).any() and (a["diverged_episode"] < 0).any()
    for key in RUN_ARRAYS:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    assert b["continued_from"] == {"store": str(tmp_path / "short"), "episodes": 3, "fingerprint": short.fingerprint()}
    assert a["continued_from"] is None
    assert not list((tmp_path / "continued" / "partial").glob("*.npz"))
    # another grid, a store that is not shorter, or the Ray executor are refused before anything is written
    with pytest.raises(StoreMismatchError, match=r"besides episodes, \['runs'\] differ"):
        continue_store(parse_grid(TINY, episodes=6, runs=3), tmp_path / "other", tmp_path / "short")
    with pytest.raises(ValueError, match="has 6 episodes per run; continuing needs more"):
        continue_store(parse_grid(TINY, episodes=6), tmp_path / "other", tmp_path / "straight")
    with pytest.raises(FileNotFoundError, match="not an i2nac-sweep results folder"):
        continue_store(long, tmp_path / "other", tmp_path / "nowhere")
    assert not (tmp_path / "other").exists()
    with pytest.raises(SystemExit):
        cli_main(["run", "--out", "x", "--executor", "ray", "--continue-from", "y", str(_tiny_file(tmp_path))])


def test_rerun_into_a_folder_of_another_grid_fails(tmp_path):
    run_grid(parse_grid(TINY), tmp_path / "out", progress=False, shards=[0])
    with pytest.raises(StoreMismatchError, match="different grid"):
        run_grid(parse_grid(TINY, episodes=5), tmp_path / "out", progress=False)


def test_stale_temp_files_of_a_killed_write_are_removed(tmp_path):
    grid = parse_grid(TINY)
    run_grid(grid, tmp_path, progress=False, shards=[0])
    stale = tmp_path / "shards" / "shard_00001abc.tmp"
    stale.write_bytes(b"half a zip")
    run_grid(grid, tmp_path, progress=False, shards=[1])
    assert not stale.exists()
    assert sorted(p.name for p in (tmp_path / "shards").iterdir()) == ["shard_00000.npz", "shard_00001.npz"]


def test_store_drops_checkpoints_of_stored_shards_and_bad_checkpoint_seconds(tmp_path):
    grid = parse_grid(TINY)
    run_grid(grid, tmp_path, progress=False, shards=[0])
    stale = tmp_path / "partial" / "shard_00000.npz"
    stale.parent.mkdir(exist_ok=True)
    stale.write_bytes(b"left by a run killed between storing the shard and dropping its checkpoint")
    (tmp_path / "partial" / "shard_00001xyz.tmp").write_bytes(b"half")
    run_grid(grid, tmp_path, progress=False, shards=[1])
    assert not list((tmp_path / "partial").iterdir())
    with pytest.raises(ValueError, match="checkpoint_seconds must be >= 0"):
        run_grid(grid, tmp_path, progress=False, checkpoint_seconds=-1)
    cli = [sys.executable, "-m", "sb3_i2nac.sweep.cli", "run", "x.yml", "--out", str(tmp_path)]
    out = subprocess.run([*cli, "--checkpoint-seconds", "-1"], capture_output=True, text=True)
    assert out.returncode == 2 and "--checkpoint-seconds must be >= 0" in out.stderr


def test_shards_carry_the_code_that_computed_them_and_the_report_says_so(tmp_path, monkeypatch):
    import sb3_i2nac.sweep.shard as shard_module

    grid = parse_grid(TINY)
    run_grid(grid, tmp_path, progress=False, shards=[0])
    here = f"{shard_module.code_fingerprint()} on cpu"
    assert load_results(tmp_path)["computed_by"] == {here: 1}
    write_report(tmp_path)
    table = (tmp_path / "table1.md").read_text()
    assert (
        f"Computed by (code fingerprint: sources and numerical libraries' versions; device): {here} (1 shards)."
        in table
    )
    monkeypatch.setattr(shard_module, "code_fingerprint", lambda: "other-code")  # the store resumed by other code
    run_grid(grid, tmp_path, progress=False)
    assert load_results(tmp_path)["computed_by"] == {here: 1, "other-code on cpu": grid.num_shards - 1}
    write_report(tmp_path)
    assert "**Computed by 2 code versions or devices**" in (tmp_path / "table1.md").read_text()


def test_status_of_a_store_in_flight_and_finished(tmp_path):
    grid = parse_grid(TINY, episodes=5)
    out = tmp_path / "store"
    open_store(grid, out)
    with pytest.raises(Stop):  # shard 0 stopped after 2 episodes, its checkpoint in the store
        run_shard(grid, 0, on_episode=stop_after(2), checkpoint=partial_path(out, 0), checkpoint_seconds=0)
    status = store_status(out)
    assert (status["finished_shards"], status["num_shards"], status["episodes"]) == (0, grid.num_shards, 5)
    [flight] = status["in_flight"]
    assert (flight["shard"], flight["episode"], flight["learners"]) == (0, 2, len(grid.shard_runs(0)))
    assert flight["resumable_here"] and flight["code"].startswith(status["this_code"])
    assert checkpoint_episodes(out, 0) == Checkpoint.read(partial_path(out, 0)).episode == 2  # one entry read
    assert checkpoint_episodes(out, 1) == 0  # no checkpoint
    run_grid(grid, out, progress=False)
    done = load_results(out)["diverged_episode"][: len(grid.shard_runs(0))]
    assert flight["diverged"] == int(((done >= 0) & (done < 2)).sum()) > 0  # TINY's alpha = 1 NTD diverges at once
    status = store_status(out)
    assert status["finished_shards"] == grid.num_shards and status["in_flight"] == []
    cli = [sys.executable, "-m", "sb3_i2nac.sweep.cli", "status", str(tmp_path / "nothing")]
    failed = subprocess.run(cli, capture_output=True, text=True)
    assert failed.returncode == 2 and "not an i2nac-sweep results folder" in failed.stderr


def test_export_a_stored_run_as_an_sb3_model(tmp_path):
    """i2nac-sweep export: a finished run's final theta, w, v become an I2NAC/INAC model that loads and learns;
    a diverged run and an unknown set are refused with a message."""
    from sb3_i2nac import INAC
    from sb3_i2nac.sweep.cli import main as cli_main
    from sb3_i2nac.sweep.store import export_run

    grid = parse_grid(TINY)
    run_grid(grid, tmp_path, progress=False)
    results = load_results(tmp_path)
    index = 3 * grid.runs + 1  # I2NAC beta = alpha at alpha = 1e-2, run 1: does not diverge
    assert results["diverged_episode"][index] == -1
    out = tmp_path / "model.zip"
    assert cli_main(["export", str(tmp_path), "--set", "3", "--run", "1", "--out", str(out)]) == 0
    model = I2NAC.load(out)
    np.testing.assert_array_equal(model.policy.theta.numpy(), results["final_theta"][index])
    np.testing.assert_array_equal(model.npg_estimate, results["final_w"][index])
    np.testing.assert_array_equal(model.policy.value_weights.numpy(), results["final_v"][index])
    hp = grid.sets[3]
    assert (model.npg_learning_rate, model.beta, model.learning_rate) == (hp.alpha, hp.beta, hp.alpha_theta)
    assert model.episodes_completed == grid.episodes and model.noise_key == int(grid.run_keys([index])[0])
    assert isinstance(export_run(tmp_path, 1, 0), INAC)  # NTD at alpha = 1e-2
    assert results["diverged_episode"][0] >= 0  # NTD at alpha = 1: diverged
    with pytest.raises(ValueError, match="set 0, run 0 diverged"):
        export_run(tmp_path, 0, 0)
    assert cli_main(["export", str(tmp_path), "--set", "99", "--run", "0", "--out", str(out)]) == 2
