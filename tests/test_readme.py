"""The README and the docs stay true: the hyperparameter table equals DEFAULTS, the code examples run, and every
number they quote is recomputed from the committed files it comes from."""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from sb3_i2nac import DEFAULTS

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))
#: the results index (docs/results/README.md): the README's results claims in full, and the longer story
RESULTS_README = ROOT / "docs" / "results" / "README.md"
#: the race's README (docs/bench/race/README.md): every run of the race, its conditions and tables
RACE = ROOT / "docs" / "bench" / "race"
RACE_README = RACE / "README.md"
#: the race's head-to-head folder (the README's race table): 2026-12-19, the idle machine, one process at a time
HEAD_TO_HEAD = "2026-12-19_head_to_head"


def _flat(path: Path) -> str:
    """A file's text with every run of whitespace (line breaks included) one space, as prose is matched."""
    return " ".join(path.read_text().split())


def _python_blocks(*paths: Path) -> list[str]:
    paths = paths or (README,)
    return [b for p in paths for b in re.findall(r"```python\n(.*?)```", p.read_text(), flags=re.S)]


def test_every_python_block_is_tested():
    """Each python example of the README and docs/ is run by one of the tests below."""
    markers = (
        "I2NAC.load",
        "sb3_i2nac import updates",
        "model.observe(",
        "PendulumSwingUpVecEnv(",
        "RECOMMENDED as R",
    )
    for block in _python_blocks(README, *DOCS):
        assert sum(marker in block for marker in markers) == 1, block[:200]


def test_readme_is_a_front_door():
    """The README stays short: at most 150 lines (the paper's results, the race and the MuJoCo table; the rest is
    in docs/)."""
    assert len(README.read_text().splitlines()) <= 150


def test_links_point_to_files():
    for path in (README, *DOCS, RESULTS_README, RACE_README):
        for target in re.findall(r"\]\(((?!https?:)[^)#]+)\)", path.read_text()):
            assert (path.parent / target).exists(), f"{path.name}: {target}"


def test_hyperparameter_table_matches_defaults():
    rows = re.findall(r"^\| `(\w+)` \| [^|]* \| ([^|]+) \|", README.read_text(), flags=re.M)
    table = {name: value.strip() for name, value in rows if name in DEFAULTS}
    assert set(table) == set(DEFAULTS)
    for name, value in table.items():
        if isinstance(DEFAULTS[name], str | bool):
            assert value == f"`{DEFAULTS[name]}`", name
        else:
            assert float(value) == float(DEFAULTS[name]), name


def _readme_example() -> str:
    return next(block for block in _python_blocks() if "I2NAC.load" in block)


def test_example_runs(tmp_path, monkeypatch, capsys):
    """The README's example, its budget cut: the recommended setting, no log tables (no verbose), a printed score."""
    from sb3_i2nac import Ramp
    from sb3_i2nac.demo import RECOMMENDED as R

    monkeypatch.chdir(tmp_path)
    example = _readme_example()
    assert "model.learn(3_000_000" in example and "verbose" not in example
    cut = example.replace("3_000_000", "2_000").replace("n_eval_episodes=10", "n_eval_episodes=1")
    namespace: dict = {}
    exec(compile(cut, "README example", "exec"), namespace)
    assert (tmp_path / "i2nac_pendulum.zip").exists()
    assert list((tmp_path / "runs").glob("I2NAC_*"))
    model = namespace["model"]  # the loaded one: the recommended setting, saved and loaded
    assert (model.critic, model.npg_learning_rate, model.beta) == (R["critic"], R["alpha"], R["beta"])
    assert model.critic_learning_rate == R["alpha_v"] and model.num_timesteps == 2_000
    assert model.learning_rate == Ramp(R["alpha_theta"], R["alpha_theta"] * R["alpha_theta_growth"])
    printed = float(capsys.readouterr().out.strip().splitlines()[-1])
    assert printed == namespace["mean_return"] / 1000 and -1.0 <= printed <= 1.0


def test_example_is_the_races_seed_0():
    """The README's example learns what the race's ``i2nac_recommended_vec`` seed 0 learned (the same parameters,
    bit for bit, over a cut budget), and the numbers the README quotes of that contender are its seed files'."""
    import json

    sys.path.insert(0, str(ROOT / "benchmarks"))
    import race

    example = _readme_example()
    setup = example[: example.index("model.learn(")].replace(', tensorboard_log="runs"', "")
    namespace: dict = {}
    exec(compile(setup, "README example", "exec"), namespace)
    ours, theirs = namespace["model"], race._i2nac(0, race.recommended(), compiled=True)
    ours.learn(3_000), theirs.learn(3_000)  # in the warm-up: the same theta0, then the same w and v from the same
    assert ours.warmup_episodes == theirs.warmup_episodes  # episode starts and action noise
    for name in ("theta", "value_weights"):
        np.testing.assert_array_equal(getattr(ours.policy, name).numpy(), getattr(theirs.policy, name).numpy())
    np.testing.assert_array_equal(ours.npg_estimate, theirs.npg_estimate)

    folder = RACE / HEAD_TO_HEAD / "i2nac_recommended_vec"
    seeds = [json.loads((folder / f"seed_{k}.json").read_text()) for k in range(10)]
    from sb3_i2nac.demo import RECOMMENDED as R

    ramp = [R["alpha_theta"], R["alpha_theta"] * R["alpha_theta_growth"]]
    setting = {"npg_learning_rate": R["alpha"], "critic_learning_rate": R["alpha_v"], "learning_rate": {"ramp": ramp}}
    assert seeds[0]["hyperparameters"] == {**setting, "beta": R["beta"], "critic": R["critic"]}
    at = seeds[0]["at"]
    reached = sum(s["reached"] and s["at"]["steps"] <= 3_000_000 for s in seeds)
    text = _flat(README)
    assert f"which reached 0.8 at {at['steps'] / 1e6:.1f} M steps ({at['score']:.2f}); {reached} of 10 seeds" in text
    assert (at["steps"], round(at["score"], 2), reached) == (1_300_000, 0.94, 9)
    # the time: 3 M steps at the guide's speed of I2NAC on the id (docs/bench/speed_paper_2026-12-16.json)
    speed = json.loads((ROOT / "docs" / "bench" / "speed_paper_2026-12-16.json").read_text())
    steps_per_s = speed["algorithms"]["i2nac"]["steps_per_s_median"]
    assert f"about {3e6 / steps_per_s / 60:.1f} min of one core (the guide's {round(steps_per_s, -2):,.0f} env" in text
    # the defaults' level: the guide's learning table (docs/bench/learning_defaults_2026-12-16.json)
    learning = json.loads((ROOT / "docs" / "bench" / "learning_defaults_2026-12-16.json").read_text())
    runs = learning["algorithms"]["i2nac"]["runs"]
    train, evaluation = np.mean([[r["train_reward_per_step"], r["eval_reward_per_step"]] for r in runs], axis=0)
    assert learning["steps"] == 300_000 and (f"{train:.3f}", f"{evaluation:.3f}") == ("-0.076", "-0.067")
    assert f"spin the pendulum: −{-evaluation:.2f} per step after 300k steps" in text


def test_vec_env_example_runs():
    block = next(block for block in _python_blocks(*DOCS) if "PendulumSwingUpVecEnv(" in block)
    assert "learn(1_000_000)" in block
    namespace: dict = {}
    exec(compile(block.replace("1_000_000", "3_000"), "docs/guide.md PendulumSwingUpVecEnv", "exec"), namespace)
    assert namespace["model"].num_timesteps == 3_000 and namespace["model"].episodes_completed == 3


def test_ramp_example_runs():
    """The guide's growing-policy-step example, its budget cut: the ramp is the recommended one, read per rollout."""
    from sb3_i2nac import Ramp

    block = next(block for block in _python_blocks(*DOCS) if "RECOMMENDED as R" in block)
    assert "model.learn(3_000_000)" in block
    namespace: dict = {}
    exec(compile(block.replace("3_000_000", "2_000"), "docs/guide.md Ramp", "exec"), namespace)
    model = namespace["model"]
    assert model.learning_rate == Ramp(2e-5, 8e-5) and model.num_timesteps == 2_000
    assert model.lr_schedule(model._current_progress_remaining) == 8e-5  # at the end of learn(): the ramp's end


def test_update_rules_example_runs():
    block = next(block for block in _python_blocks(*DOCS) if "sb3_i2nac import updates" in block)
    namespace: dict = {}
    exec(compile(block, "docs/math.md update rules", "exec"), namespace)
    assert namespace["w"].shape == (4,) and namespace["norms"].implicit >= 1.0
    assert namespace["v_implicit"].shape == namespace["v_normalized"].shape == (8,)


def test_own_loop_example_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    block = next(block for block in _python_blocks(*DOCS) if "model.observe(" in block)
    namespace: dict = {}
    exec(compile(block, "docs/guide.md own loop", "exec"), namespace)
    assert namespace["model"].num_timesteps == 5_000 and namespace["model"].episodes_completed == 5
    assert (tmp_path / "own_loop.zip").exists()


def triple_of(row: dict) -> tuple[float, float, float]:
    """A sets.csv row's (alpha, alpha_v, alpha_theta), as floats."""
    return float(row["alpha"]), float(row["alpha_v"]), float(row["alpha_theta"])


def _sets(folder: str) -> list[dict]:
    import csv

    with open(ROOT / "docs" / "results" / folder / "sets.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _by_triple(folder: str) -> dict[tuple[float, float, float], dict]:
    """A committed results folder's sets.csv rows (typed: ``read_sets_csv``) by (alpha, alpha_v, alpha_theta)."""
    from sb3_i2nac.sweep.rows import read_sets_csv, triple

    return {triple(r): r for r in read_sets_csv(ROOT / "docs" / "results" / folder / "sets.csv")}


#: the episode count of the README's results table (its folders: ntd_r10_e<N>, i2nac_beta_alpha_r10_e<N>)
RESULTS_EPISODES = 8000


def results_table_lines(episodes: int = RESULTS_EPISODES) -> list[str]:
    """The README's results table rows, recounted from the two committed sets.csv files of that length.
    To print them: ``cd tests && python -c "import test_readme as t; print(*t.results_table_lines(), sep=chr(10))"``."""
    import numpy as np

    from sb3_i2nac.sweep.stats import bootstrap_mean_interval, sign_test_p, wilson_interval

    ntd, i2nac = _sets(f"ntd_r10_e{episodes}"), _sets(f"i2nac_beta_alpha_r10_e{episodes}")
    assert len(ntd) == len(i2nac) == 343 and {r["beta_rule"] for r in i2nac} == {"alpha"}
    # the replication with the grid's seed 1 where the best sets lie (alpha_theta 1e-5, 5e-6), by algorithm and triple
    seed1 = {(r["algorithm"], triple_of(r)): r for r in _sets(f"seed1_theta_slow_r10_e{episodes}")}
    cells: dict[str, list[str]] = {}
    for rows in (ntd, i2nac):
        div = [r for r in rows if r["divergent"] == "True"]
        low, high = wilson_interval(len(div), len(rows))
        cells.setdefault("rate", []).append(f"{100 * len(div) / len(rows):.1f} % [{100 * low:.1f}, {100 * high:.1f}]")
        early = sum(int(r["first_diverged_episode"]) < 100 for r in div)
        cells.setdefault("when", []).append(f"{early} / {len(div) - early}")
        counts = dict.fromkeys(("w", "theta", "v"), 0)
        for r in rows:
            for item in r["diverged_quantities"].split():
                name, n = item.split(":")
                counts[name] += int(n)
        cells.setdefault("quantity", []).append(" / ".join(str(counts[q]) for q in ("w", "theta", "v")))
        surviving = [r for r in rows if r["divergent"] == "False"]
        cells.setdefault("surviving", []).append(str(len(surviving)))
        best = max(surviving, key=lambda r: float(r["final_reward"]))  # a maximum over many sets: seed 1 beside it
        again = seed1[best["algorithm"], triple_of(best)]
        assert again["divergent"] == "False" and again["beta_rule"] == best["beta_rule"]
        cells.setdefault("best", []).append(
            " · ".join(f"{float(r['final_reward']):.3f} ({float(r['final_reward_std']):.3f})" for r in (best, again))
        )
    triple = triple_of
    a, b = {triple(r): r for r in ntd}, {triple(r): r for r in i2nac}
    assert set(a) == set(b)
    only_a = sum(a[t]["divergent"] == "True" and b[t]["divergent"] == "False" for t in a)
    only_b = sum(b[t]["divergent"] == "True" and a[t]["divergent"] == "False" for t in a)
    both = [t for t in sorted(a) if a[t]["divergent"] == b[t]["divergent"] == "False"]  # the bootstrap's order
    diff = np.array([float(b[t]["final_reward"]) - float(a[t]["final_reward"]) for t in both])
    wins, losses = int((diff > 0).sum()), int((diff < 0).sum())
    low, high = bootstrap_mean_interval(diff)
    return [
        f"| {len(ntd)} sets × 10 runs × {episodes} episodes | NTD | I2NAC, β = α |",
        f"| divergent sets (any run diverged) [95 % Wilson] | {cells['rate'][0]} | {cells['rate'][1]} |",
        f"| ... of which diverged first during warm-up (θ frozen) / after | {cells['when'][0]} | {cells['when'][1]} |",
        f"| runs by the quantity that diverged first: w / θ / v | {cells['quantity'][0]} | {cells['quantity'][1]} |",
        f"| triples divergent for this algorithm only | {only_a} | {only_b} |",
        f"| triples where both survive: this one ends higher | {losses} | {wins} (sign test p = "
        f"{sign_test_p(wins, losses):.2g}) |",
        f"| mean final reward, I2NAC − NTD, where both survive [95 % bootstrap] | | {diff.mean():+.3f} "
        f"[{low:+.3f}, {high:+.3f}] |",
        f"| best set, the maximum over the {' / '.join(cells['surviving'])} surviving sets: final reward, mean (s.d.) "
        "of its 10 runs · the same triple with the grid's [seed 1](docs/results/seed1_theta_slow_r10_e8000/) | "
        f"{cells['best'][0]} | {cells['best'][1]} |",
    ]


def test_results_table_recomputed_from_sets_csv():
    """Every number of the README's results table, recounted from the two committed sets.csv files."""
    text = README.read_text()
    for line in results_table_lines():
        assert line in text, line
    assert "where both survive [" in text


def test_readme_results_claims_recomputed():
    """The README's two results claims: the divergence rates from the two 8000-episode sets.csv (the table's),
    and where both survive the paired counts and mean difference at 8000 and 2000 episodes from paired.json."""
    import json

    from sb3_i2nac.sweep.stats import wilson_interval

    text = _flat(README)
    rates = []
    for folder in ("i2nac_beta_alpha_r10_e8000", "ntd_r10_e8000"):
        rows = _sets(folder)
        n = sum(r["divergent"] == "True" for r in rows)
        low, high = wilson_interval(n, len(rows))
        rates.append(f"{100 * n / len(rows):.1f} % [{100 * low:.1f}, {100 * high:.1f}]")
    assert f"and at fewer: {rates[0]} of sets against {rates[1]} (table)" in text
    quoted = []
    for episodes in (8000, 2000):
        path = ROOT / "docs" / "results" / f"ntd_vs_i2nac_beta_alpha_r10_e{episodes}" / "paired.json"
        (p,) = json.loads(path.read_text())["paired"]
        assert p["only_b_divergent"] == 0  # "at no triple where NTD survives"
        low, high = p["mean_b_minus_a_95ci"]
        quoted.append((p, f"{_signed(p['mean_b_minus_a'])} [{_signed(low)}, {_signed(high)}]"))
    (p8, mean8), (p2, mean2) = quoted
    assert (
        f"in {p8['b_higher']} of {p8['both_survive']} triples (p = {p8['sign_test_p']:.2g}), {mean8} at 8000 episodes "
        f"(table); at 2000, in {p2['b_higher']} of {p2['both_survive']}, by {mean2}".replace("e-0", "e-")
        in text
    )


def race_module():
    """benchmarks/race.py as a module (its contenders' settings)."""
    import importlib.util
    import sys

    if "race" not in sys.modules:  # registered before it runs: its dataclasses look their module up there
        spec = importlib.util.spec_from_file_location("race", ROOT / "benchmarks" / "race.py")
        sys.modules["race"] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules["race"])
    return sys.modules["race"]


#: the race README's full-record table (race.json, every contender): contender -> its label, in the table's order
RACE_ROWS = {
    "ppo_default": "PPO, SB3 defaults (2026-12-17; seed 9 2026-12-19)",
    "ppo_zoo": "PPO, rl-zoo3's tuned `Pendulum-v1` hyperparameters (2026-12-18–19)",
    "sac_zoo": "SAC, rl-zoo3's tuned `Pendulum-v1` hyperparameters, 100k-step budget, evaluated every 10k (2026-12-18)",
    "sac_zoo_1k": "the same SAC evaluated every 1k steps (2026-12-18)",
    "i2nac_recommended_vec": "I2NAC, recommended setting (α_θ ramping 2e-5 → 8e-5), SB3 driver on "
    "`envs.PendulumSwingUpVecEnv` (2026-12-18)",
    "i2nac_recommended_engine": "the same setting, population engine (one learner; 2026-12-18)",
    "i2nac_constant": "I2NAC, constant-α_θ setting, SB3 driver (`I2NAC.learn` on the gym env; 2026-12-17)",
    "i2nac_constant_vec": "the same, SB3 driver on `envs.PendulumSwingUpVecEnv` (2026-12-17, beside a sweep)",
    "i2nac_constant_engine": "the same setting, population engine (one learner; 2026-12-17)",
    "i2nac_default": "I2NAC, the library's defaults, SB3 driver on the gym env (2026-12-18)",
    "i2nac_grid_best": "I2NAC, best set of the paper grid's 2000-episode β = α slice (TD(λ) critic), SB3 "
    "driver on the gym env (2026-12-18)",
}


#: the README's race table: the head-to-head of 2026-12-19 (the idle machine, one process at a time)
HEAD_TO_HEAD_ROWS = {
    "ppo_default": "PPO, SB3 defaults",
    "ppo_zoo": "PPO, rl-zoo3's tuned `Pendulum-v1` hyperparameters",
    "sac_zoo_1k": "SAC, rl-zoo3's tuned `Pendulum-v1` hyperparameters (100k-step budget, evaluated every 1k)",
    "i2nac_recommended_vec": "I2NAC, recommended setting, SB3 driver on `envs.PendulumSwingUpVecEnv`",
    "i2nac_recommended_engine": "I2NAC, recommended setting, population engine (one learner)",
}


def race_table_lines(folder: str = "", rows: dict[str, str] = RACE_ROWS, race: dict | None = None) -> list[str]:
    """The rows of a race table, from a committed race.json: docs/bench/race/<folder>/race.json (or from
    ``race``: contender -> its summary, e.g. ``race.summarise`` over some of its seed files)."""
    import json

    if race is None:
        race = json.loads((RACE / folder / "race.json").read_text())["contenders"]

    def seconds(value: float | None) -> str:
        return "not reached" if value is None else f"{value:.0f}" if value >= 10 else f"{value:.1f}"

    lines = []
    for name, label in rows.items():
        c = race[name]
        low, high = c["fraction_95ci"]
        steps = c["median_of_reached"]["steps"]
        lines.append(
            f"| {label} | {c['reached']} / {len(c['seeds'])} [{low:.2f}, {high:.2f}] | {steps:,.0f} | "
            f"{seconds(c['median_of_reached']['cpu_s'])} | {seconds(c['median_of_all']['cpu_s'])} | {c['diverged']} |"
        )
    return lines


def test_race_table_recomputed_from_race_json():
    """The race README's full record, from the committed race.json: 10 seeds each, the recommended setting's
    values; the reach counts over 40 runs that it and the README quote; the calibration of 2026-12-18."""
    import json

    race = json.loads((RACE / "race.json").read_text())["contenders"]
    text = RACE_README.read_text()
    for line in race_table_lines():
        assert line in text, line
    assert set(race) == set(RACE_ROWS)  # every contender of race.json is in the table, with 10 seeds
    for name in race:
        assert race[name]["seeds"] == list(range(10)), name
    # the budgets and evaluation intervals the table's header and labels state
    assert {race[n]["budget"] for n in race if not n.startswith("sac")} == {3_000_000}
    assert [(race[n]["budget"], race[n]["eval_every"]) for n in ("sac_zoo", "sac_zoo_1k")] == [
        (100_000, 10_000),
        (100_000, 1_000),
    ]
    assert race["i2nac_grid_best"]["hyperparameters"] == race_module().grid_best()
    assert race["ppo_zoo"]["hyperparameters"] == race_module().zoo_hyperparams("ppo")
    # the recommended setting's rows are the library's RECOMMENDED, its policy step a ramp over the budget
    from sb3_i2nac.demo import RECOMMENDED

    ramped = race["i2nac_recommended_vec"]["hyperparameters"]
    assert ramped["learning_rate"] == {"ramp": [RECOMMENDED["alpha_theta"], 4 * RECOMMENDED["alpha_theta"]]}
    assert RECOMMENDED["alpha_theta_growth"] == 4 and ramped["npg_learning_rate"] == RECOMMENDED["alpha"]
    assert race["i2nac_recommended_engine"]["hyperparameters"] == ramped
    # the VecEnv gives the gym env's trajectories: the same learning, seed by seed, evaluation for evaluation
    for seed in range(10):
        runs = [json.loads((RACE / name / f"seed_{seed}.json").read_text()) for name in
                ("i2nac_constant", "i2nac_constant_vec")]  # fmt: skip
        scores = [[(p["steps"], p["score"]) for p in r["evaluations"]] for r in runs]
        assert scores[0] == scores[1], seed
    flat, readme = _flat(RACE_README), _flat(README)
    more = json.loads((RACE / "engine_seeds_10_29" / "race.json").read_text())["contenders"]
    engine_more = more["i2nac_constant_engine"]
    assert engine_more["seeds"] == list(range(10, 30)) and engine_more["reached"] == 15
    reached = sum(race[n]["reached"] for n in ("i2nac_constant", "i2nac_constant_engine")) + 15
    assert reached == 30 and "the constant step before it reached in 75 % (30 of 40 seeds over both drivers)" in flat
    ramp_more = more["i2nac_recommended_engine"]
    assert ramp_more["seeds"] == list(range(10, 30)) and ramp_more["reached"] == 19
    reached = sum(race[n]["reached"] for n in ("i2nac_recommended_vec", "i2nac_recommended_engine")) + 19
    from sb3_i2nac.sweep.stats import wilson_interval

    low, high = (round(100 * x) for x in wilson_interval(reached, 40))
    assert reached == 36
    assert (
        f"Over 40 runs of both drivers the recommended setting reaches 0.8 in {reached}, 90 % [{low}, {high}]" in flat
    )
    assert f"Over 40 runs of both drivers it reaches in {reached}, 90 % [{low}, {high}]" in readme
    assert f"engine seeds, [engine_seeds_10_29](engine_seeds_10_29/README.md), reach in {ramp_more['reached']})" in flat
    calibration = {name: json.loads((RACE / "2026-12-18_calibration_beside_sweep" / name / "seed_0.json").read_text())
                   for name in ("ppo_default", "i2nac_recommended_vec")}  # fmt: skip
    ppo_s, ramp_s = (calibration[n]["at"]["cpu_s"] for n in ("ppo_default", "i2nac_recommended_vec"))
    assert f"{ppo_s:.1f} s for PPO and {ramp_s:.1f} s for the recommended setting" in flat
    hyper = race["i2nac_constant"]["hyperparameters"]
    assert hyper == race_module().constant_step() and race["i2nac_constant_engine"]["hyperparameters"] == hyper


#: the race README's tables (docs/bench/race/README.md), run by run (date and condition): contender -> (its row
#: label, the folder under docs/bench/race holding its seed files, the seeds the table was made of)
RACE_README_TABLES = {
    "2026-12-17, idle, one process at a time": {
        "ppo_default": ("PPO, SB3 defaults", "", range(9)),  # seed 9 ran on 2026-12-19 (the full record)
        "i2nac_constant": ("I2NAC, constant-step setting, SB3 driver", "", range(10)),
        "i2nac_constant_engine": ("the same setting, population engine (one learner)", "", range(10)),
    },
    "2026-12-17, beside a sweep": {
        "i2nac_constant_vec": ("I2NAC, constant-step setting, SB3 driver on `PendulumSwingUpVecEnv`", "", range(10)),
    },
    "2026-12-18, beside a sweep": {
        "i2nac_recommended_vec": (
            "I2NAC, recommended setting (ramped α_θ), SB3 driver on `PendulumSwingUpVecEnv`",
            "",
            range(10),
        ),
        "i2nac_recommended_engine": ("the same setting, population engine (one learner)", "", range(10)),
    },
    "2026-12-18 and 2026-12-19, two race processes at a time": {
        "ppo_zoo": (
            "PPO, rl-zoo3's tuned `Pendulum-v1` values (seeds 0, 7–9 2026-12-18; 1–6 2026-12-19)",
            "",
            range(10),
        ),
        "sac_zoo": ("SAC, rl-zoo3's tuned `Pendulum-v1` values (100k steps, evaluated every 10k)", "", range(10)),
        "sac_zoo_1k": ("the same SAC evaluated every 1k steps", "", range(10)),
        "i2nac_default": ("I2NAC, the library's defaults (seeds 0–3 on the idle machine before)", "", range(10)),
        "i2nac_grid_best": ("I2NAC, best set of the 2000-episode β = α grid slice (TD(λ) critic)", "", range(10)),
    },
    "2026-12-19, idle, one process at a time (the head-to-head)": {
        "ppo_default": ("PPO, SB3 defaults", HEAD_TO_HEAD, range(10)),
        "ppo_zoo": ("PPO, rl-zoo3's tuned `Pendulum-v1` values", HEAD_TO_HEAD, range(10)),
        "sac_zoo_1k": (
            "SAC, rl-zoo3's tuned `Pendulum-v1` values (100k steps, evaluated every 1k)",
            HEAD_TO_HEAD,
            range(10),
        ),
        "i2nac_recommended_vec": (
            "I2NAC, recommended setting, SB3 driver on `PendulumSwingUpVecEnv`",
            HEAD_TO_HEAD,
            range(10),
        ),
        "i2nac_recommended_engine": ("the same setting, population engine (one learner)", HEAD_TO_HEAD, range(10)),
    },
}


def test_race_readme_tables_recomputed_from_the_seed_files():
    """Every row of the race README's tables of one run, recomputed by the race's own summary from the committed
    seed files it was made of (the 2026-12-17 PPO row from seeds 0-8: seed 9 is a 2026-12-19 run), and the full
    record's rows from race.json (test_race_table_recomputed_from_race_json); no other row in them."""
    import json

    race = race_module()
    rows = [line for line in RACE_README.read_text().splitlines() if line.startswith("| ")]
    rows = [line for line in rows if not line.startswith("| contender") and line not in race_bracket_lines()]
    expected = race_table_lines()  # the full record, from race.json
    for table in RACE_README_TABLES.values():
        for name, (label, where, seeds) in table.items():
            runs = [json.loads((RACE / where / name / f"seed_{seed}.json").read_text()) for seed in seeds]
            expected += race_table_lines(rows={name: label}, race={name: race.summarise(runs)})
    for line in expected:
        assert line in rows, line
    assert len(rows) == len(expected)  # every table row of the race README is one of them


def race_brackets(folder: str = HEAD_TO_HEAD) -> dict[str, dict]:
    """Per contender of a race folder: the median over all its seed files of the last evaluation below 0.8 before
    the reaching one (0 if it reached at the first) and of the reaching one, in CPU s and env steps (an unreached
    seed is +inf at both ends), and its evaluation interval."""
    import json
    import math
    import statistics

    out = {}
    for name in HEAD_TO_HEAD_ROWS:
        ends = {key: ([], []) for key in ("cpu_s", "steps")}
        for path in sorted((RACE / folder / name).glob("seed_*.json")):
            run = json.loads(path.read_text())
            if not run["reached"]:
                for low, high in ends.values():
                    low.append(math.inf)
                    high.append(math.inf)
                continue
            evaluations = run["evaluations"]
            k = [e["steps"] for e in evaluations].index(run["at"]["steps"])
            assert evaluations[k]["score"] >= 0.8 > max([e["score"] for e in evaluations[:k]], default=-math.inf)
            assert evaluations[k]["cpu_s"] == run["at"]["cpu_s"]
            before = evaluations[k - 1] if k else {"cpu_s": 0.0, "steps": 0}
            for key, (low, high) in ends.items():
                low.append(before[key])
                high.append(evaluations[k][key])
        assert len(ends["steps"][0]) == 10, name
        out[name] = {key: (statistics.median(low), statistics.median(high)) for key, (low, high) in ends.items()}
        out[name]["eval_every"] = run["eval_every"]
    return out


#: the race README's bracket table: contender -> its label there
BRACKET_ROWS = {
    **HEAD_TO_HEAD_ROWS,
    "ppo_zoo": "PPO, rl-zoo3's tuned `Pendulum-v1` values",
    "sac_zoo_1k": "SAC, rl-zoo3's tuned `Pendulum-v1` values (100k steps, evaluated every 1k)",
    "i2nac_recommended_vec": "I2NAC, recommended setting, SB3 driver on `PendulumSwingUpVecEnv`",
    "i2nac_recommended_engine": "I2NAC, recommended setting, population engine (one learner)",
}


def race_bracket_lines() -> list[str]:
    """The rows of the race README's table of time-to-0.8 brackets (the head-to-head's seed files)."""
    lines = []
    for name, b in race_brackets().items():
        (c0, c1), (s0, s1) = b["cpu_s"], b["steps"]
        digits = 2 if c1 < 10 else 1
        cpu = f"{c0:.{digits}f} – {c1:.{digits}f}"
        lines.append(f"| {BRACKET_ROWS[name]} | {b['eval_every']:,} | {cpu} | {s0:,.0f} – {s1:,.0f} |")
    return lines


def test_race_time_to_reach_bracketed_by_the_evaluations():
    """The race README's brackets of the head-to-head's times to 0.8 (the evaluation before the reaching one and
    the reaching one) and the ratios they allow, from the seed files; the upper ends are the medians the tables
    quote."""
    import json

    text, flat = RACE_README.read_text(), _flat(RACE_README)
    for line in race_bracket_lines():
        assert line in text, line
    b = race_brackets()
    race = json.loads((RACE / HEAD_TO_HEAD / "race.json").read_text())["contenders"]
    for name in b:  # the upper ends are race.json's medians over all seeds
        assert b[name]["cpu_s"][1] == race[name]["median_of_all"]["cpu_s"], name
    ramp = b["i2nac_recommended_vec"]["cpu_s"]
    zoo, ppo = b["ppo_zoo"]["cpu_s"], b["ppo_default"]["cpu_s"]
    sentence = (
        f"between {ramp[0] / zoo[1]:.2f}× and {ramp[1] / zoo[0]:.2f}× tuned PPO's and between {ramp[0] / ppo[1]:.2f}× "
        f"and {ramp[1] / ppo[0]:.2f}× PPO defaults'"
    )
    assert sentence in flat, sentence
    assert (
        f"(the ratios above, {ramp[1] / zoo[1]:.2f}× and {ramp[1] / ppo[1]:.2f}×, take the brackets' upper ends)"
        in flat
    )


def test_head_to_head_from_its_race_json():
    """The README's head-to-head table (2026-12-19, idle machine, one process at a time) from its race.json, and
    what the race's README says of repeating a seed: on the same day exactly; across days I2NAC exactly, PPO not."""
    import json

    race = json.loads((RACE / HEAD_TO_HEAD / "race.json").read_text())["contenders"]
    text = README.read_text()
    for line in race_table_lines(HEAD_TO_HEAD, HEAD_TO_HEAD_ROWS):
        assert line in text, line
    assert set(race) == set(HEAD_TO_HEAD_ROWS)
    for name in race:
        assert race[name]["seeds"] == list(range(10)), name

    def scores(path: Path) -> list[tuple[int, float]]:
        return [(p["steps"], p["score"]) for p in json.loads(path.read_text())["evaluations"]]

    def run(name: str, seed: int, head_to_head: bool) -> Path:
        return RACE / (HEAD_TO_HEAD if head_to_head else "") / name / f"seed_{seed}.json"

    # race.json's runs from 2026-12-19 (ppo_zoo seeds 1-6, ppo_default seed 9; two processes at a time): the
    # same runs; its PPO and SAC runs from 2026-12-17 and 2026-12-18: every one another run of its seed
    same = {("ppo_zoo", s) for s in range(1, 7)} | {("ppo_default", 9)}
    for name in ("ppo_default", "ppo_zoo", "sac_zoo_1k"):
        for seed in range(10):
            equal = scores(run(name, seed, True)) == scores(run(name, seed, False))
            assert equal == ((name, seed) in same), (name, seed)
    # I2NAC's runs repeat across days (race.json's rows of 2026-12-18), score for score
    for name in ("i2nac_recommended_vec", "i2nac_recommended_engine"):
        for seed in range(10):
            assert scores(run(name, seed, True)) == scores(run(name, seed, False)), (name, seed)
    # the claim: the medians over all seeds, and their ratios as the brackets the evaluations allow (the last
    # evaluation below 0.8 to the first at or above, race_brackets), not the ratio of the upper ends alone
    median = {name: race[name]["median_of_all"]["cpu_s"] for name in race}
    ramp, zoo, ppo = (median[n] for n in ("i2nac_recommended_vec", "ppo_zoo", "ppo_default"))
    flat = " ".join(text.split())
    steps = race["i2nac_recommended_vec"]["median_of_reached"]["steps"] / race["ppo_zoo"]["median_of_reached"]["steps"]
    sentence = (
        f"reaches in a median {ramp:.0f} CPU s, rl-zoo3's tuned PPO in {zoo:.0f} s, PPO's defaults in {ppo:.0f} s, "
        f"with {steps:.1f}× PPO's env steps"
    )
    assert sentence in flat, sentence
    b = race_brackets()  # the brackets themselves: the race README (test_race_time_to_reach_bracketed_...)
    (r0, r1), (z0, z1), (p0, p1) = (b[n]["cpu_s"] for n in ("i2nac_recommended_vec", "ppo_zoo", "ppo_default"))
    assert (r1, z1, p1) == (ramp, zoo, ppo)  # the brackets' upper ends are the medians quoted
    machine = json.loads(run("ppo_zoo", 0, True).read_text())["machine"]
    assert machine["torch_cpu_capability"] and machine["stable_baselines3"]


def test_i2nac_divergence_quoted_in_the_results_index_is_the_critics():
    """The results index's "I2NAC's divergence is its critic's": its divergent sets at 8000 episodes are exactly the
    alpha_v >= 1e-2 ones, each first diverging in warm-up by v, and the runs that diverge after episode 2000
    (the 2000-episode store's runs are their first 2000 episodes) are counted from the two sets.csv files."""
    short, long = _by_triple("i2nac_beta_alpha_r10_e2000"), _by_triple("i2nac_beta_alpha_r10_e8000")
    assert set(short) == set(long) and len(long) == 343
    divergent = [t for t, r in long.items() if r["divergent"]]
    assert sorted(divergent) == sorted(t for t in long if t[1] >= 1e-2) and len(divergent) == 147
    assert all(long[t]["first_diverged_episode"] < 100 for t in divergent)
    later = {q: 0 for q in ("v", "theta", "w")}
    for t in long:
        for q in later:
            later[q] += long[t]["diverged_quantities"].get(q, 0) - short[t]["diverged_quantities"].get(q, 0)
    assert all(n >= 0 for n in later.values()) and later["w"] == 0
    words = {1: "one", 2: "two", 3: "three"}
    runs = sum(r["diverged_runs"] for r in long.values()) - sum(r["diverged_runs"] for r in short.values())
    assert runs == later["v"] + later["theta"]
    text = _flat(RESULTS_README)
    assert all(short[t]["divergent"] for t in long if long[t]["diverged_runs"] > short[t]["diverged_runs"])
    assert (
        f"of its {10 * len(long)} runs, {words[runs]} that survived the warm-up in those sets diverge after episode "
        f"2000, {words[later['v']]} by `v`, {words[later['theta']]} by θ" in text
    )


def test_beta_rule_comparisons_quoted_in_the_results_index_are_the_committed_ones():
    """The results index's beta-rule sentences at 8000 episodes, from the committed paired.json of the compare
    folders."""
    import json

    text = _flat(RESULTS_README)
    folder = ROOT / "docs" / "results"
    paired = json.loads((folder / "i2nac_beta_rules_r10_e8000" / "paired.json").read_text())["paired"]
    pairs = {(p["a"], p["b"]): p for p in paired}
    for rule, other in (("2alpha", "β = 2α"), ("10alpha", "β = 10α")):
        p = pairs[("I2NAC beta=alpha", f"I2NAC beta={rule}")]
        assert (p["only_a_divergent"], p["only_b_divergent"], p["both_divergent"]) == (0, 0, 147), rule
        low, high = p["mean_b_minus_a_95ci"]
        numbers = (f"{p['b_higher']} of {p['both_survive']}", f"p = {p['sign_test_p']:.2g}".replace("e-0", "e-"),
                   f"+{p['mean_b_minus_a']:.3f} [+{low:.3f}, +{high:.3f}]")  # fmt: skip
        for number in numbers:
            assert number in text, (other, number)
    p = pairs[("I2NAC beta=alpha", "I2NAC beta=1")]  # beta = 1: the same divergence, lower where both survive
    assert (p["only_a_divergent"], p["only_b_divergent"], p["both_divergent"]) == (0, 0, 147)
    low, high = p["mean_b_minus_a_95ci"]
    sentence = (f"lower than β = α in {p['a_higher']} of {p['both_survive']}, p = {p['sign_test_p']:.2g}, "
                f"−{-p['mean_b_minus_a']:.3f} [−{-low:.3f}, −{-high:.3f}]").replace("e-0", "e-")  # fmt: skip
    assert sentence in text, sentence


def _signed(x: float) -> str:
    """``+0.044`` / ``−0.008`` (a minus sign, as the READMEs write it)."""
    return f"{x:+.3f}".replace("-", "−")


def test_beta_rules_readme_numbers_are_the_committed_ones():
    """Every pair, count and learning speed in docs/results/i2nac_beta_rules_r10_e8000/README.md, from the
    paired.json beside it."""
    import json

    folder = ROOT / "docs" / "results" / "i2nac_beta_rules_r10_e8000"
    text = " ".join((folder / "README.md").read_text().split())
    summary = json.loads((folder / "paired.json").read_text())
    pairs = {(p["a"].split("=")[1], p["b"].split("=")[1]): p for p in summary["paired"]}
    assert len(pairs) == 6 and all(p["kind"] == "beta rules" for p in pairs.values())
    divergence = {(p["only_a_divergent"], p["only_b_divergent"], p["both_divergent"]) for p in pairs.values()}
    assert divergence == {(0, 0, 147)}
    assert {p["both_survive"] for p in pairs.values()} == {196}
    name = {"alpha": "α", "2alpha": "2α", "10alpha": "10α", "1": "β = 1"}
    words = {("alpha", "1"): "under", ("2alpha", "10alpha"): "over"}
    for (a, b), p in pairs.items():
        low, high = p["mean_b_minus_a_95ci"]
        mean = f"{_signed(p['mean_b_minus_a'])} [{_signed(low)}, {_signed(high)}]"
        count = f"{p['b_higher']} / {p['a_higher']}"
        if b == "1" and a != "alpha":  # beta = 1 against 2alpha and 10alpha: the means only
            assert _signed(p["mean_b_minus_a"]) in text, (a, b)
            continue
        sentence = f"{name[b]} {words.get((a, b), 'over')} {name[a]} {count} (p = {p['sign_test_p']:.2g}), {mean}"
        assert sentence.replace("e-0", "e-") in text, sentence
    p = pairs[("10alpha", "1")]
    ties = p["both_survive"] - p["b_higher"] - p["a_higher"]
    assert f"against 10α: {p['b_higher']} / {p['a_higher']} and {ties} ties" in text
    rules = summary["learning_speed"]["td"]["rules"]
    assert summary["learning_speed"]["td"]["triples"] == 196
    for rule, r in rules.items():
        low, high = r["mean_reward_over_run_95ci"]
        short = {"alpha": "α", "2alpha": "2α", "10alpha": "10α", "1": "1"}[rule.split("=")[1]]
        assert f"{short} {r['mean_reward_over_run']:.3f} [{low:.3f}, {high:.3f}]" in text, rule
    against = [rules[f"I2NAC beta={rule}"] for rule in ("2alpha", "10alpha", "1")]
    diffs = ", ".join(
        f"{_signed(r['area_minus_I2NAC beta=alpha'])} [{_signed(r['area_minus_I2NAC beta=alpha_95ci'][0])}, "
        f"{_signed(r['area_minus_I2NAC beta=alpha_95ci'][1])}]"
        for r in against
    )
    assert f"against α: {diffs}" in text, diffs


def test_implicit_critic_quoted_in_the_results_index_is_the_committed_one():
    """The results index's implicit-critic sentence at 8000 episodes: the whole beta = alpha slice (two --step-sizes
    parts reported as one) none divergent, from its sets.csv, and the TD(lambda) vs implicit pair from the
    committed paired.json."""
    import json

    from sb3_i2nac.sweep.rows import read_sets_csv

    text = _flat(RESULTS_README)
    folder = ROOT / "docs" / "results"
    slice_ = folder / "i2nac_implicit_beta_alpha_r10_e8000"
    rows = read_sets_csv(slice_ / "sets.csv")
    assert len(rows) == 343 and not any(r["divergent"] for r in rows)
    assert sorted({r["alpha_theta"] for r in rows}) == [1e-7, 5e-7, 1e-6, 5e-6, 1e-5, 5e-5, 1e-4]
    assert [r["set"] for r in rows] == list(range(343))
    parts = json.loads((slice_ / "manifest.json").read_text())["parts"]
    assert [p["finished_shards"] for p in parts] == [p["num_shards"] for p in parts] == [2, 2]
    paired = json.loads((folder / "i2nac_td_vs_implicit_critic_beta_alpha_r10_e8000" / "paired.json").read_text())
    (p,) = paired["paired"]
    assert (p["kind"], p["a"], p["b"]) == ("critic", "I2NAC beta=alpha", "I2NAC+implicit critic beta=alpha")
    assert (p["triples"], p["only_a_divergent"], p["only_b_divergent"], p["both_divergent"]) == (343, 147, 0, 0)
    low, high = p["mean_b_minus_a_95ci"]
    sentence = (f"diverges in none of the {p['triples']} triples at 8000 episodes, {p['only_a_divergent']} of which "
                f"diverge with the TD(λ) critic; where both survive it ends higher in {p['b_higher']} of "
                f"{p['both_survive']} (p = {p['sign_test_p']:.2g}), but by {_signed(p['mean_b_minus_a'])} "
                f"[{_signed(low)}, {_signed(high)}]")  # fmt: skip
    assert sentence in text, sentence
    results = " ".join((folder / "README.md").read_text().split())
    assert f"higher in {p['b_higher']} (p = {p['sign_test_p']:.2g}) but by {_signed(p['mean_b_minus_a'])}" in results
    best = max(rows, key=lambda r: r["final_reward"])
    assert f"best set {best['final_reward']:.3f} at (5e-4, 5e-2, 5e-6)" in results
    assert (best["alpha"], best["alpha_v"], best["alpha_theta"]) == (5e-4, 5e-2, 5e-6)


def test_implicit_critic_slice_readme_recomputed_from_the_sets_csv_files():
    """docs/results/i2nac_implicit_beta_alpha_r10_e8000/README.md: the mean final reward per alpha_theta, the
    triples the implicit critic adds and the paired counts, from the two slices' sets.csv."""
    import numpy as np

    folder = ROOT / "docs" / "results"
    implicit, td = (_by_triple(name) for name in ("i2nac_implicit_beta_alpha_r10_e8000", "i2nac_beta_alpha_r10_e8000"))
    text = " ".join((folder / "i2nac_implicit_beta_alpha_r10_e8000" / "README.md").read_text().split())
    thetas = sorted({t[2] for t in implicit}, reverse=True)
    means = {theta: np.mean([r["final_reward"] for t, r in implicit.items() if t[2] == theta]) for theta in thetas}
    cells = ", ".join(
        f"{theta:.0e}".replace("e-0", "e-") + f": {m:.3f}".replace("-", "−") for theta, m in means.items()
    )
    assert cells in text, cells
    added = [implicit[t]["final_reward"] for t in implicit if td[t]["divergent"]]
    other = [implicit[t]["final_reward"] for t in implicit if not td[t]["divergent"]]
    assert f"mean final reward {np.mean(added):.3f} over them, {np.mean(other):.3f} over the other {len(other)}" in text
    diff = np.array([implicit[t]["final_reward"] - td[t]["final_reward"] for t in implicit if not td[t]["divergent"]])
    assert f"ends higher in {(diff > 0).sum()}, the TD(λ) critic in {(diff < 0).sum()}" in text
    assert f"the TD(λ) critic diverges in {len(added)} (every α_v ≥ 1e-2)" in text
    assert {t[1] for t in implicit if td[t]["divergent"]} == {0.1, 0.05, 0.01}
    worst = max(r["final_reward"] for t, r in implicit.items() if t[2] == 1e-7)
    assert f"at α_θ = 1e-7 the best set ends at {worst:.3f}".replace("-0.", "−0.") in text


def test_ntd_implicit_critic_quoted_in_the_results_index_is_the_committed_one():
    """The results index's NTD + implicit critic numbers (its in-brief claim and its longer story) at 8000
    episodes, from the whole grid's table1.csv and sets.csv (two --step-sizes parts reported as one) and the pairs
    folder's paired.json."""
    import csv
    import json

    from sb3_i2nac.sweep.rows import read_sets_csv

    folder = ROOT / "docs" / "results"
    text = _flat(RESULTS_README)
    results = " ".join((folder / "README.md").read_text().split())
    slice_ = folder / "ntd_implicit_r10_e8000"
    with open(slice_ / "table1.csv", newline="") as fh:
        (row,) = csv.DictReader(fh)
    rows = read_sets_csv(slice_ / "sets.csv")
    assert len(rows) == 343 and sum(r["divergent"] for r in rows) == int(row["divergent_sets"])
    assert [r["set"] for r in rows] == list(range(343))
    parts = json.loads((slice_ / "manifest.json").read_text())["parts"]
    assert [p["finished_shards"] for p in parts] == [p["num_shards"] for p in parts] == [4, 6]
    rate = f"{100 * float(row['rate']):.1f} % [{100 * float(row['rate_low']):.1f}, {100 * float(row['rate_high']):.1f}]"
    assert (row["first_v"], row["diverged_in_warmup"], row["diverged_after"]) == ("0", "99", "41")
    assert f"diverges in {row['divergent_sets']} ({rate}; none by the critic; {row['diverged_after']} after" in text
    assert f"{row['divergent_sets']} divergent sets, {rate} — {row['diverged_in_warmup']} in warm-up" in results
    late = [r for r in rows if r["divergent"] and r["first_diverged_episode"] >= 100]
    runs = sum(sum(r["diverged_quantities"].values()) for r in late)
    by_theta = sum(r["diverged_quantities"].get("theta", 0) for r in late)
    assert f"{runs} runs: {by_theta} by θ" in results and f"{by_theta} of their {runs} runs by θ" in text
    assert all(
        r["diverged_quantities"].get("w", 0) == r["diverged_runs"] for r in rows if r["divergent"] and r not in late
    )
    paired = json.loads((folder / "ntd_implicit_critic_pairs_r10_e8000" / "paired.json").read_text())["paired"]
    pairs = {(p["kind"], p["a"], p["b"]): p for p in paired}
    p = pairs[("NTD vs I2NAC", "NTD+implicit critic", "I2NAC+implicit critic beta=alpha")]
    assert (p["triples"], p["only_a_divergent"], p["only_b_divergent"], p["both_divergent"]) == (343, 140, 0, 0)
    low, high = p["mean_b_minus_a_95ci"]
    sentence = (f"ends higher in {p['b_higher']} of {p['both_survive']} (p = {p['sign_test_p']:.2g}), by "
                f"{_signed(p['mean_b_minus_a'])} [{_signed(low)}, {_signed(high)}]").replace("e-0", "e-")  # fmt: skip
    assert sentence in text, sentence
    assert f"I2NAC higher in {p['b_higher']} (p = {p['sign_test_p']:.2g})" in results
    q = pairs[("critic", "NTD", "NTD+implicit critic")]
    low, high = q["mean_b_minus_a_95ci"]
    assert (
        f"{q['only_a_divergent']} triples divergent with TD(λ) only, {q['only_b_divergent']} with the implicit"
        in results
    )
    assert (
        f"({q['b_higher']} / {q['a_higher']}, {_signed(q['mean_b_minus_a'])} [{_signed(low)}, {_signed(high)}])"
        in results
    )


def test_ntd_implicit_slice_readme_recomputed_from_its_sets_csv():
    """docs/results/ntd_implicit_r10_e8000/README.md: its parts' divergence counts, the runs that diverge after
    the warm-up, how its survivors end and the mean final reward per alpha_theta, from its sets.csv."""
    import numpy as np

    rows = _by_triple("ntd_implicit_r10_e8000")
    text = " ".join((ROOT / "docs" / "results" / "ntd_implicit_r10_e8000" / "README.md").read_text().split())
    divergent = {part: sum(r["divergent"] for t, r in rows.items() if (t[2] > 2e-6) == part) for part in (True, False)}
    assert f"part 1, α_θ 1e-4–5e-6: {divergent[True]} of 196; part 2, α_θ 1e-6–1e-7: {divergent[False]} of 147" in text
    late = [r for r in rows.values() if r["divergent"] and r["first_diverged_episode"] >= 100]
    runs = sum(sum(r["diverged_quantities"].values()) for r in late)
    counts = {q: sum(r["diverged_quantities"].get(q, 0) for r in late) for q in ("theta", "w")}
    assert f"{len(late)} sets diverge after the warm-up — {runs} runs, {counts['theta']} of them by θ" in text
    assert f"{counts['w']} by `w`; {sum(r['first_diverged_episode'] >= 2000 for r in late)} of these sets" in text
    alive = [r["final_reward"] for r in rows.values() if not r["divergent"]]
    assert f"{len(alive)}; final reward below 0 in {sum(f < 0 for f in alive)}, above 0.5 in" in text
    thetas = sorted({t[2] for t in rows}, reverse=True)
    alive_at = {th: [r["final_reward"] for t, r in rows.items() if t[2] == th and not r["divergent"]] for th in thetas}
    cells = ", ".join(
        f"{np.mean(f):.3f}".replace("-", "−") + f" ({th:.0e})".replace("e-0", "e-") for th, f in alive_at.items()
    )
    assert cells in text, cells


def test_ntd_implicit_critic_pairs_readme_recomputed_from_the_sets_csv_files():
    """docs/results/ntd_implicit_critic_pairs_r10_e8000/README.md: what the TD(lambda) and implicit critics
    each add to NTD's divergent triples, and how NTD + implicit critic's survivors end, from the sets.csv files."""
    from collections import Counter

    folder = ROOT / "docs" / "results"
    implicit, td = (_by_triple(name) for name in ("ntd_implicit_r10_e8000", "ntd_r10_e8000"))
    text = " ".join((folder / "ntd_implicit_critic_pairs_r10_e8000" / "README.md").read_text().split())
    td_only = [t for t in implicit if td[t]["divergent"] and not implicit[t]["divergent"]]
    kinds = Counter(tuple(sorted(td[t]["diverged_quantities"])) for t in td_only)  # each triple counted once
    assert sum(kinds.values()) == len(td_only) and set(kinds) == {("v",), ("theta",), ("theta", "v"), ("w",)}
    assert (
        f"removes {len(td_only)} divergent triples (in which the runs diverged first by `v` alone in {kinds['v',]}, "
        f"by θ alone in {kinds['theta',]}, by `v` and θ in {kinds['theta', 'v']}, by `w` in {kinds['w',]})" in text
    )
    implicit_only = [implicit[t] for t in implicit if implicit[t]["divergent"] and not td[t]["divergent"]]
    single = sorted(r["first_diverged_episode"] for r in implicit_only if r["diverged_quantities"] == {"theta": 1})
    assert (
        f"adds {len(implicit_only)}: {len(single)} by one run's θ divergence (episodes {single[0]}–{single[-1]})"
        in text
    )
    (both,) = [r for r in implicit_only if r["diverged_quantities"] == {"theta": 1, "w": 1}]
    assert both["first_diverged_episode"] == 101 and "one by a `w` and a θ run (the first at episode 101)" in text
    by_w = sorted(r["first_diverged_episode"] for r in implicit_only if r["diverged_quantities"] == {"w": 1})
    assert len(single) + 1 + len(by_w) == len(implicit_only)
    assert f"{len(by_w)} by one run's `w` (episodes {' and '.join(map(str, by_w))}" in text
    alive = [r["final_reward"] for r in implicit.values() if not r["divergent"]]
    assert f"{sum(f < 0 for f in alive)} of {len(alive)} end below 0" in text
    best = sorted(alive)[-3:]
    assert round(best[0], 2) >= 0.90 and round(best[-1], 2) <= 0.91 and "reach 0.90–0.91" in text


def _warm(group: dict) -> set:
    """The triples of a group (``_by_triple``-like rows) whose set first diverged during the warm-up."""
    return {t for t, r in group.items() if r["divergent"] and r["first_diverged_episode"] < 100}


def _rate_cell(group: dict) -> str:
    """``209: 60.9 % [55.7, 65.9]``: a group's divergent sets, their rate and its Wilson 95 % interval."""
    from sb3_i2nac.sweep.stats import wilson_interval

    n = sum(r["divergent"] for r in group.values())
    low, high = wilson_interval(n, len(group))
    return f"{n}: {100 * n / len(group):.1f} % [{100 * low:.1f}, {100 * high:.1f}]"


def _edge_flips(x: dict, y: dict) -> tuple[list, list[dict]]:
    """The triples divergent under one seed only, and the divergent side's row of each."""
    flips = [t for t in y if y[t]["divergent"] != x[t]["divergent"]]
    return flips, [g[t] for t in flips for g in (x, y) if g[t]["divergent"]]


def _standardised(x: dict, y: dict, triples: list) -> tuple:
    """``(diff, z)``: y − x per triple, and that over its standard error from each seed's 10 runs' s.d."""
    import numpy as np

    diff = np.array([y[t]["final_reward"] - x[t]["final_reward"] for t in triples])
    spread = np.array([np.hypot(x[t]["final_reward_std"], y[t]["final_reward_std"]) for t in triples])
    return diff, diff / (spread / np.sqrt(10))


def _ntd_vs_i2nac(ntd: dict, i2nac: dict) -> tuple:
    """``(ntd_only, i2nac_only, diff)``: the triples divergent for one only, and I2NAC − NTD where both survive
    (in sorted triple order, as compare's bootstrap takes them)."""
    import numpy as np

    only = [sum(a[t]["divergent"] and not b[t]["divergent"] for t in ntd) for a, b in ((ntd, i2nac), (i2nac, ntd))]
    both = [t for t in sorted(ntd) if not ntd[t]["divergent"] and not i2nac[t]["divergent"]]
    return (*only, np.array([i2nac[t]["final_reward"] - ntd[t]["final_reward"] for t in both]))


def test_seed_replication_readme_recomputed_from_the_sets_csv_files():
    """docs/results/seed1_r10_e2000/README.md (and its compare folder's): seed 1 against the seed-0 stores of the
    same length, triple by triple, from the three committed sets.csv and the paired.json."""
    import json

    import numpy as np

    from sb3_i2nac.sweep.rows import read_sets_csv, triple
    from sb3_i2nac.sweep.stats import bootstrap_mean_interval

    folder = ROOT / "docs" / "results"
    text = " ".join((folder / "seed1_r10_e2000" / "README.md").read_text().split())
    pairs_text = " ".join((folder / "ntd_vs_i2nac_beta_alpha_seed1_r10_e2000" / "README.md").read_text().split())
    assert json.loads((folder / "seed1_r10_e2000" / "manifest.json").read_text())["config"]["seed"] == 1
    rows = read_sets_csv(folder / "seed1_r10_e2000" / "sets.csv")
    one = {a: {triple(r): r for r in rows if r["algorithm"] == a} for a in ("NTD", "I2NAC")}
    zero = {"NTD": _by_triple("ntd_r10_e2000"), "I2NAC": _by_triple("i2nac_beta_alpha_r10_e2000")}
    assert all(set(one[a]) == set(zero[a]) and len(one[a]) == 343 for a in one)
    seeds = (zero, one)
    ntd, i2nac = (f"{_rate_cell(zero[a])} | {_rate_cell(one[a])}" for a in ("NTD", "I2NAC"))
    assert (
        f"| NTD divergent sets [95 % Wilson] | {ntd} |" in text and f"| I2NAC β = α divergent sets | {i2nac} |" in text
    )
    late = [sum(r["divergent"] for r in g["NTD"].values()) - len(_warm(g["NTD"])) for g in seeds]
    assert f"| ... during warm-up / after | 203 / {late[0]} | 203 / {late[1]} |" in text
    assert _warm(zero["NTD"]) == _warm(one["NTD"]) and len(_warm(one["NTD"])) == 203
    divergent = [{t for t, r in g["I2NAC"].items() if r["divergent"]} for g in seeds]
    assert divergent[0] == divergent[1] == _warm(one["I2NAC"]) == {t for t in one["I2NAC"] if t[1] >= 1e-2}
    flips, flipped = _edge_flips(zero["NTD"], one["NTD"])
    assert len(flips) == 10 and "10 triples are divergent under one seed only, each by 1 or 2 of its 10" in text
    assert {r["diverged_runs"] for r in flipped} == {1, 2}
    episodes = sorted(r["first_diverged_episode"] for r in flipped)
    assert f"runs diverging after the warm-up (episodes {episodes[0]}–{episodes[-1]})" in text and episodes[0] >= 100
    survivors = {}
    for a in ("NTD", "I2NAC"):
        both = [t for t in sorted(one[a]) if not one[a][t]["divergent"] and not zero[a][t]["divergent"]]
        diff, _ = _standardised(zero[a], one[a], both)
        low, high = bootstrap_mean_interval(diff)
        survivors[a] = (len(both), f"{_signed(diff.mean())} [{_signed(low)}, {_signed(high)}]")
    assert f"(NTD {survivors['NTD'][0]}, I2NAC {survivors['I2NAC'][0]})" in text
    assert f"is {survivors['NTD'][1]} (NTD) and {survivors['I2NAC'][1]} (I2NAC)" in text
    a, b = zero["I2NAC"], one["I2NAC"]
    alive = [t for t in sorted(a) if not a[t]["divergent"]]
    corr = np.corrcoef([a[t]["final_reward"] for t in alive], [b[t]["final_reward"] for t in alive])[0, 1]
    _, z = _standardised(a, b, alive)
    assert (
        f"correlate at {corr:.2f}" in text
        and f"has s.d. {z.std():.2f}, and {100 * np.mean(abs(z) > 1.96):.1f} %" in text
    )
    best = [max(alive, key=lambda t, g=g: g[t]["final_reward"]) for g in (a, b)]
    assert best[1] == (1e-3, 1e-3, 5e-5) and best[0] == (1e-2, 5e-4, 1e-5)
    assert (
        f"0.675 (s.d. {b[best[1]]['final_reward_std']:.3f} over its runs), was {a[best[1]]['final_reward']:.3f} "
        f"under seed 0, whose best, (1e-2, 5e-4, 1e-5), {a[best[0]]['final_reward']:.3f}, is "
        f"{b[best[0]]['final_reward']:.3f} under seed 1" in text
    ) and f"{b[best[1]]['final_reward']:.3f}" == "0.675"
    top = [set(sorted(alive, key=lambda t, g=g: -g[t]["final_reward"])[:5]) for g in (a, b)]
    assert f"{len(top[0] & top[1])} of the five best triples are the same" in text
    paired = {}
    for name in ("ntd_vs_i2nac_beta_alpha_r10_e2000", "ntd_vs_i2nac_beta_alpha_seed1_r10_e2000"):
        (p,) = json.loads((folder / name / "paired.json").read_text())["paired"]
        low, high = p["mean_b_minus_a_95ci"]
        paired[name] = p
        cells = (f"{p['only_a_divergent']} / {p['only_b_divergent']}",
                 f"{p['b_higher']} / {p['a_higher']} (p = {p['sign_test_p']:.2g})".replace("e-0", "e-"),
                 f"{_signed(p['mean_b_minus_a'])} [{_signed(low)}, {_signed(high)}]")  # fmt: skip
        for cell in cells:
            assert cell in text, (name, cell)
    p = paired["ntd_vs_i2nac_beta_alpha_seed1_r10_e2000"]
    low, high = p["mean_b_minus_a_95ci"]
    assert f"| {p['only_a_divergent']} / **0** / {p['both_divergent']} |" in pairs_text and p["only_b_divergent"] == 0
    assert (
        f"**{p['b_higher']} / {p['a_higher']}** (sign test p = {p['sign_test_p']:.2g})".replace("e-0", "e-")
        in pairs_text
    )
    assert (
        f"**{_signed(p['mean_b_minus_a'])}** (95 % bootstrap interval over triples {_signed(low)} to {_signed(high)})"
        in pairs_text
    )
    index = " ".join((folder / "README.md").read_text().split())
    assert (
        f"(standardised differences: s.d. {z.std():.2f})" in index and f"({len(top[0] & top[1])} of the five" in index
    )
    assert f"I2NAC higher in {p['b_higher']} of {p['both_survive']}, {_signed(p['mean_b_minus_a'])}" in index
    brief = _flat(RESULTS_README)  # its in-brief claim
    assert f"{p['only_a_divergent']} / 0 triples divergent for NTD only / I2NAC only" in brief
    assert f"{_signed(p['mean_b_minus_a'])} [{_signed(low)}, {_signed(high)}] (seed 0: +0.173" in brief


def test_seed_replication_at_8000_recomputed_from_the_sets_csv_files():
    """docs/results/seed1_theta_slow_r10_e8000/README.md: seed 1 against seed 0 at 8000 episodes over the
    alpha_theta 1e-5, 5e-6 triples, from the committed sets.csv files (paired numbers by the report's statistics)."""
    import json

    import numpy as np

    from sb3_i2nac.sweep.rows import read_sets_csv, triple
    from sb3_i2nac.sweep.stats import bootstrap_mean_interval, sign_test_p

    folder = ROOT / "docs" / "results"
    name = "seed1_theta_slow_r10_e8000"
    text = " ".join((folder / name / "README.md").read_text().split())
    config = json.loads((folder / name / "manifest.json").read_text())["config"]
    assert (config["seed"], config["episodes"]) == (1, 8000)
    rows = read_sets_csv(folder / name / "sets.csv")
    one = {a: {triple(r): r for r in rows if r["algorithm"] == a} for a in ("NTD", "I2NAC")}
    zero = {
        a: {t: r for t, r in _by_triple(f).items() if t[2] in (1e-5, 5e-6)}
        for a, f in (("NTD", "ntd_r10_e8000"), ("I2NAC", "i2nac_beta_alpha_r10_e8000"))
    }
    assert all(set(one[a]) == set(zero[a]) and len(one[a]) == 98 for a in one)
    seeds = (zero, one)
    ntd, i2nac = (f"{_rate_cell(zero[a])} | {_rate_cell(one[a])}" for a in ("NTD", "I2NAC"))
    assert f"| NTD divergent sets [95 % Wilson] | {ntd} |" in text
    assert f"| I2NAC β = α divergent sets | {i2nac} |" in text
    after = [sum(r["divergent"] for r in g["NTD"].values()) - len(_warm(g["NTD"])) for g in seeds]
    assert _warm(zero["NTD"]) == _warm(one["NTD"]) and len(_warm(one["NTD"])) == 58
    assert f"| ... during warm-up / after | 58 / {after[0]} | 58 / {after[1]} |" in text
    assert _warm(zero["I2NAC"]) == _warm(one["I2NAC"]) == {t for t, r in one["I2NAC"].items() if r["divergent"]}
    assert {t[1] for t in _warm(one["I2NAC"])} == {0.1, 0.05, 0.01} and len(_warm(one["I2NAC"])) == 42
    flips, flipped = _edge_flips(zero["NTD"], one["NTD"])
    episodes = sorted(r["first_diverged_episode"] for r in flipped)
    assert {r["diverged_runs"] for r in flipped} == {1, 2} and episodes[0] >= 100
    assert f"{len(flips)} NTD triples are divergent under one seed only, each by 1 or 2 runs" in text
    assert f"(episodes {episodes[0]}–{episodes[-1]})" in text
    quoted = []
    for g in seeds:  # NTD vs I2NAC, paired per triple, as compare computes it
        *only, diff = _ntd_vs_i2nac(g["NTD"], g["I2NAC"])
        wins, losses = int((diff > 0).sum()), int((diff < 0).sum())
        low, high = bootstrap_mean_interval(diff)
        mean = f"{_signed(diff.mean())} [{_signed(low)}, {_signed(high)}]"
        count = f"{wins} / {losses} (p = {sign_test_p(wins, losses):.2g})".replace("e-0", "e-")
        for cell in (f"{only[0]} / {only[1]}", count, mean):
            assert cell in text, cell
        quoted.append(f"{only[0]} / {only[1]}, {mean}")
    index = _flat(RESULTS_README)  # its in-brief claim and its longer story
    assert f"{quoted[1]} (seed 0 there: {quoted[0]})" in index
    for number in (quoted[0].split(", ")[1], quoted[1].split(", ")[1]):
        assert number in index
    best = {}
    for a in ("NTD", "I2NAC"):
        best[a] = [
            max((t for t in g[a] if not g[a][t]["divergent"]), key=lambda t, g=g: g[a][t]["final_reward"])
            for g in seeds
        ]
    (t0, t1), (u0, u1) = best["NTD"], best["I2NAC"]
    n0, n1, i0, i1 = zero["NTD"], one["NTD"], zero["I2NAC"], one["I2NAC"]
    assert t0 == t1 == (5e-4, 5e-3, 5e-6) and (u0, u1) == ((1e-3, 5e-3, 1e-5), (5e-4, 5e-3, 1e-5))
    assert (f"(5e-4, 5e-3, 5e-6) {n0[t0]['final_reward']:.3f} ({n0[t0]['final_reward_std']:.3f}) | the same triple, "
            f"{n1[t1]['final_reward']:.3f} ({n1[t1]['final_reward_std']:.3f})") in text  # fmt: skip
    assert (f"(1e-3, 5e-3, 1e-5) {i0[u0]['final_reward']:.3f} ({i0[u0]['final_reward_std']:.3f}) | (5e-4, 5e-3, 1e-5) "
            f"{i1[u1]['final_reward']:.3f} ({i1[u1]['final_reward_std']:.3f})") in text  # fmt: skip
    assert f"ends at {i1[u0]['final_reward']:.3f} under seed 1, seed 1's best was {i0[u1]['final_reward']:.3f}" in text
    assert max(g[a][t]["final_reward_std"] for a, ts in best.items() for g, t in zip(seeds, ts, strict=True)) <= 0.015
    for a, words in (("NTD", "NTD, {n} triples surviving under both"), ("I2NAC", "I2NAC, {n}")):
        x, y = zero[a], one[a]
        alive = [t for t in sorted(x) if not x[t]["divergent"] and not y[t]["divergent"]]
        diff, z = _standardised(x, y, alive)
        corr = np.corrcoef([x[t]["final_reward"] for t in alive], [y[t]["final_reward"] for t in alive])[0, 1]
        low, high = bootstrap_mean_interval(diff)
        assert f"{corr:.3f} ({words.format(n=len(alive))})" in text, a
        assert f"{z.std():.2f}" in text and f"{_signed(diff.mean())} [{_signed(low)}, {_signed(high)}]" in text, a
        if a == "I2NAC":
            higher, lower = int((diff > 0).sum()), int((diff < 0).sum())
            assert f"(higher in {higher}, lower in {lower}, sign test p = {sign_test_p(higher, lower):.2g})" in text
            assert f"none but {int((abs(z) > 1.96).sum())} of the {len(alive)} differ beyond ±1.96" in text


def test_beta_1_against_the_other_rules_per_alpha():
    """The beta = 1 folder's per-alpha numbers, from the committed sets.csv files: at alpha = 0.1 beta = 1 is
    10 alpha, and its 49 sets equal beta = 10 alpha's (two stores run apart, the same runs); below, its final
    reward against beta = alpha's falls as beta / alpha grows."""
    import numpy as np

    folder = ROOT / "docs" / "results"
    rules = {rule: _by_triple(f"i2nac_beta_{rule}_r10_e8000") for rule in ("alpha", "10alpha", "1")}
    one, ten, base = rules["1"], rules["10alpha"], rules["alpha"]
    at_01 = [t for t in one if t[0] == 0.1]
    assert len(at_01) == 49
    for t in at_01:
        for key in ("divergent", "diverged_runs", "first_diverged_episode", "diverged_quantities"):
            assert one[t][key] == ten[t][key], (t, key)
        assert one[t]["blocks"] == ten[t]["blocks"] and str(one[t]["final_reward"]) == str(ten[t]["final_reward"])
    assert sum(one[t]["final_reward"] != ten[t]["final_reward"] for t in one if t[0] != 0.1 and not one[t]["divergent"])
    text = " ".join((folder / "i2nac_beta_1_r10_e8000" / "README.md").read_text().split())
    mean, lower = {}, 0
    for alpha in sorted({t[0] for t in one}):
        both = [t for t in one if t[0] == alpha and not one[t]["divergent"] and not base[t]["divergent"]]
        diff = np.array([one[t]["final_reward"] - base[t]["final_reward"] for t in both])
        mean[alpha] = diff.mean()
        lower += int((diff < 0).sum()) if alpha <= 1e-3 else 0
    assert f"at α = 5e-2 (β = 20α) it ends +{mean[0.05]:.3f} above β = α" in text
    assert f"at 1e-2 +{mean[0.01]:.3f}, at 5e-3 −{-mean[0.005]:.3f}" in text
    low, high = sorted(-mean[a] for a in (1e-3, 5e-4, 1e-4))[::2]
    assert f"−{low:.2f} to −{high:.2f}, lower in {lower} of 84" in text
    # the same numbers where the results index quotes them (its longer story and its in-brief claims)
    index = " ".join((folder / "README.md").read_text().split())
    assert f"+{mean[0.05]:.3f} at α = 5e-2, −{-mean[0.005]:.3f} at 5e-3, −{low:.2f} to −{high:.2f} at α ≤ 1e-3" in index
    assert f"where β is ≥ 1000α, in {lower} of 84" in _flat(RESULTS_README)


def test_package_files():
    """What an installed package carries: the MIT license pyproject declares, one version (pyproject reads
    sb3_i2nac.__version__; the changelog has its section), the PEP 561 marker shipped as package data."""
    import importlib.metadata

    import sb3_i2nac

    tomllib = __import__("tomllib") if sys.version_info >= (3, 11) else pytest.importorskip("tomli")
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert project["project"]["license"] == {"text": "MIT"}
    assert (ROOT / "LICENSE").read_text().startswith("MIT License\n\nCopyright (c) 2026 the sb3_i2nac authors\n")
    assert "version" not in project["project"] and project["project"]["dynamic"] == ["version"]
    assert project["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "sb3_i2nac.__version__"}
    assert importlib.metadata.version("sb3-i2nac") == sb3_i2nac.__version__
    assert f"\n## {sb3_i2nac.__version__} (" in (ROOT / "CHANGELOG.md").read_text()
    assert (ROOT / "sb3_i2nac" / "py.typed").is_file()
    assert project["tool"]["setuptools"]["package-data"]["sb3_i2nac"] == ["py.typed"]


# --- what a new user copies: the setup, the TensorBoard keys, the command blocks in their order -------------------


def _make_variable(name: str) -> str:
    return re.search(rf"^{name} \?= (.*)$", (ROOT / "Makefile").read_text(), flags=re.M).group(1).strip()


@pytest.mark.skipif(__import__("shutil").which("make") is None, reason="needs make")
def test_make_setup_installs_the_cpu_torch_first_and_demo_the_package_alone(tmp_path):
    """``make -n``: the commands the setup would run in a fresh folder, in order; and the README's and the guide's
    install line is the Makefile's (its torch version and PyTorch's CPU wheel index)."""
    import subprocess

    def commands(*args: str) -> list[str]:
        make = ["make", "--no-print-directory", "-n", "-B", *args, f"VENV={tmp_path}/v"]
        # run as from a shell: under `make test` (CI) the outer make's MAKELEVEL/MAKEFLAGS would pass on
        env = {k: v for k, v in os.environ.items() if k not in ("MAKELEVEL", "MAKEFLAGS", "MFLAGS", "MAKEOVERRIDES")}
        out = subprocess.run(make, cwd=ROOT, capture_output=True, text=True, env=env)
        assert out.returncode == 0, out.stderr
        return out.stdout.replace(f"{tmp_path}/v", "VENV").splitlines()

    version, index = _make_variable("TORCH_VERSION"), _make_variable("TORCH_INDEX")
    assert (version, index) == ("2.13.0", "https://download.pytorch.org/whl/cpu")
    torch = f'VENV/bin/python -m pip install --extra-index-url {index} "torch=={version}"'
    base = ["python3 -m venv VENV", torch, "VENV/bin/python -m pip install -e .", "touch VENV/.base"]
    assert commands("setup") == [*base, 'VENV/bin/python -m pip install -e ".[dev,zoo,sweep,ray,mujoco]"',
                                 "touch VENV/.installed"]  # fmt: skip
    assert commands("demo") == [*base, "VENV/bin/python -m sb3_i2nac.demo"]  # no extra for the demo
    assert commands("setup", "TORCH_INDEX=")[1] == f'VENV/bin/python -m pip install "torch=={version}"'
    line = f"pip install torch=={version} --extra-index-url {index}"
    assert line in _flat(README) and line in (ROOT / "docs" / "guide.md").read_text()
    extras = re.findall(r'^pip install -e "\.\[(\w+)\]"', (ROOT / "docs" / "guide.md").read_text(), flags=re.M)
    assert extras == ["zoo", "ray", "mujoco", "dev"]  # one line per need, each an extra of pyproject.toml
    tomllib = __import__("tomllib") if sys.version_info >= (3, 11) else pytest.importorskip("tomli")
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert set(extras) <= set(declared) and set(_make_variable_extras()) == set(declared)


def _make_variable_extras() -> list[str]:
    return re.search(r"^EXTRAS := (.*)$", (ROOT / "Makefile").read_text(), flags=re.M).group(1).split(",")


def test_tensorboard_table_lists_every_key_the_model_records():
    source = (ROOT / "sb3_i2nac" / "i2nac.py").read_text()
    recorded = set(re.findall(r'(?:\brec|self\.logger\.record)\("([\w/]+)"', source))
    guide = (ROOT / "docs" / "guide.md").read_text()
    section = guide[guide.index("## TensorBoard") : guide.index("## The paper's pendulum")]
    rows = re.findall(r"^\| (`[^|]+)\|", section, flags=re.M)  # each row's first cell: its keys
    listed = {key for row in rows for key in re.findall(r"`([\w/]+)`", row)}
    assert "train/policy_step_size" in recorded and len(recorded) >= 17  # (the regex finds them)
    assert listed == recorded


def _commands(doc: Path, program: str) -> list[list[str]]:
    """The ``program`` commands of a doc's bash blocks, in order, continuation lines joined, comments dropped."""
    import shlex

    found = []
    for block in re.findall(r"```bash\n(.*?)```", doc.read_text(), flags=re.S):
        for line in block.replace("\\\n", " ").splitlines():
            for part in line.split("&&"):
                words = shlex.split(part, comments=True)
                if words and words[0].endswith(program):
                    found.append(words[1:])
    return found


def _option(words: list[str], name: str) -> str | None:
    return words[words.index(name) + 1] if name in words else None


def test_zoo_commands_work_in_their_order():
    """docs/zoo.md's block: enjoy, record_video and -i use a run an earlier train made; --trial-id a study an
    earlier -optimize made; record_video films an env that renders without pygame."""
    import gymnasium as gym

    import sb3_i2nac  # noqa: F401  (registers PendulumSwingUp-v0)

    trained, studies = [], set()
    commands = _commands(ROOT / "docs" / "zoo.md", "i2nac-zoo")
    for words in commands:
        command, env = words[0], _option(words, "--env")
        if command in ("enjoy", "record_video"):
            assert env in trained, words
        if command == "record_video":
            filmed = gym.make(env, render_mode="rgb_array")
            filmed.reset(seed=0)
            assert filmed.render().shape[-1] == 3  # (CartPole's would need pygame)
        if _option(words, "-i"):
            assert _option(words, "-i") == f"logs/i2nac/{env}_{trained.index(env) + 1}/{env}.zip", words
        if _option(words, "--trial-id") is not None:
            assert (_option(words, "--storage"), _option(words, "--study-name")) in studies, words
        if command == "train" and "-optimize" in words:
            studies.add((_option(words, "--storage"), _option(words, "--study-name")))
        elif command == "train":
            trained.append(env)
    assert [w[0] for w in commands].count("record_video") == 1 and "--trial-id" in commands[-1]
    assert _option(commands[-1], "--trial-id") == "0"


def test_sweep_commands_work_in_their_order():
    """docs/sweeps.md's blocks: the quick grid first; every store a command reads (report, export, status,
    --continue-from, compare) made by an earlier run, and compared stores reported first or committed reports
    (a docs/results folder with its sets.csv and manifest.json, what compare reads)."""
    commands = _commands(ROOT / "docs" / "sweeps.md", "i2nac-sweep")
    first = commands[0]
    assert first[:2] == ["run", "grids/paper_grid.yml"]
    assert (_option(first, "--runs"), _option(first, "--episodes")) == ("1", "150")
    made, reported = set(), set()
    for words in commands:
        if words[0] == "run":
            if _option(words, "--continue-from"):
                assert _option(words, "--continue-from") in made, words
            made.add(_option(words, "--out"))
        elif words[0] in ("report", "export", "status"):
            assert words[1] in made, words
            reported |= {words[1]} if words[0] == "report" else set()
        elif words[0] == "compare":
            stores = words[1 : words.index("--out")]
            committed = {s for s in stores if all((ROOT / s / name).exists() for name in ("sets.csv", "manifest.json"))}
            assert set(stores) <= reported | committed, words
