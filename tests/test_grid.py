"""Grid files: the paper's grids, validation, overrides, shards, slices, and the runs' random streams."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import TINY, tiny

from sb3_i2nac.sweep.cli import main as cli_main
from sb3_i2nac.sweep.engine import CRITICS, learner_key
from sb3_i2nac.sweep.grid import GridError, load_grid, parse_grid
from sb3_i2nac.sweep.rows import algorithm_labels
from sb3_i2nac.sweep.shard import population_for, run_shard
from sb3_i2nac.sweep.store import load_results


def test_paper_grid_file():
    grid = load_grid(Path(__file__).resolve().parents[1] / "grids" / "paper_grid.yml")
    assert grid.runs == 10 and grid.num_runs == 17_150
    ntd = [s for s in grid.sets if s.algorithm == "NTD"]
    i2nac = [s for s in grid.sets if s.algorithm == "I2NAC"]
    assert len(ntd) == 343 and len(i2nac) == 1372 and all(s.beta == 0 for s in ntd)
    assert {s.beta_rule for s in i2nac} == {"alpha", "2alpha", "10alpha", "1"}
    assert all(
        s.beta == pytest.approx({"alpha": 1, "2alpha": 2, "10alpha": 10}[s.beta_rule] * s.alpha)
        for s in i2nac
        if s.beta_rule != "1"
    )
    assert {s.alpha_theta for s in grid.sets} == {1e-4, 5e-5, 1e-5, 5e-6, 1e-6, 5e-7, 1e-7}
    spec = grid.learner_spec()
    assert (spec.gamma, spec.trace_lambda, spec.warmup_episodes, spec.fourier_order) == (0.98, 0.9, 100, 7)


def test_paper_grid_implicit_critic_file():
    root = Path(__file__).resolve().parents[1]
    grid = load_grid(root / "grids" / "paper_grid_implicit_critic.yml")
    paper = load_grid(root / "grids" / "paper_grid.yml")
    assert grid.runs == 10 and grid.num_runs == 34_300 and grid.learner_spec() == paper.learner_spec()
    per_algorithm: dict[str, list] = {}
    for s in grid.sets:
        per_algorithm.setdefault(s.algorithm, []).append(s)
    assert {name: len(sets) for name, sets in per_algorithm.items()} == {
        "NTD": 343,
        "I2NAC": 1372,
        "NTD_implicit": 343,
        "I2NAC_implicit": 1372,
    }
    assert {s.critic for s in per_algorithm["NTD"] + per_algorithm["I2NAC"]} == {"td"}
    assert {s.critic for s in per_algorithm["NTD_implicit"] + per_algorithm["I2NAC_implicit"]} == {"implicit"}
    assert all(s.beta == 0 for s in per_algorithm["NTD_implicit"])
    assert {s.beta_rule for s in per_algorithm["I2NAC_implicit"]} == {"alpha", "2alpha", "10alpha", "1"}
    # the implicit algorithms are the paper's sets, critic aside
    strip = lambda s: (s.beta_rule, s.alpha, s.alpha_v, s.alpha_theta, s.beta)  # noqa: E731
    assert [strip(s) for s in per_algorithm["I2NAC_implicit"]] == [strip(s) for s in per_algorithm["I2NAC"]]
    assert algorithm_labels(grid) == {
        "NTD": "NTD",
        "I2NAC": "I2NAC",
        "NTD_implicit": "NTD+implicit critic",
        "I2NAC_implicit": "I2NAC+implicit critic",
    }
    codes = grid.hyperparameters(np.array([0, 17_149, 17_150, 34_299]))["critic"]
    assert codes.tolist() == [0, 0, CRITICS.index("implicit"), CRITICS.index("implicit")]


def test_grid_fingerprints_do_not_change_without_critic():
    """Stored results are keyed by fingerprint: files that do not mention critic keep theirs."""
    root = Path(__file__).resolve().parents[1]
    paper = root / "grids" / "paper_grid.yml"
    # the stored runs of the paper grid, remade from today's file with the overrides they were run with
    overrides = {"quick_r1_e150": dict(episodes=150, runs=1), "slice_beta_alpha_r10_e150": dict(episodes=150)}
    overrides["slice_beta_alpha_r10_e150"]["beta_rules"] = ["alpha"]
    for folder, kwargs in overrides.items():
        manifest = json.loads((root / "docs" / "results" / "torch_engine" / folder / "manifest.json").read_text())
        assert parse_grid(manifest["config"]).fingerprint() == manifest["fingerprint"], folder
        assert load_grid(paper, **kwargs).fingerprint() == manifest["fingerprint"], folder
    # the critic's default spelled out is another file, hence another fingerprint
    config = yaml.safe_load(yaml.safe_dump(TINY))
    config["algorithms"]["NTD"]["critic"] = "td"
    assert parse_grid(config).fingerprint() != parse_grid(TINY).fingerprint()
    assert [s.critic for s in parse_grid(config).sets] == [s.critic for s in parse_grid(TINY).sets]


@pytest.mark.parametrize(
    "mutate, key",
    [
        (lambda c: c.update(bogus=1), "bogus"),
        (lambda c: c["algorithms"]["NTD"].update(gamma=0.9), "gamma"),
        (lambda c: c["learner"].update(lamda=0.9), "lamda"),
        (lambda c: c["algorithms"]["NTD"].update(alpha=[]), "algorithms.NTD.alpha"),
        (lambda c: c["algorithms"]["NTD"].update(alpha_v=[-1e-3]), "algorithms.NTD.alpha_v"),
        (lambda c: c["algorithms"]["I2NAC"].update(beta=["halfalpha"]), "algorithms.I2NAC.beta"),
        (lambda c: c.update(algorithms={}), "algorithms"),
        (lambda c: c.update(runs=0), "runs"),
        (lambda c: c.pop("episodes"), "episodes"),
        (lambda c: c["learner"].update(gamma=1.5), "learner.gamma"),
        (lambda c: c["learner"].update(policy_step="adam"), "learner.policy_step"),
        (lambda c: c["learner"].update(fisher_rate=0), "learner.fisher_rate"),
        (lambda c: c["learner"].update(alpha_theta_growth=4), "alpha_theta_growth=4 needs growth_episodes >= 1"),
        (lambda c: c["learner"].update(alpha_theta_growth=-1, growth_episodes=5), "learner.alpha_theta_growth"),
        (lambda c: c["algorithms"]["NTD"].update(critic="lstd"), "algorithms.NTD.critic"),
        (lambda c: c["algorithms"]["I2NAC"].update(critic=["implicit"]), "algorithms.I2NAC.critic"),
        (lambda c: c["learner"].update(dtype="float32"), "dtype"),  # a key the learner section does not know
        (lambda c: c["learner"].update(policy_kwargs={"init_scale": -1}), "learner.policy_kwargs: init_scale"),
        (lambda c: c["learner"].update(policy_kwargs={"sigma_0": 0.1}), "sigma_0"),
    ],
)
def test_bad_grid_fails_before_compute(mutate, key):
    config = yaml.safe_load(yaml.safe_dump(TINY))
    mutate(config)
    with pytest.raises(GridError, match=key.replace(".", r"\.")):
        parse_grid(config)


def test_learner_overrides_reach_the_settings_and_the_fingerprint(tmp_path):
    """--learner KEY=VALUE (parse_grid's ``learner``): a setting or one policy keyword, validated like the file."""
    base = parse_grid(TINY)
    grid = parse_grid(TINY, learner={"policy_kwargs.init_scale": 3.0, "gamma": 0.9})
    assert grid.config["learner"] == {**TINY["learner"], "gamma": 0.9, "policy_kwargs": {"init_scale": 3.0}}
    assert grid.learner_spec().policy_kwargs == {"init_scale": 3.0} and grid.fingerprint() != base.fingerprint()
    assert TINY["learner"] == {"warmup_episodes": 1, "episode_steps": 50}  # the caller's mapping is not changed
    scaled = population_for(grid, np.arange(2))
    plain = population_for(parse_grid(TINY, learner={"gamma": 0.9}), np.arange(2))
    out = plain.policy.layout.sizes[-1] * (plain.policy.layout.sizes[-2] + 1)  # the output layer's parameters
    np.testing.assert_allclose(scaled.theta[:, -out:], 30 * plain.theta[:, -out:], rtol=1e-12)  # 3 vs 0.1
    np.testing.assert_array_equal(scaled.theta[:, :-out], plain.theta[:, :-out])
    with pytest.raises(GridError, match="only policy_kwargs.<name> takes a dotted key"):
        parse_grid(TINY, learner={"env.mass": 2})
    with pytest.raises(GridError, match=r"learner\.gamma"):
        parse_grid(TINY, learner={"gamma": 2})
    path = tmp_path / "tiny.yml"
    path.write_text(yaml.safe_dump(TINY, sort_keys=False))
    with pytest.raises(SystemExit):
        cli_main(["run", str(path), "--out", str(tmp_path / "o"), "--learner", "gamma"])
    assert cli_main(["run", str(path), "--out", str(tmp_path / "o"), "--no-progress", "--episodes", "1",
                     "--learner", "policy_kwargs.init_scale=3"]) == 0  # fmt: skip
    assert load_results(tmp_path / "o")["config"]["learner"]["policy_kwargs"] == {"init_scale": 3}


def test_seed_override_draws_other_runs_of_the_same_grid(tmp_path):
    """--seed (parse_grid's ``seed``): every run's stream key changes with the root, so θ0 and the rewards do;
    the sets, their order and the rest of the config stay the file's."""
    base = parse_grid(TINY)
    other = parse_grid(TINY, seed=7)
    assert other.seed == 7 != base.seed == TINY["seed"] == parse_grid(TINY, seed=None).seed
    assert other.sets == base.sets and other.fingerprint() != base.fingerprint()
    assert {**other.config, "seed": base.seed} == base.config
    assert not set(other.run_keys(np.arange(base.num_runs))) & set(base.run_keys(np.arange(base.num_runs)))
    assert not np.array_equal(population_for(other, np.arange(2)).theta, population_for(base, np.arange(2)).theta)
    with pytest.raises(GridError, match="seed: expected an int"):
        parse_grid(TINY, seed=1.5)
    path = tmp_path / "tiny.yml"
    path.write_text(yaml.safe_dump(TINY, sort_keys=False))
    assert cli_main(["run", str(path), "--out", str(tmp_path / "o"), "--no-progress", "--seed", "7"]) == 0
    stored = load_results(tmp_path / "o")
    assert stored["config"]["seed"] == 7
    first = run_shard(other, 0)
    rows = [list(stored["runs"]).index(run) for run in first["runs"]]
    np.testing.assert_array_equal(stored["rewards"][rows], first["rewards"])  # the store holds --seed 7's runs
    with pytest.raises(SystemExit):
        cli_main(["run", str(path), "--out", str(tmp_path / "p"), "--seed", "one"])


def _results_by_run(grid) -> dict[tuple, tuple[np.ndarray, int, int]]:
    """Every run of the grid (all shards), keyed by its set and repetition: (rewards, diverged episode and
    quantity)."""
    out = {}
    for shard in range(grid.num_shards):
        result = run_shard(grid, shard)
        for row, run in enumerate(result["runs"]):
            key = (grid.sets[run // grid.runs], int(run) % grid.runs)
            out[key] = (result["rewards"][row], result["diverged_episode"][row], result["diverged_quantity"][row])
    assert len(out) == grid.num_runs
    return out


def _assert_same_runs(a: dict, b: dict) -> None:
    for key, (rewards, episode, quantity) in b.items():
        np.testing.assert_array_equal(rewards, a[key][0], err_msg=str(key))
        assert (episode, quantity) == a[key][1:], key


def test_shards_depend_on_the_file_only():
    grid = parse_grid(TINY)
    assert grid.num_runs == 12 and grid.num_shards == 3
    assert [len(grid.shard_runs(i)) for i in range(3)] == [5, 5, 2]
    a, b = run_shard(grid, 1), run_shard(parse_grid(TINY), 1)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    # --shard-size: other shards, hence another grid (fingerprint), and the same validation as the file's key
    one_shard = parse_grid(TINY, shard_size=12)
    assert one_shard.num_shards == 1 and one_shard.fingerprint() != grid.fingerprint()
    with pytest.raises(GridError, match="shard_size"):
        parse_grid(TINY, shard_size=0)


def test_run_keys_depend_on_seed_step_sizes_and_repetition_only():
    grid = parse_grid(TINY)
    runs = np.arange(grid.num_runs)
    keys = grid.run_keys(runs)
    assert keys.dtype == np.uint64 and keys.shape == (12,)
    np.testing.assert_array_equal(keys, parse_grid(TINY, shard_size=3).run_keys(runs))  # not the shard
    by_run = {}
    for run, key in zip(runs, keys.tolist(), strict=True):
        s = grid.sets[run // grid.runs]
        by_run.setdefault((s.alpha, s.alpha_v, s.alpha_theta, int(run) % grid.runs), set()).add(key)
        assert key == learner_key(grid.seed, s.alpha, s.alpha_v, s.alpha_theta, int(run) % grid.runs)
    # two step-size triples x two repetitions: one key each, shared by NTD and both beta rules of I2NAC
    assert len(by_run) == 4 and all(len(k) == 1 for k in by_run.values())
    assert len({k for ks in by_run.values() for k in ks}) == 4
    assert not set(parse_grid(tiny(seed=2)).run_keys(runs).tolist()) & set(keys.tolist())  # another seed


def test_results_do_not_depend_on_the_shard_size():
    """The same runs cut into shards of 5 (TINY's) and of 3: identical results per run."""
    five = parse_grid(TINY)
    three = parse_grid(TINY, shard_size=3)
    assert (five.num_shards, three.num_shards) == (3, 4)
    a, b = _results_by_run(five), _results_by_run(three)
    assert any(episode >= 0 for _, episode, _ in a.values())  # divergence within shards of both sizes
    _assert_same_runs(a, b)


@pytest.mark.parametrize(
    "selection", [dict(beta_rules=["alpha"]), dict(algorithms=["I2NAC"]), dict(step_sizes={"alpha": [1e-2]})]
)
def test_a_slice_runs_as_in_the_whole_grid(selection):
    """A slice of the grid (--beta-rules, --algorithms, --step-sizes): its runs are the whole grid's same runs,
    bit for bit."""
    whole, part = parse_grid(TINY), parse_grid(TINY, **selection)
    assert part.num_runs < whole.num_runs
    if "algorithms" in selection:
        assert {s.algorithm for s in part.sets} == {"I2NAC"}
    elif "beta_rules" in selection:
        assert {s.beta_rule for s in part.sets} == {"0", "alpha"}
    else:
        assert [(s.algorithm, s.beta_rule, s.alpha) for s in part.sets] == [
            ("NTD", "0", 1e-2), ("I2NAC", "alpha", 1e-2), ("I2NAC", "1", 1e-2)
        ]  # fmt: skip
    a, b = _results_by_run(whole), _results_by_run(part)
    assert set(b) < set(a)
    _assert_same_runs(a, b)


def test_a_union_of_products_runs_as_the_same_sets_of_the_whole_grid():
    """An algorithm given as a list of step-size products (a horizon check of chosen sets): its sets are the
    union, in the listed order, and each run equals the same run of the whole grid; a set listed twice, mixed
    critics or a non-mapping entry are refused."""
    union = tiny(algorithms={
        "NTD": [{"alpha": [1e-2], "alpha_v": [1e-3], "alpha_theta": [1e-3]}],
        "I2NAC": [
            {"alpha": [1e-2], "alpha_v": [1e-3], "alpha_theta": [1e-3], "beta": [1]},
            {"alpha": [1.0], "alpha_v": [1e-3], "alpha_theta": [1e-3], "beta": ["alpha"]},
        ],
    })  # fmt: skip
    part, whole = parse_grid(union), parse_grid(TINY)
    assert [(s.algorithm, s.alpha, s.beta_rule) for s in part.sets] == [
        ("NTD", 1e-2, "0"), ("I2NAC", 1e-2, "1"), ("I2NAC", 1.0, "alpha")
    ]  # fmt: skip
    assert len(parse_grid(union, beta_rules=["alpha"]).sets) == 2  # NTD and the entry that has the rule
    a, b = _results_by_run(whole), _results_by_run(part)
    assert set(b) < set(a)
    _assert_same_runs(a, b)
    twice = copy.deepcopy(union)
    twice["algorithms"]["I2NAC"].append({"alpha": [1e-2, 1e-3], "alpha_v": [1e-3], "alpha_theta": [1e-3], "beta": [1]})
    with pytest.raises(GridError, match=r"algorithms.I2NAC: the set \(beta 1, .* 0.01, 0.001, 0.001\) is listed twice"):
        parse_grid(twice)
    mixed = copy.deepcopy(union)
    mixed["algorithms"]["I2NAC"][1]["critic"] = "implicit"
    with pytest.raises(GridError, match=r"different critics \['implicit', 'td'\]"):
        parse_grid(mixed)
    bad = copy.deepcopy(union)
    bad["algorithms"]["I2NAC"][1] = [1e-3]
    with pytest.raises(GridError, match=r"algorithms.I2NAC\[1\]: expected a mapping"):
        parse_grid(bad)


def test_algorithms_of_one_step_size_triple_share_theta0_and_noise():
    """Common random numbers: NTD and I2NAC at the same (alpha, alpha_v, alpha_theta) and repetition start from
    the same theta0 and see the same episode starts and noise, so with theta frozen (warm-up) their rewards are
    identical; once the policy learns, the NPG estimates (eq. 6 vs eq. 9) make them differ."""
    config = tiny(episodes=4, runs=2, shard_size=4, learner={"warmup_episodes": 2, "episode_steps": 100})
    config["algorithms"] = {
        "NTD": {"alpha": [1e-2], "alpha_v": [1e-3], "alpha_theta": [1e-2]},
        "I2NAC": {"alpha": [1e-2], "alpha_v": [1e-3], "alpha_theta": [1e-2], "beta": [1]},
    }
    grid = parse_grid(config)
    assert [s.algorithm for s in grid.sets] == ["NTD", "I2NAC"] and grid.num_shards == 1
    ntd, i2nac = population_for(grid, np.array([0, 1])), population_for(grid, np.array([2, 3]))
    np.testing.assert_array_equal(ntd.keys, i2nac.keys)
    np.testing.assert_array_equal(ntd.theta, i2nac.theta)
    assert not np.array_equal(ntd.theta[0], ntd.theta[1])  # the repetitions differ
    rewards = run_shard(grid, 0)["rewards"]
    assert np.isfinite(rewards).all()
    np.testing.assert_array_equal(rewards[:2, :2], rewards[2:, :2])  # warm-up: the same trajectories
    assert not (rewards[:2, 2:] == rewards[2:, 2:]).any()  # learning: other policies, other rewards
    assert not np.array_equal(rewards[0], rewards[1])


def test_beta_rule_slice():
    grid = load_grid(Path(__file__).resolve().parents[1] / "grids" / "paper_grid.yml", beta_rules=["alpha"])
    assert len(grid.sets) == 343 + 343 and {s.beta_rule for s in grid.sets if s.algorithm == "I2NAC"} == {"alpha"}
    with pytest.raises(GridError, match="3alpha"):
        parse_grid(TINY, beta_rules=["3alpha"])


def test_step_size_parts_of_the_paper_grid():
    """--step-sizes cuts every entry's list to the kept values, in the file's order: the parts of a grid too long
    for one session are disjoint and together its whole grid; unknown keys, values no list holds, an algorithm
    left with no set and unreadable values are refused, naming them."""
    path = Path(__file__).resolve().parents[1] / "grids" / "paper_grid_implicit_critic.yml"
    whole = load_grid(path, algorithms=["I2NAC_implicit"], beta_rules=["alpha"])
    thetas = sorted({s.alpha_theta for s in whole.sets}, reverse=True)
    first = load_grid(path, algorithms=["I2NAC_implicit"], beta_rules=["alpha"], step_sizes={"alpha_theta": thetas[:4]})
    last = load_grid(path, algorithms=["I2NAC_implicit"], beta_rules=["alpha"], step_sizes={"alpha_theta": thetas[4:]})
    assert (len(whole.sets), len(first.sets), len(last.sets)) == (343, 196, 147)
    key = lambda s: (s.alpha, s.alpha_v, s.alpha_theta)  # noqa: E731
    assert not {key(s) for s in first.sets} & {key(s) for s in last.sets}
    assert sorted(map(key, first.sets + last.sets)) == sorted(map(key, whole.sets))
    assert [key(s) for s in first.sets] == [key(s) for s in whole.sets if s.alpha_theta in thetas[:4]]  # file order
    assert first.fingerprint() != whole.fingerprint() != last.fingerprint()
    one = parse_grid(TINY, step_sizes={"alpha": 0.01, "alpha_v": [1e-3]})  # a bare number is a one-value list
    assert {s.alpha for s in one.sets} == {1e-2} and len(one.sets) == 3
    with pytest.raises(GridError, match=r"unknown step size 'beta'"):
        parse_grid(TINY, step_sizes={"beta": [1]})
    with pytest.raises(GridError, match=r"--step-sizes alpha: alpha=\[0.5\] not in any algorithm's alpha list"):
        parse_grid(TINY, step_sizes={"alpha": [1e-2, 0.5]})
    with pytest.raises(GridError, match=r"--step-sizes alpha_v: step sizes must be finite and > 0"):
        parse_grid(TINY, step_sizes={"alpha_v": [-1]})
    lopsided = tiny()
    lopsided["algorithms"]["NTD"]["alpha"] = [1.0]
    with pytest.raises(GridError, match=r"algorithms.NTD: no set has the kept step sizes alpha=\[0.01\]"):
        parse_grid(lopsided, step_sizes={"alpha": [1e-2]})
    assert len(parse_grid(lopsided, step_sizes={"alpha": [1e-2]}, algorithms=["I2NAC"]).sets) == 2
    cli = [sys.executable, "-m", "sb3_i2nac.sweep.cli", "run", str(path), "--out", "unused", "--step-sizes"]
    out = subprocess.run([*cli, "alpha=[1e-9]"], capture_output=True, text=True)
    assert out.returncode == 2 and "--step-sizes alpha: alpha=[1e-09] not in any" in out.stderr
    out = subprocess.run([*cli, "alpha"], capture_output=True, text=True)
    assert out.returncode == 2 and "--step-sizes: expected KEY=VALUE, got 'alpha'" in out.stderr


def test_algorithm_selection():
    path = Path(__file__).resolve().parents[1] / "grids" / "paper_grid_implicit_critic.yml"
    grid = load_grid(path, algorithms=["I2NAC_implicit", "NTD_implicit"], beta_rules=["alpha"])
    assert [s.algorithm for s in grid.sets] == ["NTD_implicit"] * 343 + ["I2NAC_implicit"] * 343  # file order
    assert {s.critic for s in grid.sets} == {"implicit"} and {s.beta_rule for s in grid.sets[343:]} == {"alpha"}
    assert grid.fingerprint() != load_grid(path, beta_rules=["alpha"]).fingerprint()
    with pytest.raises(GridError, match="'INAC'"):
        parse_grid(TINY, algorithms=["INAC"])
    out = subprocess.run(
        [sys.executable, "-m", "sb3_i2nac.sweep.cli", "run", str(path), "--out", "unused", "--algorithms", "NAC"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2 and "--algorithms: ['NAC'] not in" in out.stderr


@pytest.mark.parametrize(
    "beta, message",
    [
        (["-2alpha"], r"the beta rule '-2alpha' needs a finite c > 0"),  # beta < 0
        (["1e999alpha"], r"the beta rule '1e999alpha' needs a finite c > 0"),  # beta = inf
        (["0alpha"], r"the beta rule '0alpha' needs a finite c > 0"),  # beta = 0 reported as I2NAC
        ([0], r"I2NAC's beta must be > 0, got 0"),
        ([-1], r"must be a finite number >= 0, got -1"),
        ([".inf"], r"must be a finite number >= 0"),
        (["alpha", "1alpha"], r"'alpha' and '1alpha' are the same beta rule"),  # the same sets twice
        (["2alpha", " 2 alpha"], r"'2alpha' and ' 2 alpha' are the same beta rule"),
        ([1, 1.0], r"1 and 1.0 are the same beta rule"),
        ([True], r"expected a number or a '<c>alpha' rule, got True"),  # YAML's true is not 1
        (["1e300alpha"], r"the rule '1e300alpha' gives beta = inf at alpha = 1e\+10"),
    ],
)
def test_bad_beta_rules_fail_before_compute(beta, message):
    """Finding 4: beta rules held to beta's range (finite, > 0 for I2NAC), no rule twice in any spelling, no
    booleans; the message names the key."""
    config = tiny()
    config["algorithms"]["I2NAC"]["beta"] = beta
    if beta == ["1e300alpha"]:
        config["algorithms"]["I2NAC"]["alpha"] = [1e10]  # finite c, but beta = c alpha overflows
    if beta == [".inf"]:
        config = yaml.safe_load(yaml.safe_dump(config).replace("'.inf'", ".inf"))  # YAML's infinity, a float
    with pytest.raises(GridError, match=r"algorithms\.I2NAC\.beta.*" + message):
        parse_grid(config)


def test_booleans_and_respelled_rules_are_refused_across_entries(tmp_path, capsys):
    """A step size ``true`` is no 1; a set listed in two entries under two spellings of one rule is listed
    twice; the CLI says so in one line naming the key, before anything is computed."""
    config = tiny()
    config["algorithms"]["NTD"]["alpha"] = [True]
    with pytest.raises(GridError, match=r"algorithms\.NTD\.alpha: expected a number, got True"):
        parse_grid(config)
    twice = tiny()
    entry = {"alpha": [1e-2], "alpha_v": [1e-3], "alpha_theta": [1e-3]}
    twice["algorithms"]["I2NAC"] = [{**entry, "beta": ["alpha"]}, {**entry, "beta": ["1alpha"]}]
    with pytest.raises(GridError, match=r"algorithms\.I2NAC: the set \(beta alpha = 1alpha, .*\) is listed twice"):
        parse_grid(twice)
    assert (
        len(parse_grid({**twice, "algorithms": {"I2NAC": [{**entry, "beta": ["alpha"]}, {**entry, "beta": [1]}]}}).sets)
        == 2
    )
    bad = tiny()
    bad["algorithms"]["I2NAC"]["beta"] = ["-2alpha"]
    path = tmp_path / "bad.yml"
    path.write_text(yaml.safe_dump(bad))
    assert cli_main(["run", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "algorithms.I2NAC.beta: the beta rule '-2alpha'" in err[0]
    assert not (tmp_path / "o").exists()
