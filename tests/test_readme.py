"""The README stays true: its hyperparameter table equals DEFAULTS, and its code examples run."""

from __future__ import annotations

import re
from pathlib import Path

from sb3_i2nac import DEFAULTS

README = Path(__file__).resolve().parents[1] / "README.md"


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_hyperparameter_table_matches_defaults():
    rows = re.findall(r"^\| `(\w+)` \| [^|]* \| ([^|]+) \|", README.read_text(), flags=re.M)
    table = {name: value.strip() for name, value in rows if name in DEFAULTS}
    assert set(table) == set(DEFAULTS)
    for name, value in table.items():
        if isinstance(DEFAULTS[name], str):
            assert value == f"`{DEFAULTS[name]}`", name
        else:
            assert float(value) == float(DEFAULTS[name]), name


def test_example_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    example = next(block for block in _python_blocks() if "I2NAC.load" in block)
    assert "model.learn(200_000" in example
    exec(compile(example.replace("200_000", "2_000"), "README example", "exec"), {})  # budget cut for the test
    assert (tmp_path / "i2nac_pendulum.zip").exists()
    assert list((tmp_path / "runs").glob("I2NAC_*"))


def test_update_rules_example_runs():
    block = next(block for block in _python_blocks() if "sb3_i2nac import updates" in block)
    namespace: dict = {}
    exec(compile(block, "README update rules", "exec"), namespace)
    assert namespace["w"].shape == (4,) and namespace["norms"].implicit >= 1.0
    assert namespace["v_implicit"].shape == namespace["v_normalized"].shape == (8,)


def test_own_loop_example_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    block = next(block for block in _python_blocks() if "model.observe(" in block)
    namespace: dict = {}
    exec(
        compile("import gymnasium as gym\nfrom sb3_i2nac import I2NAC\n" + block, "README own loop", "exec"), namespace
    )
    assert namespace["model"].num_timesteps == 5_000 and namespace["model"].episodes_completed == 5
    assert (tmp_path / "own_loop.zip").exists()
