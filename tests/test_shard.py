"""One shard: compaction, and checkpoints that a resumed shard continues bit for bit."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
from conftest import TINY, Stop, kill_once_it_writes, stop_after, straight_run_and_cli

from sb3_i2nac.sweep.grid import parse_grid
from sb3_i2nac.sweep.shard import run_shard
from sb3_i2nac.sweep.store import load_results, shard_path


def test_compacting_frozen_learners_changes_no_result():
    grid = parse_grid(TINY, episodes=4)
    a = run_shard(grid, 0, compact=False)
    b = run_shard(grid, 0, compact=True)
    assert (a["diverged_episode"] >= 0).any()  # something to compact
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])


def test_checkpointed_shard_continues_bit_for_bit(tmp_path):
    grid = parse_grid(TINY, episodes=5)
    straight = run_shard(grid, 0)
    assert (straight["diverged_episode"] >= 0).any() and (straight["diverged_episode"] < 0).any()
    checkpoint = tmp_path / "shard_00000.npz"
    for stop in (1, 3):  # stopped twice: after episode 1, then (resumed) after episode 4
        with pytest.raises(Stop):
            run_shard(grid, 0, on_episode=stop_after(stop), checkpoint=checkpoint, checkpoint_seconds=0)
    with np.load(checkpoint) as data:
        assert int(data["population/episode"]) == 4 and data["rewards"].shape == (5, 4)
        assert len(data["population/members"]) < 5  # frozen learners were compacted away before the checkpoint
    computed = []
    resumed = run_shard(grid, 0, on_episode=computed.append, checkpoint=checkpoint, checkpoint_seconds=0)
    assert len(computed) == 1  # only the last episode
    for key in straight:
        np.testing.assert_array_equal(resumed[key], straight[key])


def test_checkpoint_of_other_code_or_a_broken_file_is_not_resumed(tmp_path, monkeypatch):
    import sb3_i2nac.sweep.shard as shard_module

    grid = parse_grid(TINY, episodes=3)
    straight = run_shard(grid, 1)
    checkpoint = tmp_path / "shard_00001.npz"
    with pytest.raises(Stop):
        run_shard(grid, 1, on_episode=stop_after(2), checkpoint=checkpoint, checkpoint_seconds=0)
    monkeypatch.setattr(shard_module, "code_fingerprint", lambda: "other-code")
    computed = []
    with pytest.warns(UserWarning, match="another code .* the shard starts over"):  # "code": fingerprint + device
        result = run_shard(grid, 1, on_episode=computed.append, checkpoint=checkpoint, checkpoint_seconds=0)
    assert len(computed) == 3
    for key in straight:
        np.testing.assert_array_equal(result[key], straight[key])
    with pytest.warns(UserWarning, match="another shard"):
        run_shard(grid, 0, checkpoint=checkpoint)  # shard 1's checkpoint offered to shard 0
    checkpoint.write_bytes(b"not a zip file")
    with pytest.warns(UserWarning, match="starts over"):
        result = run_shard(grid, 1, checkpoint=checkpoint)
    np.testing.assert_array_equal(result["rewards"], straight["rewards"])


def test_killed_run_continues_the_shard_in_flight(tmp_path):
    # one shard that takes seconds (10 learners that do not diverge x 6 episodes of 50 000 steps, half a second
    # each); the driver is killed once its checkpoint exists
    learner = {"warmup_episodes": 1, "episode_steps": 50_000}
    straight, resumed, cmd = straight_run_and_cli(tmp_path, episodes=6, shard_size=20, learner=learner)
    partial = resumed / "partial" / "shard_00000.npz"
    kill_once_it_writes([*cmd, "--checkpoint-seconds", "0"], partial)
    assert partial.exists() and not shard_path(resumed, 0).exists()
    with np.load(partial) as data:
        done = int(data["population/episode"])
    assert 1 <= done < 6

    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert not partial.exists()  # dropped once the shard was stored
    a, b = load_results(straight), load_results(resumed)
    for key in ("runs", "rewards", "diverged_episode", "diverged_quantity"):
        np.testing.assert_array_equal(a[key], b[key])


def test_an_infinite_parameter_is_a_divergence_whatever_the_threshold():
    """Finding 3: with ``divergence_threshold: inf`` (allowed: never diverge on size) the test
    ``not (sqrt(||x||^2) <= threshold)`` let a parameter of infinite norm through (sqrt(inf) <= inf): a learner
    went on with ``v = inf`` until a nan stopped it. Non-finite is a divergence under any threshold: no active
    learner ever holds a non-finite ``w``, ``theta`` or ``v``, and the one that blows up is recorded diverged."""
    import math

    from sb3_i2nac.sweep.shard import population_for

    # step sizes large enough that the critic's weights overflow within an episode (alpha = 1: w's before v's)
    algorithms = {"NTD": {"alpha": [1.0, 1e-2], "alpha_v": [10.0], "alpha_theta": [10.0]}}
    learner = {"warmup_episodes": 0, "episode_steps": 2000, "divergence_threshold": math.inf}
    grid = parse_grid({**TINY, "runs": 1, "learner": learner, "algorithms": algorithms})
    population = population_for(grid, grid.shard_runs(0))
    population.reset_episode()
    for step in range(grid.learner_spec().episode_steps):
        population.step(1)
        for name in ("w", "theta", "v"):
            values = getattr(population, name)[population.active]
            assert np.isfinite(values).all(), f"step {step}: an active learner holds a non-finite {name}"
    episode, quantity = population.divergence_record()
    assert episode[0] == 0 and quantity[0] >= 0  # alpha = 1: diverged in episode 0
