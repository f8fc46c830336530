"""The README and the docs stay true: the hyperparameter table equals DEFAULTS, the code examples run, and the
numbers they quote are the committed files'.

The numbers of README.md, docs/results/README.md and docs/bench/race/README.md are marked values
(``<!--{expression}-->value<!--{}-->``), rendered by tools/render_docs.py from tools/paper_values.py's functions and
checked by tests/test_render_docs.py (those functions: tests/test_paper_values.py). The tests here check what a
marker does not: that the files a marked number comes from agree with each other and with what the prose says of
them, and the numbers the other results READMEs quote (not marked), from the committed files."""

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
#: a marker of a computed value (``<!--{expression}-->``) or its end (``<!--{}-->``)
MARKER = re.compile(r"<!--\{.*?\}-->")


def _flat(path: Path) -> str:
    """A file's text as a reader sees it, every run of whitespace (line breaks included) one space and the
    markers of computed values left out, as prose is matched."""
    return " ".join(MARKER.sub("", path.read_text()).split())


def _marked(path: Path, function: str) -> list[str]:
    """The arguments of each marker of a doc that calls ``function``, in order: ``race_row('', 'ppo_zoo')`` gives
    ``"'', 'ppo_zoo'"``."""
    return re.findall(rf"<!--\{{{function}\((.*?)\)\}}-->", path.read_text())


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
    bit for bit, over a cut budget) with that seed's setting, and the numbers the README quotes of it are marked
    from that seed's file and that contender's (their values: tests/test_paper_values.py)."""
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
    run = f"'{HEAD_TO_HEAD}/i2nac_recommended_vec'"
    assert _marked(README, "reach_at")[:2] == [f"{run}, 0, 'steps', 1e-6, 1", f"{run}, 0, 'score', digits=2"]
    assert _marked(README, "reached")[0] == run  # "9 of 10 seeds": that contender's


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


def _by_triple(folder: str) -> dict[tuple[float, float, float], dict]:
    """A committed results folder's sets.csv rows (typed: ``read_sets_csv``) by (alpha, alpha_v, alpha_theta)."""
    from sb3_i2nac.sweep.rows import read_sets_csv, triple

    return {triple(r): r for r in read_sets_csv(ROOT / "docs" / "results" / folder / "sets.csv")}


def test_results_table_pairs_the_same_sets():
    """The README's results table (its numbers marked from the two sets.csv of the paper's length): the two
    folders hold the same 343 triples, I2NAC's all beta = alpha; each best set's seed-1 run beside it is the same
    triple, algorithm and beta rule, and survives too."""
    from sb3_i2nac.sweep.rows import read_sets_csv, triple

    ntd, i2nac = _by_triple("ntd_r10_e8000"), _by_triple("i2nac_beta_alpha_r10_e8000")
    assert set(ntd) == set(i2nac) and len(ntd) == 343 and {r["beta_rule"] for r in i2nac.values()} == {"alpha"}
    seed1 = "seed1_theta_slow_r10_e8000"
    assert _marked(README, "best_set") == [
        "'ntd_r10_e8000'", f"'ntd_r10_e8000', '{seed1}:NTD'",
        "'i2nac_beta_alpha_r10_e8000'", f"'i2nac_beta_alpha_r10_e8000', '{seed1}:I2NAC'",
    ]  # fmt: skip
    rows = read_sets_csv(ROOT / "docs" / "results" / seed1 / "sets.csv")
    for group in (ntd, i2nac):
        t, best = max(((t, r) for t, r in group.items() if not r["divergent"]), key=lambda tr: tr[1]["final_reward"])
        (same,) = [r for r in rows if triple(r) == t and r["algorithm"] == best["algorithm"]]
        assert not same["divergent"] and same["beta_rule"] == best["beta_rule"]
    assert "where both survive [95 % bootstrap]" in _flat(README)


def test_readme_results_claims_hold():
    """The README's two results claims (their numbers marked from the sets.csv and paired.json files): I2NAC
    diverges at no triple where NTD survives, at 8000 episodes and at 2000."""
    import json

    for episodes in (8000, 2000):
        path = ROOT / "docs" / "results" / f"ntd_vs_i2nac_beta_alpha_r10_e{episodes}" / "paired.json"
        (p,) = json.loads(path.read_text())["paired"]
        assert (p["a"], p["b"], p["only_b_divergent"]) == ("NTD", "I2NAC beta=alpha", 0)
    assert "**I2NAC diverges at no triple where NTD survives**" in _flat(README)


def race_module():
    """benchmarks/race.py as a module (its contenders' settings)."""
    import importlib.util
    import sys

    if "race" not in sys.modules:  # registered before it runs: its dataclasses look their module up there
        spec = importlib.util.spec_from_file_location("race", ROOT / "benchmarks" / "race.py")
        sys.modules["race"] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules["race"])
    return sys.modules["race"]


def paper_values():
    """tools/paper_values.py as a module (the functions the docs' marked values call), as tools/render_docs.py
    imports it."""
    import importlib.util

    if "paper_values" not in sys.modules:
        spec = importlib.util.spec_from_file_location("paper_values", ROOT / "tools" / "paper_values.py")
        sys.modules["paper_values"] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules["paper_values"])
    return sys.modules["paper_values"]


def _race(folder: str = "") -> dict:
    """A race folder's race.json contenders (the full record: folder ``""``)."""
    import json

    return json.loads((RACE / folder / "race.json").read_text())["contenders"]


def test_race_json_is_the_full_record():
    """The race README's full record (its rows marked from race.json): every contender of race.json, once, with 10
    seeds; the budgets and evaluation intervals its header and labels state; the recommended and constant-step
    settings' values; the VecEnv runs are the gym env's; the twenty more engine seeds of each setting."""
    import json

    race = _race()
    full = [args for args in _marked(RACE_README, "race_row") if args.startswith("'', ") and args.count(",") == 1]
    assert sorted(full) == sorted(f"'', '{name}'" for name in race)  # every contender of race.json, once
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
    more = _race("engine_seeds_10_29")  # "twenty more engine seeds", of the same settings
    for name in ("i2nac_constant_engine", "i2nac_recommended_engine"):
        assert (
            more[name]["seeds"] == list(range(10, 30))
            and more[name]["hyperparameters"] == race[name]["hyperparameters"]
        )
    hyper = race["i2nac_constant"]["hyperparameters"]
    assert hyper == race_module().constant_step() and race["i2nac_constant_engine"]["hyperparameters"] == hyper


def test_every_race_table_row_is_marked():
    """Every row of the race README's tables is one marked value after its label (no number typed by hand): the
    full record's from race.json, each run's from the seed files it was made of (the 2026-12-17 PPO row from seeds
    0-8: seed 9 is a 2026-12-19 run), the brackets' from the head-to-head's seed files, each of its contenders
    once."""
    rows = [line for line in RACE_README.read_text().splitlines() if line.startswith("| ")]
    for line in (line for line in rows if not line.startswith("| contender")):
        assert len(re.findall(r"<!--\{(?:race_row|bracket_row)\(", line)) == 1, line
        assert line.endswith("<!--{}--> |") and line.count("<!--{}-->") == 1, line
    runs = _marked(RACE_README, "race_row")
    assert "'', 'ppo_default', range(9)" in runs
    contenders = sorted(_race(HEAD_TO_HEAD))
    assert sorted(a for a in runs if a.startswith(f"'{HEAD_TO_HEAD}'")) == [
        f"'{HEAD_TO_HEAD}', '{name}', range(10)" for name in contenders
    ]
    assert sorted(_marked(RACE_README, "bracket_row")) == [f"'{HEAD_TO_HEAD}', '{name}'" for name in contenders]


def test_race_time_to_reach_bracketed_by_the_evaluations():
    """The race README's brackets of the head-to-head's times to 0.8 (marked from its seed files, 10 per
    contender): their upper ends are race.json's medians over all seeds, the ones the tables quote."""
    race = _race(HEAD_TO_HEAD)
    for name in race:
        b = paper_values().brackets(HEAD_TO_HEAD, name)
        assert b["seeds"] == 10 and b["cpu_s"][1] == race[name]["median_of_all"]["cpu_s"], name
        assert b["steps"][1] == race[name]["median_of_all"]["steps"], name


def test_head_to_head_from_its_race_json():
    """The README's head-to-head table (2026-12-19, idle machine, one process at a time; marked from its
    race.json): each contender once, 10 seeds each; and what the race's README says of repeating a seed: on the
    same day exactly; across days I2NAC exactly, PPO not."""
    import json

    race = _race(HEAD_TO_HEAD)
    assert sorted(_marked(README, "race_row")) == [f"'{HEAD_TO_HEAD}', '{name}'" for name in sorted(race)]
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
    machine = json.loads(run("ppo_zoo", 0, True).read_text())["machine"]
    assert machine["torch_cpu_capability"] and machine["stable_baselines3"]


def test_i2nac_divergence_quoted_in_the_results_index_is_the_critics():
    """The results index's "I2NAC's divergence is its critic's": its divergent sets at 8000 episodes are exactly the
    alpha_v >= 1e-2 ones, each first diverging in warm-up by v, and the runs that diverge after episode 2000
    (the 2000-episode store's runs are their first 2000 episodes), in those sets only, by v and theta (the
    index's marked words: ``later_diverging``, here counted run by quantity)."""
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
    assert all(short[t]["divergent"] for t in long if long[t]["diverged_runs"] > short[t]["diverged_runs"])
    marked = [paper_values().later_diverging(*names, q) for q in (None, "v", "theta")
              for names in [("i2nac_beta_alpha_r10_e2000", "i2nac_beta_alpha_r10_e8000")]]  # fmt: skip
    assert marked == [words[runs], words[later["v"]], words[later["theta"]]]


def test_beta_rule_comparisons_quoted_in_the_results_index_are_the_committed_ones():
    """The results index's beta-rule sentences at 8000 episodes (their numbers marked from the compare folder's
    paired.json): "the β rule changes no divergence", the same 147 sets for beta = 2 alpha, 10 alpha and 1 as for
    beta = alpha."""
    import json

    folder = ROOT / "docs" / "results"
    paired = json.loads((folder / "i2nac_beta_rules_r10_e8000" / "paired.json").read_text())["paired"]
    pairs = {(p["a"], p["b"]): p for p in paired}
    for rule in ("2alpha", "10alpha", "1"):
        p = pairs[("I2NAC beta=alpha", f"I2NAC beta={rule}")]
        assert (p["only_a_divergent"], p["only_b_divergent"], p["both_divergent"]) == (0, 0, 147), rule
    assert "**The β rule changes no divergence** (the same 147 sets for β = α, 2α, 10α and 1)" in _flat(RESULTS_README)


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
    """The results index's implicit-critic sentences at 8000 episodes (their numbers marked from the sets.csv and
    the paired.json): the whole beta = alpha slice (two --step-sizes parts reported as one) none divergent, the
    TD(lambda) vs implicit pair of its folder, and the best set at an alpha_v where the TD(lambda) critic
    diverges."""
    import json

    from sb3_i2nac.sweep.rows import read_sets_csv, triple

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
    best = max(rows, key=lambda r: r["final_reward"])
    assert _by_triple("i2nac_beta_alpha_r10_e8000")[triple(best)]["divergent"]  # "an α_v where the TD(λ) critic ..."
    assert "'i2nac_implicit_beta_alpha_r10_e8000'" in _marked(RESULTS_README, "best_triple")
    assert "), an α_v where the TD(λ) critic diverges" in _flat(RESULTS_README)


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
    episodes, marked from the whole grid's table1.csv and sets.csv (two --step-sizes parts reported as one) and the
    pairs folder's paired.json: the files agree with each other and with the words around the numbers."""
    import csv
    import json

    from sb3_i2nac.sweep.rows import read_sets_csv

    folder = ROOT / "docs" / "results"
    slice_ = folder / "ntd_implicit_r10_e8000"
    with open(slice_ / "table1.csv", newline="") as fh:
        (row,) = csv.DictReader(fh)
    rows = read_sets_csv(slice_ / "sets.csv")
    assert len(rows) == 343 and sum(r["divergent"] for r in rows) == int(row["divergent_sets"])
    assert [r["set"] for r in rows] == list(range(343))
    parts = json.loads((slice_ / "manifest.json").read_text())["parts"]
    assert [p["finished_shards"] for p in parts] == [p["num_shards"] for p in parts] == [4, 6]
    assert paper_values().table1_rate("ntd_implicit_r10_e8000") == paper_values().rate("ntd_implicit_r10_e8000")
    late = [r for r in rows if r["divergent"] and r["first_diverged_episode"] >= 100]
    assert int(row["diverged_after"]) == len(late) and int(row["diverged_in_warmup"]) + len(late) == len(
        [r for r in rows if r["divergent"]]
    )  # table1.csv's split is the sets.csv's (the index marks the one and the runs of the other)
    assert row["first_v"] == "0" and not any(r["diverged_quantities"].get("v") for r in rows)  # "none by the critic"
    runs = sum(sum(r["diverged_quantities"].values()) for r in late)
    assert runs == sum(r["diverged_quantities"].get(q, 0) for r in late for q in ("theta", "w"))  # "41 by θ ... 5 by w"
    assert all(
        r["diverged_quantities"].get("w", 0) == r["diverged_runs"] for r in rows if r["divergent"] and r not in late
    )
    paired = json.loads((folder / "ntd_implicit_critic_pairs_r10_e8000" / "paired.json").read_text())["paired"]
    pairs = {(p["kind"], p["a"], p["b"]): p for p in paired}
    p = pairs[("NTD vs I2NAC", "NTD+implicit critic", "I2NAC+implicit critic beta=alpha")]
    assert (p["triples"], p["only_a_divergent"], p["only_b_divergent"], p["both_divergent"]) == (343, 140, 0, 0)
    assert ("critic", "NTD", "NTD+implicit critic") in pairs and len(pairs) == 2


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
    pv = paper_values()  # the results index's marked values of the same comparison, computed here another way
    assert pv.standardised_sd("i2nac_beta_alpha_r10_e2000", "seed1_r10_e2000:I2NAC") == f"{z.std():.2f}"
    assert pv.top_overlap("i2nac_beta_alpha_r10_e2000", "seed1_r10_e2000:I2NAC") == str(len(top[0] & top[1]))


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
    pv, slow = paper_values(), "seed1_theta_slow_r10_e8000"  # the results index's marked values of the same pairs
    marked = [(("ntd_r10_e8000", "i2nac_beta_alpha_r10_e8000"), {"within": f"{slow}:NTD"}),
              ((f"{slow}:NTD", f"{slow}:I2NAC"), {})]  # fmt: skip
    assert quoted == [f"{pv.only_divergent(a, b, **w)} / {pv.only_divergent(b, a, **w)}, {pv.difference(a, b, **w)}"
                      for (a, b), w in marked]  # fmt: skip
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
    # the same numbers where the results index marks them (its longer story and its in-brief claims)
    pv, rules = paper_values(), ("i2nac_beta_alpha_r10_e8000", "i2nac_beta_1_r10_e8000")
    assert [pv.difference(*rules, interval=False, alpha=a) for a in (0.05, 0.005)] == [
        _signed(mean[0.05]), _signed(mean[0.005])
    ]  # fmt: skip
    assert pv.difference_range(*rules, alpha_max=1e-3) == f"−{low:.2f} to −{high:.2f}"
    assert (pv.higher(*rules, alpha_max=1e-3), pv.both_survive(*rules, alpha_max=1e-3)) == (str(lower), "84")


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
