"""``i2nac-sweep compare``: Table 1 and paired comparisons across stores, from their sets.csv alone."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
from conftest import TINY

from sb3_i2nac.sweep.cli import main as cli_main
from sb3_i2nac.sweep.compare import comparison_pairs, load_stores, write_comparison
from sb3_i2nac.sweep.executors import run_grid
from sb3_i2nac.sweep.grid import parse_grid
from sb3_i2nac.sweep.report import write_report
from sb3_i2nac.sweep.rows import read_sets_csv
from sb3_i2nac.sweep.stats import sign_test_p
from sb3_i2nac.sweep.store import load_results
from sb3_i2nac.sweep.tensorboard_runs import write_tensorboard

# NTD and I2NAC (two beta rules) at three alphas, one of which (1.0) makes NTD diverge at once
CONFIG = copy.deepcopy(TINY)
CONFIG["episodes"], CONFIG["runs"] = 4, 2
for spec in CONFIG["algorithms"].values():
    spec["alpha"], spec["alpha_v"] = [1.0, 1e-2, 1e-3], [1e-3, 1e-2]


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    """The whole grid in one store, the same grid as two slices (NTD; I2NAC) in two, and as two step-size
    parts (alpha = 1; alpha = 1e-2, 1e-3) in two more."""
    root = tmp_path_factory.mktemp("compare")
    for name, keep, step_sizes in (
        ("whole", None, None),
        ("ntd", ["NTD"], None),
        ("i2nac", ["I2NAC"], None),
        ("alpha_1", None, {"alpha": [1.0]}),
        ("alpha_small", None, {"alpha": [1e-2, 1e-3]}),
    ):
        run_grid(parse_grid(CONFIG, algorithms=keep, step_sizes=step_sizes), root / name, progress=False)
        write_report(root / name)
    return root


def test_slices_compared_equal_the_whole_store(stores, tmp_path):
    whole = write_comparison([stores / "whole"], tmp_path / "a")
    sliced = write_comparison([stores / "ntd", stores / "i2nac"], tmp_path / "b")
    assert whole["table1"] == sliced["table1"]
    assert whole["paired"] == sliced["paired"]
    names = {Path(p).name for p in sliced["figures"]}
    assert {"heatmap_NTD.png", "heatmaps.png"} <= names
    assert len(names) == sum("(all beta)" not in t["group"] for t in sliced["table1"]) + 1  # a map per group
    assert all(Path(p).stat().st_size > 0 for p in sliced["figures"])
    assert json.loads((tmp_path / "b" / "paired.json").read_text())["paired"] == sliced["paired"]


def test_step_size_parts_compared_equal_the_whole_store(stores, tmp_path):
    """A grid run as two --step-sizes parts (one store each): compare joins each group's rows from both, and
    Table 1, the paired comparisons and the learning speeds equal the whole store's."""
    whole = write_comparison([stores / "whole"], tmp_path / "a")
    parts = write_comparison([stores / "alpha_1", stores / "alpha_small"], tmp_path / "b")
    assert len(load_stores([stores / "alpha_1"])[0]) < len(load_stores([stores / "alpha_small"])[0])
    assert whole["table1"] == parts["table1"]
    assert whole["paired"] == parts["paired"]
    assert whole["learning_speed"] == parts["learning_speed"]
    assert [t["sets"] for t in parts["table1"]] == [t["sets"] for t in whole["table1"]]
    assert all(t["divergent_sets"] >= 1 for t in parts["table1"] if t["group"] == "NTD")  # NTD at alpha = 1


def test_step_size_parts_reported_as_one_equal_the_whole_store(stores, tmp_path):
    """``report PART PART --out``: the parts' sets as one grid. Table 1, the breakdowns, the best sets and every
    set's row (all but its number) equal the whole store's report; the set numbers are the joined grid's
    (manifest.json), compare reads the folder as it reads the whole store's, and it is not a store."""
    whole = write_report(stores / "whole")
    parts = [stores / "alpha_1", stores / "alpha_small"]
    joined = write_report(parts, tmp_path / "joined")
    assert joined["table"] == whole["table"] and joined["breakdown"] == whole["breakdown"]
    assert joined["best"] == whole["best"] and joined["by_step_size"] == whole["by_step_size"]
    key = lambda r: (r["algorithm"], r["beta_rule"], r["alpha"], r["alpha_v"], r["alpha_theta"])  # noqa: E731
    rows = {name: read_sets_csv(folder / "sets.csv") for name, folder in (("whole", stores / "whole"),
                                                                       ("joined", tmp_path / "joined"))}  # fmt: skip
    assert len(rows["joined"]) == len(rows["whole"]) == len(parse_grid(CONFIG).sets)
    strip = lambda r: {k: v for k, v in r.items() if k not in ("set", "final_reward", "final_reward_std")}  # noqa: E731
    by_key = {key(r): r for r in rows["whole"]}
    for r in rows["joined"]:
        w = by_key[key(r)]
        assert strip(r) == strip(w) and str(r["final_reward"]) == str(w["final_reward"]), key(r)
    manifest = json.loads((tmp_path / "joined" / "manifest.json").read_text())
    assert [p["store"] for p in manifest["parts"]] == [str(p) for p in parts]
    grid = parse_grid(manifest["config"])
    assert [r["set"] for r in rows["joined"]] == list(range(len(grid.sets)))
    assert all(key(r) == key(vars(grid.sets[r["set"]])) for r in rows["joined"])
    assert rows["joined"][0]["alpha"] == 1.0  # the first part's sets first
    assert "Reported from 2 stores" in (tmp_path / "joined" / "table1.md").read_text()
    a, b = write_comparison([stores / "whole"], tmp_path / "a"), write_comparison([tmp_path / "joined"], tmp_path / "b")
    assert a["table1"] == b["table1"] and a["paired"] == b["paired"]
    with pytest.raises(FileNotFoundError, match="is a report over the stores .*alpha_1.*, not a store"):
        load_results(tmp_path / "joined")
    swapped = write_report(parts[::-1], tmp_path / "swapped")
    assert swapped["table"] == whole["table"]
    assert read_sets_csv(tmp_path / "swapped" / "sets.csv")[0]["alpha"] == 1e-2
    assert write_tensorboard(parts, tmp_path / "tb", every=2) == len(rows["whole"])


def test_a_report_over_stores_that_are_not_parts_of_one_grid_is_refused(stores, tmp_path):
    twice = r"the set 'NTD' \(alpha, alpha_v, alpha_theta = 0.001, 0.001, 0.001\) is also in"
    with pytest.raises(ValueError, match=twice):
        write_report([stores / "ntd", stores / "whole"], tmp_path / "x")
    with pytest.raises(ValueError, match="a report over 2 stores needs an out folder"):
        write_report([stores / "ntd", stores / "i2nac"])
    with pytest.raises(ValueError, match="is a results store; write a report of other stores elsewhere"):
        write_report([stores / "ntd", stores / "i2nac"], stores / "whole")
    with pytest.raises(SystemExit) as usage:
        cli_main(["report", str(stores / "ntd"), str(stores / "i2nac")])
    assert usage.value.code == 2
    assert cli_main(["report", str(stores / "ntd"), str(stores / "whole"), "--out", str(tmp_path / "y")]) == 2
    assert not (tmp_path / "y").exists()
    assert cli_main(["report", str(stores / "ntd"), str(stores / "i2nac"), "--out", str(tmp_path / "z")]) == 0
    assert len(read_sets_csv(tmp_path / "z" / "sets.csv")) == len(read_sets_csv(stores / "whole" / "sets.csv"))


def test_paired_counts_recomputed_from_the_raw_runs(stores, tmp_path):
    result = write_comparison([stores / "whole"], tmp_path)
    grid, raw = parse_grid(CONFIG), load_results(stores / "whole")
    n = len(grid.sets)
    rewards = raw["rewards"].reshape(n, grid.runs, grid.episodes)
    divergent = (raw["diverged_episode"].reshape(n, grid.runs) >= 0).any(axis=1)
    tail = max(1, grid.episodes // 10)
    final = {}
    for i, s in enumerate(grid.sets):
        key = (s.algorithm, s.beta_rule)
        final.setdefault(key, {})[(s.alpha, s.alpha_v, s.alpha_theta)] = (
            None if divergent[i] else rewards[i][:, -tail:].mean()
        )
    ntd = final[("NTD", "0")]
    for rule in ("alpha", "1"):
        pair = next(p for p in result["paired"] if p["a"] == "NTD" and p["b"] == f"I2NAC beta={rule}")
        other = final[("I2NAC", rule)]
        assert pair["kind"] == "NTD vs I2NAC" and pair["triples"] == len(ntd) == 6
        assert pair["only_a_divergent"] == sum(ntd[t] is None and other[t] is not None for t in ntd)
        assert pair["only_b_divergent"] == sum(other[t] is None and ntd[t] is not None for t in ntd)
        alive = [t for t in ntd if ntd[t] is not None and other[t] is not None]
        diff = np.array([other[t] - ntd[t] for t in alive])
        assert pair["both_survive"] == len(alive) and pair["only_a_divergent"] == 2  # NTD at alpha = 1
        assert pair["mean_b_minus_a"] == pytest.approx(diff.mean(), abs=1e-5)
        assert (pair["b_higher"], pair["a_higher"]) == (int((diff > 0).sum()), int((diff < 0).sum()))
        assert pair["sign_test_p"] == sign_test_p(pair["b_higher"], pair["a_higher"])
    kinds = {(p["kind"], p["a"], p["b"]) for p in result["paired"]}
    assert ("beta rules", "I2NAC beta=alpha", "I2NAC beta=1") in kinds and len(kinds) == 3
    speed = result["learning_speed"]["td"]
    assert list(speed["rules"]) == ["I2NAC beta=alpha", "I2NAC beta=1"]


def test_comparison_pairs_by_critic_and_rule():
    row = lambda beta, critic, rule: [{"beta": beta, "critic": critic, "beta_rule": rule}]  # noqa: E731
    groups = {
        "NTD": row(0.0, "td", "0"),
        "I2NAC beta=1": row(1.0, "td", "1"),
        "I2NAC beta=alpha": row(0.1, "td", "alpha"),
        "NTD+implicit critic": row(0.0, "implicit", "0"),
        "I2NAC+implicit critic beta=alpha": row(0.1, "implicit", "alpha"),
    }
    assert comparison_pairs(groups) == [
        ("NTD vs I2NAC", "NTD", "I2NAC beta=1"),
        ("NTD vs I2NAC", "NTD", "I2NAC beta=alpha"),
        ("NTD vs I2NAC", "NTD+implicit critic", "I2NAC+implicit critic beta=alpha"),
        ("beta rules", "I2NAC beta=alpha", "I2NAC beta=1"),
        ("critic", "NTD", "NTD+implicit critic"),
        ("critic", "I2NAC beta=alpha", "I2NAC+implicit critic beta=alpha"),
    ]


def test_stores_that_are_not_paired_are_refused(stores, tmp_path, capsys):
    other = tmp_path / "other"
    run_grid(parse_grid({**CONFIG, "seed": 5}, algorithms=["I2NAC"]), other, progress=False)
    write_report(other)
    with pytest.raises(ValueError, match=r"its \['seed'\] differ"):
        load_stores([stores / "ntd", other])
    twice = r"the set 'NTD' \(alpha, alpha_v, alpha_theta = 0.001, 0.001, 0.001\) is also in"
    with pytest.raises(ValueError, match=twice):
        load_stores([stores / "ntd", stores / "whole"])
    with pytest.raises(ValueError, match=r"the set 'I2NAC beta=1' \(alpha, alpha_v, alpha_theta = 1, .*is also in"):
        load_stores([stores / "alpha_1", stores / "i2nac"])
    assert cli_main(["compare", str(stores / "ntd"), str(tmp_path / "nothing"), "--out", str(tmp_path / "x")]) == 2
    assert "needs manifest.json and sets.csv" in capsys.readouterr().err


def test_compare_says_which_stores_are_partly_finished(stores, tmp_path, capsys):
    """Finding 10: compare over a store reported before all its shards were finished did not say so."""
    partial = tmp_path / "partial"
    grid = parse_grid(CONFIG, algorithms=["I2NAC"])
    run_grid(grid, partial, progress=False, shards=[0])
    write_report(partial)
    reported = len(read_sets_csv(partial / "sets.csv"))
    assert 0 < reported < len(grid.sets)
    result = write_comparison([stores / "ntd", partial], tmp_path / "out")
    assert result["partly_finished"] == [{"store": str(partial), "sets": reported, "grid_sets": len(grid.sets)}]
    assert json.loads((tmp_path / "out" / "paired.json").read_text())["partly_finished"] == result["partly_finished"]
    assert (
        f"**Partly finished**: `{partial}` reports {reported} of its grid's {len(grid.sets)} sets"
        in (tmp_path / "out" / "table1.md").read_text()
    )
    assert cli_main(["compare", str(stores / "ntd"), str(partial), "--out", str(tmp_path / "cli")]) == 0
    assert (
        f"{partial} reports {reported} of its grid's {len(grid.sets)} sets (partly finished" in capsys.readouterr().err
    )
    whole = write_comparison([stores / "whole"], tmp_path / "whole")
    assert whole["partly_finished"] == [] and "partly_finished" not in json.loads(
        (tmp_path / "whole" / "paired.json").read_text()
    )
