"""benchmarks/reach.py's neighbourhood pooling, on hand-made sets (a 3 x 2 x 1 grid and a second algorithm)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

spec = importlib.util.spec_from_file_location("reach", Path(__file__).resolve().parents[1] / "benchmarks" / "reach.py")
reach = importlib.util.module_from_spec(spec)
spec.loader.exec_module(reach)


def _row(set_id, algorithm, alpha, alpha_v, firsts, diverged=0):
    return {"set": set_id, "algorithm": algorithm, "alpha": alpha, "alpha_v": alpha_v, "alpha_theta": 1e-5,
            "beta": alpha, "first_episode_reached": firsts, "diverged_runs": diverged}  # fmt: skip


def test_neighbourhoods_pool_adjacent_grid_values_only():
    rows = [
        _row(0, "A", 1e-3, 1e-2, [100, None]),
        _row(1, "A", 2e-3, 1e-2, [200, 300]),
        _row(2, "A", 5e-3, 1e-2, [None, None], diverged=1),
        _row(3, "A", 1e-3, 5e-2, [400, 500]),
        _row(4, "A", 5e-3, 5e-2, [600, None]),
        _row(5, "B", 2e-3, 1e-2, [1, 1]),  # another algorithm: never pooled with A
    ]
    near = {r["set"]: r for r in reach.neighbourhoods(rows)}
    # set 0 (alpha index 0, alpha_v index 0): itself, set 1 (alpha index 1) and set 3 (alpha_v index 1)
    assert (near[0]["sets"], near[0]["runs"], near[0]["reached"]) == (3, 6, 5)
    assert near[0]["median_episode_reached"] == 300 and near[0]["fraction_reached"] == 5 / 6
    # set 2 (alpha index 2): sets 1, 2 and 4; not 0 or 3 (two grid values away in alpha)
    assert (near[2]["sets"], near[2]["reached"], near[2]["diverged_runs"]) == (3, 3, 1)
    assert near[2]["median_episode_reached"] == 300
    assert (near[5]["sets"], near[5]["reached"]) == (1, 2)
    # sorted by pooled fraction reached, then by the pooled median episode
    assert [r["set"] for r in reach.neighbourhoods(rows)][0] == 5


def test_union_pools_grids_and_refuses_a_shared_set_that_differs(tmp_path):
    import json

    import pytest

    first, second = tmp_path / "a.json", tmp_path / "b.json"
    first.write_text(json.dumps({"sets": [_row(0, "A", 1e-3, 1e-2, [100, None])]}))
    second.write_text(json.dumps({"sets": [_row(0, "A", 1e-3, 1e-2, [100, None]), _row(1, "A", 2e-3, 1e-2, [5, 6])]}))
    rows = reach.union([first, second])
    assert sorted(r["alpha"] for r in rows) == [1e-3, 2e-3]  # the shared set once
    second.write_text(json.dumps({"sets": [_row(0, "A", 1e-3, 1e-2, [101, None])]}))
    with pytest.raises(ValueError, match="differs"):
        reach.union([first, second])


def _reached(firsts):
    hits = sorted(f for f in firsts if f is not None)
    return {"reached": len(hits), "median_episode_reached": hits[len(hits) // 2] if hits else None}


def test_pairs_count_runs_by_outcome_in_both_groups():
    import pytest

    a = [_row(0, "A", 1e-3, 1e-2, [100, None, 300, None]), _row(1, "A", 2e-3, 1e-2, [10, 20, 30, 40]),
         _row(2, "A", 5e-3, 1e-2, [1, 1, 1, 1])]  # fmt: skip
    b = [_row(0, "A", 1e-3, 1e-2, [150, 200, None, None]), _row(1, "A", 2e-3, 1e-2, [5, 20, 35, 40]),
         _row(0, "B", 1e-3, 1e-2, [1, 1, 1, 1])]  # fmt: skip
    for row in a + b:
        row.update(_reached(row["first_episode_reached"]))
    result = reach.pairs(a, b)
    assert [(s["alpha"], s["both"], s["a_only"], s["b_only"], s["neither"]) for s in result["sets"]] == [
        (1e-3, 1, 1, 1, 1),
        (2e-3, 4, 0, 0, 0),
    ]  # fmt: skip  (set 2 and algorithm B: in one group only)
    assert result["totals"] == {"both": 5, "a_only": 1, "b_only": 1, "neither": 1}
    assert result["sign_test_p"] == 1.0
    assert result["median_episode_gap_both"] == 0  # gaps 50, -5, 0, 5, 0
    assert "2 shared sets, 8 paired runs: A reaches in 6, B in 6" in reach.pairs_table(result)
    with pytest.raises(ValueError, match="share no set"):
        reach.pairs(a[2:], b[2:])
    b[1]["first_episode_reached"] = [5]
    with pytest.raises(ValueError, match="4 runs in A, 1 in B"):
        reach.pairs(a, b)
