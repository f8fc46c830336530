"""The report of a store: Table 1, sets.csv, breakdowns, figures, TensorBoard."""

from __future__ import annotations

import copy
import csv
from pathlib import Path

import numpy as np
import pytest
from conftest import TINY

from sb3_i2nac.sweep.cli import main as cli_main
from sb3_i2nac.sweep.executors import run_grid
from sb3_i2nac.sweep.grid import parse_grid
from sb3_i2nac.sweep.report import write_report
from sb3_i2nac.sweep.rows import algorithm_labels, block_layout, read_sets_csv
from sb3_i2nac.sweep.shard import run_shard
from sb3_i2nac.sweep.stats import wilson_interval
from sb3_i2nac.sweep.store import load_results
from sb3_i2nac.sweep.tables import table1


def test_algorithm_labels_stay_distinct():
    config = copy.deepcopy(TINY)
    config["algorithms"] = {
        "NTD": {**TINY["algorithms"]["NTD"], "critic": "implicit"},
        "NTD_implicit": {**TINY["algorithms"]["NTD"], "critic": "implicit"},
        "I2NAC_implicit": {**TINY["algorithms"]["I2NAC"], "critic": "normalized"},
    }
    assert algorithm_labels(parse_grid(config)) == {
        "NTD": "NTD+implicit critic",
        "NTD_implicit": "NTD_implicit+implicit critic",  # "NTD+implicit critic" is taken
        "I2NAC_implicit": "I2NAC_implicit+normalized critic",  # the suffix is not its critic's
    }


def test_report_on_a_tiny_grid(tmp_path):
    grid = parse_grid(TINY)
    run_grid(grid, tmp_path, progress=False)
    result = write_report(tmp_path)
    raw = load_results(tmp_path)
    # recount divergent sets from the raw arrays
    per_set = raw["diverged_episode"].reshape(len(grid.sets), grid.runs)
    divergent = (per_set >= 0).any(axis=1)
    rows = {t["group"]: t for t in result["table"]}
    ntd = [i for i, s in enumerate(grid.sets) if s.algorithm == "NTD"]
    i2nac = [i for i, s in enumerate(grid.sets) if s.algorithm == "I2NAC"]
    assert rows["NTD"]["sets"] == 2 and rows["NTD"]["divergent_sets"] == int(divergent[ntd].sum())
    assert rows["I2NAC (all beta)"]["sets"] == 4 and rows["I2NAC (all beta)"]["divergent_sets"] == int(
        divergent[i2nac].sum()
    )
    for name in ("table1.csv", "table1.md", "divergence.json", "best_sets.json"):
        assert (tmp_path / name).stat().st_size > 0
    # sets.csv: every set once, its divergence and final reward recomputed from the raw arrays
    with open(tmp_path / "sets.csv") as fh:
        table = list(csv.DictReader(fh))
    assert [int(r["set"]) for r in table] == list(range(len(grid.sets)))
    rewards = raw["rewards"].reshape(len(grid.sets), grid.runs, grid.episodes)
    tail = max(1, grid.episodes // 10)
    blocks, size = block_layout(grid.episodes)
    assert sum(name.startswith("block_") for name in table[0]) == blocks
    for i, r in enumerate(table):
        assert r["algorithm"] == grid.sets[i].algorithm and float(r["alpha"]) == grid.sets[i].alpha
        assert int(r["diverged_runs"]) == int((per_set[i] >= 0).sum())
        assert (r["divergent"] == "True") == bool(divergent[i])
        if divergent[i]:
            first = per_set[i][per_set[i] >= 0].min()
            assert r["final_reward"] == "nan" and int(r["first_diverged_episode"]) == first
            assert [r[f"block_{b + 1}"] != "" for b in range(blocks)] == [b < first // size for b in range(blocks)]
        else:
            finals = rewards[i][:, -tail:].mean(axis=1)
            assert float(r["final_reward"]) == pytest.approx(finals.mean(), abs=1e-12)
            assert float(r["final_reward_std"]) == pytest.approx(finals.std(), abs=1e-12)
            means = rewards[i].mean(axis=0)[: blocks * size].reshape(blocks, size).mean(axis=1)
            np.testing.assert_allclose([float(r[f"block_{b + 1}"]) for b in range(blocks)], means, rtol=1e-5, atol=1e-6)
    # final reward by step size: NTD at alpha = 1 diverges (no sets), at 0.01 one set; I2NAC beta = 1 per alpha_v
    ntd = result["by_step_size"]["NTD"]["alpha"]
    assert ntd["1"] == {"sets": 0} and ntd["0.01"]["sets"] == 1
    assert ntd["0.01"]["mean_final_reward"] == pytest.approx(float(table[1]["final_reward"]), abs=1e-12)
    both = result["by_step_size"]["I2NAC beta=1"]["alpha_v"]["0.001"]
    finals = [float(table[i]["final_reward"]) for i in (4, 5)]
    assert both["sets"] == 2 and both["mean_final_reward"] == pytest.approx(np.mean(finals), abs=1e-12)
    assert both["best_final_reward"] == pytest.approx(max(finals), abs=1e-12)
    assert both["best_set"]["alpha"] == grid.sets[4 + int(np.argmax(finals))].alpha
    assert {Path(p).name for p in result["figures"]} == {
        "curves_NTD.png",
        "curves_I2NAC_beta-alpha.png",
        "curves_I2NAC_beta-1.png",
    }
    assert "| NTD | 2 |" in (tmp_path / "table1.md").read_text()
    # Table 1 from sets.csv alone equals the store's; its interval and warm-up split recounted from the raw arrays
    assert table1(read_sets_csv(tmp_path / "sets.csv"), grid.learner_spec().warmup_episodes) == result["table"]
    first = np.where(divergent, np.where(per_set >= 0, per_set, grid.episodes).min(axis=1), -1)
    warmup = grid.learner_spec().warmup_episodes
    ntd_sets = [i for i, s in enumerate(grid.sets) if s.algorithm == "NTD"]
    for name, members in (("NTD", ntd_sets), ("I2NAC (all beta)", i2nac)):
        row, k = rows[name], int(divergent[members].sum())
        assert (row["rate_low"], row["rate_high"]) == wilson_interval(k, len(members))
        assert row["diverged_in_warmup"] == int(((first[members] >= 0) & (first[members] < warmup)).sum())
        assert row["diverged_in_warmup"] + row["diverged_after"] == k
        quantity = raw["diverged_quantity"].reshape(len(grid.sets), grid.runs)[members]
        assert [row["first_w"], row["first_theta"], row["first_v"]] == [int((quantity == q).sum()) for q in range(3)]
    assert rows["NTD"]["diverged_in_warmup"] == 1  # alpha = 1 diverges in its first episode


def test_tiny_grid_with_critics_runs_and_reports(tmp_path):
    base = copy.deepcopy(TINY)  # (a YAML round trip would sort the algorithms, and so reorder the runs)
    base["episodes"], base["learner"]["episode_steps"] = 2, 30
    config = copy.deepcopy(base)
    config["algorithms"]["NTD_implicit"] = {**config["algorithms"]["NTD"], "critic": "implicit"}
    config["algorithms"]["I2NAC_normalized"] = {**config["algorithms"]["I2NAC"], "critic": "normalized", "beta": [1]}
    grid = parse_grid(config)
    assert grid.num_runs == 20
    critics = grid.hyperparameters(np.arange(20))["critic"]
    assert critics.tolist() == [0] * 12 + [1] * 4 + [2] * 4
    run_grid(grid, tmp_path, progress=False)
    raw = load_results(tmp_path)
    # the same step sizes and random numbers, another critic: the same warm-up episode (theta frozen), then
    # other rewards (the critic's TD errors drive w, and w the policy)
    ntd = [i for i, s in enumerate(grid.sets) if s.algorithm == "NTD"]
    implicit = [i for i, s in enumerate(grid.sets) if s.algorithm == "NTD_implicit"]
    rewards = raw["rewards"].reshape(len(grid.sets), grid.runs, grid.episodes)
    np.testing.assert_array_equal(rewards[ntd][..., 0], rewards[implicit][..., 0])
    learned = np.isfinite(rewards[ntd][..., 1])
    assert learned.any() and not (rewards[ntd][..., 1][learned] == rewards[implicit][..., 1][learned]).any()
    # shards 0 and 1 (runs 0-9) are the same TD(lambda) runs with the same keys as TINY's: same results
    plain = [run_shard(parse_grid(base), shard) for shard in (0, 1)]
    for key in ("rewards", "diverged_episode", "diverged_quantity"):
        np.testing.assert_array_equal(raw[key][:10], np.concatenate([p[key] for p in plain]))
    result = write_report(tmp_path)
    rows = {t["group"]: t for t in result["table"]}
    assert rows["NTD+implicit critic"]["sets"] == 2 and rows["NTD"]["sets"] == 2
    assert rows["I2NAC+normalized critic beta=1"]["sets"] == 2
    assert "I2NAC+normalized critic (all beta)" not in rows  # one beta rule: no pooled row repeating it
    assert {Path(p).name for p in result["figures"]} >= {
        "curves_NTD_implicit_critic.png",
        "curves_I2NAC_normalized_critic_beta-1.png",
    }
    assert set(result["breakdown"]) == {"NTD", "I2NAC", "NTD+implicit critic", "I2NAC+normalized critic"}
    assert "| NTD+implicit critic | 2 |" in (tmp_path / "table1.md").read_text()


def test_block_means_and_plateau():
    from sb3_i2nac.sweep.plateaus import best_sets, plateau_block
    from sb3_i2nac.sweep.rows import block_means

    curve = np.repeat([-0.4, -0.1, 0.095, 0.1, 0.11], 20)  # 100 episodes, 5 levels of 20
    means = block_means(curve)
    assert means.shape == (10,)
    np.testing.assert_allclose(means, np.repeat([-0.4, -0.1, 0.095, 0.1, 0.11], 2))
    assert plateau_block(means) == 4  # from the block of 0.095: every later block within 0.02 of 0.11
    assert plateau_block(np.array([0.0, 0.1, 0.2, 0.3])) == 3  # still rising: the last block
    assert plateau_block(np.array([0.5, 0.5, 0.5])) == 0
    row = {"divergent": False, "beta": 0.0, "label": "NTD", "beta_rule": None, "alpha": 1e-2, "alpha_v": 1e-3}
    rising = {**row, "alpha_theta": 1e-4, "final_reward": 0.3, "curve": np.linspace(0, 0.3, 100)}
    flat = {**row, "alpha_theta": 1e-5, "final_reward": 0.11, "curve": curve}
    best = best_sets([rising, flat])["NTD"]
    assert [b["alpha_theta"] for b in best] == [1e-4, 1e-5]
    assert best[0]["plateau_episode"] is None and best[1]["plateau_episode"] == 40
    assert best[1]["block_means"][0] == -0.4


def test_report_writes_every_set_as_a_tensorboard_hparams_run(tmp_path):
    from tensorboard.backend.event_processing.event_multiplexer import EventMultiplexer
    from tensorboard.plugins.hparams import plugin_data_pb2

    grid = parse_grid(TINY)
    store, logdir = tmp_path / "store", tmp_path / "tb"
    run_grid(grid, store, progress=False)
    assert cli_main(["report", str(store), "--tensorboard", str(logdir)]) == 0
    rows = {int(r["set"]): r for r in csv.DictReader(open(store / "sets.csv"))}
    assert sorted(p.name for p in logdir.iterdir()) == [f"set_{i:05d}" for i in range(len(grid.sets))]
    for set_index in (0, 3):  # NTD at alpha = 1 (divergent) and I2NAC at alpha = 1e-2 (not)
        multiplexer = EventMultiplexer().AddRunsFromDirectory(str(logdir / f"set_{set_index:05d}"))
        multiplexer.Reload()
        (accumulator,) = [multiplexer.GetAccumulator(run) for run in multiplexer.Runs()]
        scalars = {tag: [e.value for e in accumulator.Scalars(tag)] for tag in accumulator.Tags()["scalars"]}
        info = [
            plugin_data_pb2.HParamsPluginData.FromString(raw).session_start_info
            for raw in accumulator.PluginTagToContent("hparams").values()
            if plugin_data_pb2.HParamsPluginData.FromString(raw).HasField("session_start_info")
        ][0]
        hparams = {k: v.number_value if v.HasField("number_value") else v.string_value for k, v in info.hparams.items()}
        row = rows[set_index]
        assert hparams["alpha"] == float(row["alpha"]) and hparams["beta"] == float(row["beta"])
        assert hparams["algorithm"] == row["label"] and hparams["critic"] == row["critic"]
        assert scalars["divergent"] == [float(row["divergent"] == "True")]
        assert scalars["diverged_runs"] == [float(row["diverged_runs"])]
        if row["divergent"] == "True":
            assert hparams["first_quantity"] in {"w", "theta", "v"} and np.isnan(scalars["final_reward"][0])
        else:
            assert hparams["first_quantity"] == "none"
            assert scalars["final_reward"][0] == pytest.approx(float(row["final_reward"]))
            assert len(scalars["set/mean_reward"]) == 2  # episodes 1 and 3 of 3: every 10th and the last
