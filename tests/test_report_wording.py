"""The report's words: Table 1's heading, of a store and of a comparison of stores, says how many runs per set
and episodes per run, singular or plural."""

from __future__ import annotations

import pytest
from conftest import tiny

from sb3_i2nac.sweep.compare import write_comparison
from sb3_i2nac.sweep.executors import run_grid
from sb3_i2nac.sweep.grid import parse_grid
from sb3_i2nac.sweep.report import write_report
from sb3_i2nac.sweep.tables import table1_scope


def test_table1_scope_singular_and_plural():
    assert table1_scope(10, 8000) == "10 runs per set, 8000 episodes per run"
    assert table1_scope(1, 150) == "1 run per set, 150 episodes per run"
    assert table1_scope(2, 1) == "2 runs per set, 1 episode per run"


@pytest.mark.parametrize(("runs", "episodes", "heading"), [(1, 2, "1 run per set, 2 episodes per run"),
                                                          (2, 1, "2 runs per set, 1 episode per run")])  # fmt: skip
def test_table1_heading_of_a_store(tmp_path, runs, episodes, heading):
    grid = parse_grid(tiny(runs=runs, episodes=episodes, learner={"warmup_episodes": 0, "episode_steps": 5}))
    run_grid(grid, tmp_path, progress=False)
    write_report(tmp_path)
    first = (tmp_path / "table1.md").read_text().splitlines()[0]
    assert first == f"# Table 1: rate of divergent sets ({heading})"


@pytest.mark.parametrize(("runs", "episodes", "heading"), [(1, 2, "1 run per set, 2 episodes per run"),
                                                          (2, 1, "2 runs per set, 1 episode per run")])  # fmt: skip
def test_table1_heading_of_a_comparison(tmp_path, runs, episodes, heading):
    config = tiny(runs=runs, episodes=episodes, learner={"warmup_episodes": 0, "episode_steps": 5})
    for name in ("NTD", "I2NAC"):
        run_grid(parse_grid(config, algorithms=[name]), tmp_path / name, progress=False)
        write_report(tmp_path / name)
    write_comparison([tmp_path / "NTD", tmp_path / "I2NAC"], tmp_path / "compared")
    first = (tmp_path / "compared" / "table1.md").read_text().splitlines()[0]
    assert first == f"# Table 1 over 2 stores ({heading})"
