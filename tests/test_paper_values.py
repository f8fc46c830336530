"""tools/paper_values.py: the values README.md, docs/results/README.md and docs/bench/race/README.md mark, each
function against a small hand-made results folder whose values are counted by hand, and against values of the
committed results counted another way (tests/test_render_docs.py checks that every marked value is its render)."""

from __future__ import annotations

import importlib.util
import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from sb3_i2nac.sweep.stats import bootstrap_mean_interval, wilson_interval

ROOT = Path(__file__).resolve().parents[1]
MARKED = (ROOT / "README.md", ROOT / "docs" / "results" / "README.md", ROOT / "docs" / "bench" / "race" / "README.md")
HEAD_TO_HEAD = "2026-12-19_head_to_head"


def _module(name: str):
    """``tools/<name>.py`` as a module, once (as tools/render_docs.py imports tools/paper_values.py)."""
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
        sys.modules[name] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules[name])
    return sys.modules[name]


@pytest.fixture(scope="module")
def pv():
    return _module("paper_values")


def test_every_value_is_in_the_render_namespace_and_shadows_nothing(pv):
    render_docs = _module("render_docs")
    scope = render_docs.namespace()
    assert all(scope[name] is getattr(pv, name) for name in pv.__all__)
    own = set(scope) - set(pv.__all__)  # the rest are render_docs' own functions, none named as a value's
    assert own and all(getattr(render_docs, name) is scope[name] for name in own)
    assert not any(hasattr(render_docs, name) for name in pv.__all__)


def test_the_three_docs_are_rendered_and_no_value_opens_a_line():
    """Each of the three docs is a render target (so the render check covers it), and no marked value in prose
    begins a line: a line starting with ``<!--`` would open an HTML block and show its Markdown raw."""
    render_docs = _module("render_docs")
    targets = render_docs.targets()
    for doc in MARKED:
        assert doc in targets, doc
        prose = re.sub(r"```.*?```", "", doc.read_text(), flags=re.S)
        for line in prose.splitlines():
            assert not re.match(r"\s*<!--\{.+\}-->.*<!--\{\}-->", line), f"{doc.name}: {line[:80]}"


# --- a hand-made grid: five triples, two algorithms' folders, a shorter run of one, a third group -------------

#: (alpha, alpha_v, alpha_theta) -> per folder: (divergent runs, first diverged episode, quantities, final, s.d.)
GRID = {
    (0.1, 0.1, 1e-4): {"a": (2, 5, "w:2", None, None), "b": (10, 3, "v:10", None, None),
                       "short": (2, 5, "w:2", None, None)},
    (0.1, 0.01, 1e-5): {"a": (1, 500, "theta:1", None, None), "b": (0, -1, "", 0.6, 0.03),
                        "short": (0, -1, "", 0.3, 0.03)},
    (0.01, 0.1, 1e-4): {"a": (0, -1, "", 0.2, 0.01), "b": (0, -1, "", 0.4, 0.01), "short": (0, -1, "", 0.2, 0.01)},
    (0.01, 0.01, 1e-5): {"a": (0, -1, "", 0.5, 0.02), "b": (0, -1, "", 0.38, 0.02), "short": (0, -1, "", 0.5, 0.02)},
    (0.1, 0.1, 1e-5): {"a": (0, -1, "", 0.1, 0.01), "b": (0, -1, "", 0.45, 0.01), "short": (0, -1, "", 0.1, 0.01)},
}  # fmt: skip
COLUMNS = ("set,algorithm,label,critic,beta_rule,alpha,alpha_v,alpha_theta,beta,divergent,diverged_runs,"
           "first_diverged_episode,diverged_quantities,final_reward,final_reward_std")  # fmt: skip


@pytest.fixture()
def grid(pv, tmp_path, monkeypatch):
    """Folders ``a``, ``b``, ``short`` (``a`` run shorter) and ``two`` (``a`` and ``b`` in one folder) under a
    results root of their own."""
    monkeypatch.setattr(pv, "RESULTS", tmp_path)
    folders = {"a": ["a"], "b": ["b"], "short": ["short"], "two": ["a", "b"]}
    for folder, groups in folders.items():
        (tmp_path / folder).mkdir()
        lines = [COLUMNS]
        for g in groups:
            for k, (t, cells) in enumerate(GRID.items()):
                runs, first, quantities, final, sd = cells[g]
                final, sd = ("nan" if x is None else x for x in (final, sd))
                lines.append(f"{k},{g.upper()},{g},td,alpha,{t[0]},{t[1]},{t[2]},{t[0]},{runs > 0},{runs},{first},"
                             f"{quantities},{final},{sd}")  # fmt: skip
        (tmp_path / folder / "sets.csv").write_text("\n".join(lines) + "\n")
        config = {"episodes": 2000 if folder == "short" else 8000, "runs": 10, "learner": {"warmup_episodes": 100}}
        (tmp_path / folder / "manifest.json").write_text(json.dumps({"config": config}))
    return pv


def test_a_group_counted(grid):
    pv = grid
    assert (pv.sets("a"), pv.runs("a"), pv.episodes("a"), pv.episodes("short")) == ("5", "50", "8000", "2000")
    assert (pv.divergent("a"), pv.surviving("a"), pv.divergent("b")) == ("2", "3", "1")
    assert pv.rate("a") == "40.0 % [11.8, 76.9]"  # 2 of 5: Wilson (z = 1.96) 0.1176, 0.7693
    assert pv.rate("b") == "20.0 % [3.6, 62.4]"  # 1 of 5: 0.0362, 0.6245
    assert (pv.warmup_split("a"), pv.warmup_split("b")) == ("1 / 1", "1 / 0")  # (episode 5 in the warm-up, 500 not)
    assert (pv.first_quantities("a"), pv.first_quantities("b")) == ("2 / 1 / 0", "0 / 0 / 10")
    assert (pv.late_runs("a"), pv.late_runs("a", "theta"), pv.late_runs("a", "w")) == ("1", "1", "0")
    assert pv.later_diverging("short", "a") == pv.later_diverging("short", "a", "theta") == "one"  # (0.1, 0.01, 1e-5)
    assert pv.later_diverging("short", "a", "v") == "zero"
    assert (pv.best_set("a"), pv.best_set("a", "b"), pv.best_set("a", std=False)) == (
        "0.500 (0.020)",
        "0.380 (0.020)",
        "0.500",
    )  # a's best set is (0.01, 0.01, 1e-5); b's set of that triple
    assert (pv.best_triple("a"), pv.best_triple("b")) == ("(1e-2, 1e-2, 1e-5)", "(1e-1, 1e-2, 1e-5)")
    assert pv.sets("two:A") == pv.sets("two:B") == "5" and pv.best_set("two:B") == pv.best_set("b")
    with pytest.raises(ValueError, match="name one"):
        pv.group("two")  # two algorithms' sets share their triples


def test_two_groups_paired_by_triple(grid):
    pv = grid
    # where both survive, in sorted triple order: (0.01, 0.01, 1e-5) −0.12, (0.01, 0.1, 1e-4) +0.2,
    # (0.1, 0.1, 1e-5) +0.35
    diff = np.array([0.38 - 0.5, 0.4 - 0.2, 0.45 - 0.1])
    assert (pv.only_divergent("a", "b"), pv.only_divergent("b", "a"), pv.both_survive("a", "b")) == ("1", "0", "3")
    assert (pv.higher("a", "b"), pv.higher("b", "a"), pv.sign_p("a", "b")) == ("1", "2", "1")  # 2 to 1: p = 1
    low, high = bootstrap_mean_interval(diff)
    assert pv.difference("a", "b") == f"+0.143 [{low:+.3f}, {high:+.3f}]".replace("-", "−")
    assert pv.difference("two:A", "two:B") == pv.difference("a", "b")
    assert pv.difference("a", "b", interval=False, alpha=0.01) == "+0.040"  # (−0.12 + 0.2) / 2
    assert pv.difference("a", "b", interval=False, alpha_max=0.01) == "+0.040"
    assert pv.difference_range("a", "b") == "+0.04 to +0.35"  # per alpha: 0.01 +0.04, 0.1 +0.35
    assert pv.only_divergent("a", "b", within="two:A") == "1"
    assert pv.both_survive("a", "b", alpha=0.1) == "1"
    z = diff / (np.hypot([0.02, 0.01, 0.01], [0.02, 0.01, 0.01]) / np.sqrt(10))
    assert pv.standardised_sd("a", "b") == f"{z.std():.2f}"
    # the best of both-surviving triples: a (0.01, 0.01, 1e-5), (0.01, 0.1, 1e-4); b (0.1, 0.1, 1e-5), (0.01, 0.1, 1e-4)
    assert (pv.top_overlap("a", "b", k=1), pv.top_overlap("a", "b", k=2)) == ("0", "1")


def test_table1_and_paired_json(grid):
    pv = grid
    (pv.RESULTS / "a" / "table1.csv").write_text(
        "group,sets,divergent_sets,rate,rate_low,rate_high\nA,5,2,0.4,0.11762,0.76928\nB,5,1,0.2,0.03622,0.62449\n"
    )
    assert pv.table1("a", "divergent_sets", "A") == "2" and pv.table1_rate("a", "B") == "20.0 % [3.6, 62.4]"
    with pytest.raises(ValueError, match="2 rows"):
        pv.table1("a", "divergent_sets")
    pairs = [{"a": "X", "b": "Y", "b_higher": 3, "sign_test_p": 4.1e-05, "mean_b_minus_a": -0.0081,
              "mean_b_minus_a_95ci": [-0.02, 0.005]},
             {"a": "X", "b": "Z", "b_higher": 7, "sign_test_p": 0.00334, "mean_b_minus_a": 0.0444,
              "mean_b_minus_a_95ci": [0.0304, 0.0582]}]  # fmt: skip
    (pv.RESULTS / "a" / "paired.json").write_text(json.dumps({"paired": pairs}))
    assert (pv.paired("a", "b_higher", "X", "Y"), pv.paired("a", "sign_test_p", b="Y")) == ("3", "4.1e-5")
    assert pv.paired_mean("a", "X", "Y") == "−0.008 [−0.020, +0.005]"
    assert (pv.paired("a", "sign_test_p", b="Z"), pv.paired_mean("a", b="Z")) == ("0.0033", "+0.044 [+0.030, +0.058]")
    with pytest.raises(ValueError, match="2 pairs"):
        pv.paired("a", "b_higher")


# --- a hand-made race: three seeds of one contender, two of another ---------------------------------------------


def _seed(seed: int, evaluations: list[tuple[int, float, float]], eval_every: int = 50_000) -> dict:
    points = [{"steps": s, "cpu_s": c, "wall_s": c, "score": x} for s, c, x in evaluations]
    at = next((p for p in points if p["score"] >= 0.8), None)
    return {"seed": seed, "reached": at is not None, "at": at, "diverged": False, "budget": 3_000_000,
            "eval_every": eval_every, "hyperparameters": {}, "evaluations": points}  # fmt: skip


@pytest.fixture()
def race(pv, tmp_path, monkeypatch):
    monkeypatch.setattr(pv, "RACE", tmp_path)
    seeds = {
        "slow": [_seed(0, [(50_000, 10.0, 0.5), (100_000, 20.0, 0.85)]), _seed(1, [(50_000, 12.0, 0.9)]),
                 _seed(2, [(50_000, 9.0, 0.1), (100_000, 19.0, 0.2)])],
        "fast": [_seed(0, [(1_000, 2.0, 0.3), (2_000, 4.0, 0.81)], 1_000), _seed(1, [(1_000, 1.0, 0.8)], 1_000)],
    }  # fmt: skip
    for name, runs in seeds.items():
        (tmp_path / "day" / name).mkdir(parents=True)
        for run in runs:
            (tmp_path / "day" / name / f"seed_{run['seed']}.json").write_text(json.dumps(run))
    summary = {name: _module_race().summarise(runs) for name, runs in seeds.items()}
    (tmp_path / "day" / "race.json").write_text(json.dumps({"contenders": summary}))
    return pv


def _module_race():
    if "race" not in sys.modules:
        spec = importlib.util.spec_from_file_location("race", ROOT / "benchmarks" / "race.py")
        sys.modules["race"] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules["race"])
    return sys.modules["race"]


def test_race_rows_and_counts(race):
    pv = race
    low, high = wilson_interval(2, 3)
    # slow: 2 of 3 reached (100k steps 20 s, 50k steps 12 s); over all seeds the median is the reached 20 s
    assert pv.race_row("day", "slow") == f"2 / 3 [{low:.2f}, {high:.2f}] | 75,000 | 16 | 20 | 0"
    assert pv.race_row("day", "slow", range(3)) == pv.race_row("day", "slow")  # from the seed files
    assert pv.race_row("day", "slow", range(2)) == "2 / 2 [0.34, 1.00] | 75,000 | 16 | 16 | 0"
    assert pv.race_row("day", "fast") == "2 / 2 [0.34, 1.00] | 1,500 | 2.5 | 2.5 | 0"
    with pytest.raises(ValueError, match="not"):
        pv.race_row("day", "fast", range(3))
    assert (pv.race_median("day", "slow"), pv.race_median("day", "slow", "steps", "reached")) == ("20", "75,000")
    assert pv.race_ratio("day", "fast", "slow") == "0.12" and pv.race_ratio("day", "slow", "fast", digits=1) == "8.0"
    runs = ("day/slow", "day/fast")
    assert (pv.reached(*runs), pv.seeds_of(*runs), pv.reach_rate(*runs, interval=False)) == ("4", "5", "80 %")
    low, high = wilson_interval(4, 5)
    assert pv.reach_rate(*runs) == f"80 % [{round(100 * low)}, {round(100 * high)}]" == "80 % [38, 96]"
    assert pv.reach_at("day/slow", 0, "steps", 1e-6, 2) == "0.10" and pv.reach_at("day/fast", 0, "score", digits=2)
    with pytest.raises(ValueError, match="did not reach"):
        pv.reach_at("day/slow", 2, "steps")


def test_brackets_are_the_evaluations_around_the_crossing(race):
    pv = race
    b = pv.brackets("day", "slow")  # seed 0: 10 – 20 s, 50k – 100k; seed 1: 0 – 12 s, 0 – 50k; seed 2: inf
    assert (b["cpu_s"], b["steps"], b["eval_every"], b["seeds"]) == ((10.0, 20.0), (50_000, 100_000), 50_000, 3)
    assert pv.bracket_row("day", "slow") == "50,000 | 10.0 – 20.0 | 50,000 – 100,000"
    assert pv.bracket_row("day", "fast") == "1,000 | 1.00 – 2.50 | 500 – 1,500"  # below 10 s: 2 decimals
    ratios = [pv.bracket_ratio("day", "fast", "slow", end) for end in ("low", "high", "upper")]
    assert ratios == ["0.05", "0.25", "0.12"]  # 1 / 20, 2.5 / 10, 2.5 / 20
    run = json.loads((pv.RACE / "day" / "slow" / "seed_0.json").read_text())
    run["at"] = run["evaluations"][0]  # a reaching evaluation below 0.8
    (pv.RACE / "day" / "slow" / "seed_0.json").write_text(json.dumps(run))
    pv._json.cache_clear()
    with pytest.raises(ValueError, match="not the first"):
        pv.brackets("day", "slow")
    pv._json.cache_clear()


# --- the committed results, counted another way ------------------------------------------------------------------


def test_the_committed_race_counted_from_its_seed_files(pv):
    """The README's seed 0 and reach count of the recommended setting, counted from the seed files; each
    head-to-head row of race.json is its seed files' summary; the reach counts over 40 runs the docs quote."""
    folder = pv.RACE / HEAD_TO_HEAD / "i2nac_recommended_vec"
    runs = [json.loads((folder / f"seed_{k}.json").read_text()) for k in range(10)]
    assert (runs[0]["at"]["steps"], round(runs[0]["at"]["score"], 2)) == (1_300_000, 0.94)
    run = f"{HEAD_TO_HEAD}/i2nac_recommended_vec"
    assert (pv.reach_at(run, 0, "steps", 1e-6, 1), pv.reach_at(run, 0, "score", digits=2)) == ("1.3", "0.94")
    assert pv.reached(run) == str(sum(r["reached"] and r["at"]["steps"] <= 3_000_000 for r in runs)) == "9"
    for name in ("ppo_default", "ppo_zoo", "sac_zoo_1k", "i2nac_recommended_vec", "i2nac_recommended_engine"):
        assert pv.race_row(HEAD_TO_HEAD, name) == pv.race_row(HEAD_TO_HEAD, name, range(10)), name
    ramp = ("i2nac_recommended_vec", "i2nac_recommended_engine", "engine_seeds_10_29/i2nac_recommended_engine")
    assert (pv.reached(*ramp), pv.seeds_of(*ramp), pv.reach_rate(*ramp)) == ("36", "40", "90 % [77, 96]")
    constant = ("i2nac_constant", "i2nac_constant_engine", "engine_seeds_10_29/i2nac_constant_engine")
    assert (pv.reached(*constant), pv.reach_rate(*constant, interval=False)) == ("30", "75 %")


def test_the_guides_benchmark_files(pv):
    """The defaults' level after 300k steps (train −0.076, evaluation −0.067 per step) and the speed of I2NAC."""
    learning = json.loads((pv.BENCH / "learning_defaults_2026-12-16.json").read_text())
    assert learning["steps"] == 300_000 and pv.learning_steps("learning_defaults_2026-12-16.json") == "300k"
    values = [pv.learning("learning_defaults_2026-12-16.json", "i2nac", key, 3)
              for key in ("train_reward_per_step", "eval_reward_per_step")]  # fmt: skip
    assert values == ["−0.076", "−0.067"] and pv.learning("learning_defaults_2026-12-16.json", "i2nac") == "−0.07"
    speed = json.loads((pv.BENCH / "speed_paper_2026-12-16.json").read_text())["algorithms"]["i2nac"]
    assert pv.speed("speed_paper_2026-12-16.json", "i2nac") == f"{round(speed['steps_per_s_median'], -2):,.0f}"
    assert pv.speed_minutes("speed_paper_2026-12-16.json", "i2nac", 3_000_000) == (
        f"{3e6 / speed['steps_per_s_median'] / 60:.1f}"
    )
