"""benchmarks/continuous_control.py without training: the zoo entries it reads, its table's statistics, its report."""

from __future__ import annotations

import importlib.util
import json
import math
import statistics
import sys
from pathlib import Path

import pytest

from sb3_i2nac import Ramp

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("continuous_control", ROOT / "benchmarks" / "continuous_control.py")
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(ROOT / "benchmarks"))
    spec.loader.exec_module(module)
    return module


def test_zoo_entry_reads_ours_and_falls_back_to_v4(bench):
    ours = bench.zoo_entry("i2nac", "Hopper-v5")
    assert ours["source"] == "i2nac.yml:Hopper-v5"
    assert ours["npg_learning_rate"] == 1e-4 and ours["n_timesteps"] == 2e6
    pytest.importorskip("rl_zoo3")
    ppo = bench.zoo_entry("ppo", "Hopper-v5")  # rl-zoo3 tunes the -v4 task: the same dynamics
    assert ppo["source"] in ("ppo.yml:Hopper-v5", "ppo.yml:Hopper-v4")
    with pytest.raises(KeyError, match="i2nac.yml has no entry for Nope-v5"):
        bench.zoo_entry("i2nac", "Nope-v5")


def test_algo_kwargs_evaluates_the_zoo_strings(bench):
    entry = {"source": "x", "n_timesteps": 1e6, "policy": "MlpPolicy", "normalize": "True", "n_envs": 1,
             "learning_rate": "lin_3e-4", "policy_kwargs": "dict(net_arch=[8], activation_fn=nn.ReLU)",
             "gamma": 0.9}  # fmt: skip
    kwargs = bench.algo_kwargs(entry)
    assert set(kwargs) == {"learning_rate", "policy_kwargs", "gamma"}
    assert kwargs["learning_rate"](0.5) == pytest.approx(1.5e-4) and kwargs["learning_rate"](1.0) == pytest.approx(3e-4)
    import torch

    assert kwargs["policy_kwargs"] == {"net_arch": [8], "activation_fn": torch.nn.ReLU}
    ramp = bench.algo_kwargs({"learning_rate": "ramp_1e-4_2e-3"})["learning_rate"]
    assert isinstance(ramp, Ramp)


def test_mean_interval_against_hand_values(bench):
    one = bench.mean_interval([5.0])
    assert one == {"n": 1, "mean": 5.0, "ci95": None}
    # 1, 2, 3: mean 2, sample s.d. 1, t(0.975, 2) = 4.303: half width 4.303 / sqrt(3) = 2.4843
    three = bench.mean_interval([1.0, 2.0, 3.0])
    assert three["mean"] == 2.0
    assert three["ci95"] == pytest.approx([2 - 4.303 / math.sqrt(3), 2 + 4.303 / math.sqrt(3)])
    # 21 values: 20 degrees of freedom are not in the table, the next smaller (19: 2.093) is used, a wider interval
    values = [float(i) for i in range(21)]
    half = 2.093 * statistics.stdev(values) / math.sqrt(21)
    assert bench.mean_interval(values)["ci95"] == pytest.approx([10 - half, 10 + half])
    assert math.isnan(bench.mean_interval([])["mean"])


def _run(seed, finals, diverged=False, steps=1000):
    evals = [
        {"steps": 500 * (i + 1), "cpu_s": 1.0 + i, "mean": m, "std": 0.0, "returns": [m]} for i, m in enumerate(finals)
    ]
    episodes = [[100, 1.0, 100], [950, 10.0 + seed, 50], [1000, 20.0 + seed, 50]]
    return {"contender": "i2nac", "env": "Hopper-v5", "seed": seed, "steps_done": steps, "diverged": diverged,
            "evaluations": evals, "episodes": episodes, "cpu_s_per_1m_steps": 100.0 * (seed + 1),
            "hyperparameters": {"source": "i2nac.yml:Hopper-v5"}}  # fmt: skip


def test_late_episode_mean_is_the_last_tenth(bench):
    run = _run(0, [1.0])
    # episodes ending after 900 of 1000 steps: returns 10 and 20
    assert bench.late_episode_mean(run, "return") == 15.0
    assert bench.late_episode_mean(run, "length") == 50.0
    assert math.isnan(bench.late_episode_mean({**run, "episodes": [[10, 3.0, 10]]}, "return"))
    with pytest.raises(ValueError):
        bench.late_episode_mean(run, "reward")


def test_report_on_synthetic_runs(bench, tmp_path):
    folder = tmp_path / "Hopper-v5" / "i2nac"
    folder.mkdir(parents=True)
    runs = [_run(0, [100.0, 300.0]), _run(1, [200.0, 500.0]), _run(2, [50.0], diverged=True)]
    for run in runs:
        (folder / f"seed_{run['seed']}.json").write_text(json.dumps(run))
    table = bench.report(tmp_path)
    s = table["Hopper-v5"]["i2nac"]
    assert s["seeds"] == [0, 1, 2] and s["diverged"] == 1 and s["errors"] == 0
    # a diverged run counts with what it reached (its last evaluation): 300, 500, 50
    assert s["final_eval"]["n"] == 3 and s["final_eval"]["mean"] == pytest.approx(850 / 3)
    assert s["best_eval"]["mean"] == pytest.approx(850 / 3)  # each seed's best: 300, 500, 50
    assert s["last_10pct_training"]["mean"] == pytest.approx(statistics.fmean([15.0, 16.0, 17.0]))
    assert s["cpu_s_per_1m_steps"] == 200.0
    md = (tmp_path / "table.md").read_text().splitlines()
    assert s["last_10pct_length"]["mean"] == 50.0 and s["last_10pct_length"]["ci95"] == [50.0, 50.0]
    assert (
        md[2].startswith("| Hopper-v5 | i2nac | 3 | 0.001M | 283 [")
        and "] | 283 [" in md[2]
        and md[2].endswith("| 50 [50, 50] | 1 | 200 |")
    )
    assert json.loads((tmp_path / "table.json").read_text()) == table
    assert (tmp_path / "Hopper-v5.png").stat().st_size > 0


def test_the_sampled_policy_s_evaluation_is_summarised_when_every_run_has_it(bench):
    runs = [_run(0, [100.0, 300.0]), _run(1, [200.0, 500.0])]
    assert "final_eval_stochastic" not in bench.summarise(runs)  # runs from before it was recorded
    runs[0]["evaluations"][-1]["stochastic"] = {"mean": 400.0, "returns": [400.0], "lengths": [10]}
    assert "final_eval_stochastic" not in bench.summarise(runs)  # not every run: no mean over some of them
    runs[1]["evaluations"][-1]["stochastic"] = {"mean": 600.0, "returns": [600.0], "lengths": [10]}
    s = bench.summarise(runs)["final_eval_stochastic"]
    assert s["n"] == 2 and s["mean"] == 500.0
    assert bench.summarise(runs)["final_eval"]["mean"] == 400.0  # the deterministic one is unchanged


def test_cli_refuses_bad_arguments(bench, capsys):
    with pytest.raises(SystemExit) as exit_info:
        bench.main(["--steps", "0", "--envs", "Hopper-v5"])
    assert exit_info.value.code == 2 and "--steps must be a positive number" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        bench.main([])
    assert "give --envs to run, or --report" in capsys.readouterr().err


MUJOCO = ROOT / "docs" / "bench" / "mujoco"
#: the table of the entries before layer normalisation (tanh networks), which the speed section measures
OLD_TABLE = MUJOCO / "2026-12-21_table_without_layer_norm"
#: the table's Hopper-v5 runs before the entry evaluated by the expected action
MEAN_ACTION = MUJOCO / "2026-12-21_hopper_mean_action"


#: every committed folder with a report (a new folder is covered without a new line here)
FOLDERS = sorted(p.parent.name for p in MUJOCO.glob("*/table.md"))


@pytest.mark.parametrize("folder", FOLDERS)
def test_committed_tables_are_their_runs_report_and_on_the_results_page(bench, folder, tmp_path):
    """Each committed MuJoCo folder's table.md is what --report makes of its JSON files now, and every row of
    it stands verbatim in docs/benchmarks.md (a number edited by hand in either fails here)."""
    import shutil

    shutil.copytree(MUJOCO / folder, tmp_path / folder, ignore=shutil.ignore_patterns("*.png", "table.*"))
    bench.report(tmp_path / folder)
    rebuilt = (tmp_path / folder / "table.md").read_text()
    assert rebuilt == (MUJOCO / folder / "table.md").read_text()
    page = (ROOT / "docs" / "benchmarks.md").read_text()
    rows = [line for line in rebuilt.splitlines()[2:] if line.startswith("| ")]
    assert rows and all(row in page for row in rows), [row for row in rows if row not in page]


def test_readme_mujoco_table_is_the_tables(bench):
    """The README's MuJoCo table is headline_rows of the committed table, row for row, and quotes every env the
    table has."""
    table = json.loads((MUJOCO / "table" / "table.json").read_text())
    rows = bench.headline_rows(table)
    readme = (ROOT / "README.md").read_text().splitlines()
    at = readme.index(rows[0])
    assert readme[at : at + len(rows)] == rows
    assert len(rows) == 2 + len(table)


def test_headline_rows_format(bench):
    s = {"seeds": [0, 1], "steps": [1_000_000], "final_eval": {"n": 2, "mean": 10.0, "ci95": [5.0, 15.0]},
         "last_10pct_training": {"n": 2, "mean": 20.0, "ci95": [18.0, 22.0]}}  # fmt: skip
    one = {"seeds": [0], "steps": [200_000], "final_eval": {"n": 1, "mean": 3.0, "ci95": None},
           "last_10pct_training": {"n": 1, "mean": 4.0, "ci95": None}}  # fmt: skip
    rows = bench.headline_rows({"Hopper-v5": {"i2nac": s, "inac": one}, "Ant-v5": {"i2nac": one}})
    assert rows[2:] == [
        "| Hopper-v5 | 1M | 2 | 10 [5, 15] | 20 [18, 22] | 3 (1 seed) | 2173 (2M) |",
        "| Ant-v5 | 200k | 1 | 3 | 4 | — | ≈ 4200 (2M) |",
    ]


def test_the_2m_run_repeats_the_table_seed_then_plateaus():
    """docs/benchmarks.md: the 2M run's first 1M steps are the table's seed 0 evaluation for evaluation (the
    budget changes nothing before it is reached), then it stays in [997, 1069] and ends at 1055 in 1000-step
    episodes."""
    long = json.loads((MUJOCO / "2026-12-21_hopper_2m" / "Hopper-v5" / "i2nac" / "seed_0.json").read_text())
    short = json.loads((OLD_TABLE / "Hopper-v5" / "i2nac" / "seed_0.json").read_text())
    assert [p["mean"] for p in long["evaluations"][:20]] == [p["mean"] for p in short["evaluations"]]
    late = [p["mean"] for p in long["evaluations"] if p["steps"] >= 1_050_000]
    assert (round(min(late)), round(max(late)), round(late[-1])) == (997, 1069, 1055)
    assert long["evaluations"][-1]["lengths"] == [1000] * 10


def test_the_mean_action_s_2m_hopper_runs_repeat_their_1m_runs():
    """The Hopper-v5 runs to 2M steps evaluated by the mean action begin as the 1M runs of the same seeds did,
    evaluation for evaluation (the budget changes nothing before it is reached): seed 0 with the code of commit
    1fe2766, the others with the in-place learner step, whose values are the general path's bit for bit."""
    short_folder = MUJOCO / "2026-12-21_hopper_1m_layer_norm" / "Hopper-v5" / "i2nac"
    paired = 0
    for path in sorted((MEAN_ACTION / "Hopper-v5" / "i2nac").glob("seed_*.json")):
        if not (short_folder / path.name).exists():
            continue
        long, short = (json.loads(p.read_text()) for p in (path, short_folder / path.name))
        assert long["steps_done"] == 2_000_000 and short["steps_done"] == 1_000_000
        assert [p["mean"] for p in long["evaluations"][:20]] == [p["mean"] for p in short["evaluations"]], path.name
        paired += 1
    assert paired == 3


def test_the_expected_action_trains_as_the_mean_action_runs():
    """deterministic_action='expected' changes only what predict(deterministic=True) returns: the table's Hopper-v5
    runs (the entry evaluates by the expected action) train episode for episode as the same seeds evaluated by the
    mean action did, and so do InvertedDoublePendulum-v5's table seeds and Hopper-v5's tuning seed (the entry and
    ent_coef=0.003) rerun with it: only the deterministic evaluations differ."""
    pairs = [(MUJOCO / "table" / "Hopper-v5" / "i2nac", MEAN_ACTION / "Hopper-v5" / "i2nac"),
             (MUJOCO / "2026-12-24_idp_expected_action" / "InvertedDoublePendulum-v5" / "expected_action",
              MUJOCO / "table" / "InvertedDoublePendulum-v5" / "i2nac"),
             (MUJOCO / "2026-12-25_hopper_entropy_expected_action" / "Hopper-v5" / "entry_expected_action",
              MUJOCO / "2026-12-21_hopper_time_feature" / "Hopper-v5" / "entry"),
             (MUJOCO / "2026-12-25_hopper_entropy_expected_action" / "Hopper-v5" / "ent0.003_expected_action",
              MUJOCO / "2026-12-24_hopper_entropy" / "Hopper-v5" / "ent0.003")]  # fmt: skip
    paired = 0
    for expected_folder, mean_folder in pairs:
        for path in sorted(expected_folder.glob("seed_*.json")):
            if not (mean_folder / path.name).exists():
                continue
            expected, mean = (json.loads(p.read_text()) for p in (path, mean_folder / path.name))
            assert expected["steps_done"] == mean["steps_done"] == mean["budget"]
            assert expected["episodes"] == mean["episodes"], path
            assert "deterministic_action='expected'" in expected["hyperparameters"]["policy_kwargs"]
            assert "deterministic_action" not in mean["hyperparameters"]["policy_kwargs"]
            paired += 1
    assert paired == 14  # Hopper-v5 seeds 0-6, InvertedDoublePendulum-v5 seeds 0-4, Hopper-v5's tuning seed twice


def test_the_results_pages_speed_numbers_are_the_files():
    """docs/benchmarks.md's time section: the learner's microseconds and the end-to-end rate from the committed
    speed_deep JSON, and I2NAC's CPU seconds per 1M env steps against the public Stream AC(lambda) code's."""
    page = (ROOT / "docs" / "benchmarks.md").read_text()
    speed = json.loads((ROOT / "docs" / "bench" / "speed_deep_2026-12-21.json").read_text())
    w128 = speed["widths"]["128"]
    assert f"{w128['learner_us_per_step']:.0f} µs per step at 2×128" in page
    assert f"{w128['i2nac_steps_per_s']:,.0f} env steps per second, {100 * w128['i2nac_over_env_loop']:.0f} %" in page
    assert f"the {speed['env_loop_steps_per_s']:,.0f} of a do-nothing policy" in page
    ours = json.loads((OLD_TABLE / "table.json").read_text())["Hopper-v5"]["i2nac"]["cpu_s_per_1m_steps"]
    theirs = json.loads((MUJOCO / "2026-12-21_streamac" / "table.json").read_text())["Hopper-v5"]["stream_ac"]
    ratio = theirs["cpu_s_per_1m_steps"] / ours
    assert f"I2NAC {ours:.0f} ({1e6 / ours:,.0f} env steps per CPU second)" in page
    assert f"I2NAC runs {ratio:.1f}× as many env steps per CPU" in page
