"""Imports: what the light modules load, the package's public names, and no import circle.

Reading a grid, a store or a ``sets.csv`` and writing a report from it must not load the compiled kernels
(numba), torch or Stable-Baselines3: each check runs in a fresh interpreter, since this one has them loaded.
"""

from __future__ import annotations

import ast
import importlib.metadata
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("torch", "numba", "stable_baselines3")
#: modules that must import without loading any of HEAVY
LIGHT = (
    "sb3_i2nac",
    "sb3_i2nac.config",
    "sb3_i2nac.convert",
    "sb3_i2nac.sweep.spec",
    "sb3_i2nac.sweep.grid",
    "sb3_i2nac.sweep.report",
    "sb3_i2nac.sweep.rows",
    "sb3_i2nac.sweep.parts",
    "sb3_i2nac.sweep.tables",
    "sb3_i2nac.sweep.plateaus",
    "sb3_i2nac.sweep.figures",
    "sb3_i2nac.sweep.report_markdown",
    "sb3_i2nac.sweep.tensorboard_runs",
    "sb3_i2nac.sweep.compare",
    "sb3_i2nac.sweep.store",
    "sb3_i2nac.sweep.shard",
    "envs",
    "envs.params",
)


def _heavy_loaded(code: str) -> list[str]:
    """The modules of :data:`HEAVY` that a fresh interpreter has loaded after running ``code``."""
    script = f"{code}\nimport json, sys\nprint(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))"
    done = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("module", LIGHT)
def test_light_modules_load_no_torch_numba_or_sb3(module: str) -> None:
    assert _heavy_loaded(f"import {module}") == []


def test_reading_a_grid_and_a_sets_csv_is_light() -> None:
    """A grid without ``policy_kwargs`` (one with them builds the policy, torch, to check them) and Table 1 from a
    committed ``sets.csv``."""
    sets_csv = sorted((ROOT / "docs" / "results").glob("*/sets.csv"))[0].relative_to(ROOT)
    code = (
        "from sb3_i2nac.sweep.grid import load_grid\n"
        "from sb3_i2nac.sweep.rows import read_sets_csv\n"
        "from sb3_i2nac.sweep.tables import table1, table1_lines\n"
        "grid = load_grid('grids/swingup_grid.yml')\n"
        "assert grid.num_runs > 0 and len(grid.run_keys(grid.shard_runs(0))) > 0\n"
        f"rows = read_sets_csv({str(sets_csv)!r})\n"
        "assert table1_lines(table1(rows, grid.learner_spec().warmup_episodes), 100)\n"
    )
    assert _heavy_loaded(code) == []


def test_package_names_and_the_env_registration() -> None:
    code = (
        "import gymnasium as gym\n"
        "assert 'PendulumSwingUp-v0' not in gym.envs.registry\n"
        "import sb3_i2nac\n"
        "env = gym.make('PendulumSwingUp-v0')\n"
        "env.reset(seed=0)\n"
        "env.close()\n"
    )
    _heavy_loaded(code)  # asserts it ran
    import sb3_i2nac
    from sb3_i2nac import DEFAULTS, I2NAC, INAC, DivergenceError, I2NACPolicy, MlpPolicy, Ramp

    assert (sb3_i2nac.I2NAC, sb3_i2nac.INAC, sb3_i2nac.DEFAULTS, sb3_i2nac.Ramp) == (I2NAC, INAC, DEFAULTS, Ramp)
    assert (sb3_i2nac.DivergenceError, sb3_i2nac.MlpPolicy, sb3_i2nac.I2NACPolicy) == (
        DivergenceError,
        MlpPolicy,
        I2NACPolicy,
    )
    assert set(sb3_i2nac.__all__) <= set(dir(sb3_i2nac))
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        _ = sb3_i2nac.not_a_name


def test_moved_names_have_one_definition() -> None:
    """The light modules define what the engine, the env and the store re-export: one object each."""
    import numba

    import envs
    import envs.params
    import envs.pendulum
    from sb3_i2nac import kernels as K
    from sb3_i2nac.sweep import checkpoint, engine, grid, records, spec, store

    assert envs.PendulumParams is envs.pendulum.PendulumParams is envs.params.PendulumParams
    assert envs.pendulum.pendulum_spaces is envs.params.pendulum_spaces
    assert engine.LearnerSpec is spec.LearnerSpec and grid.LearnerSpec is spec.LearnerSpec
    assert engine.learner_key is records.learner_key
    assert engine.divergence_record_of is records.divergence_record_of
    assert engine.QUANTITIES is records.QUANTITIES
    assert records.QUANTITIES is K.QUANTITIES  # the kernels' divergence codes, named once (config)
    assert store.Checkpoint is checkpoint.Checkpoint and store.write_atomic is checkpoint.write_atomic
    # the code fingerprint reads numba's version from its metadata (no numba import): the same string
    assert importlib.metadata.version("numba") == numba.__version__


# --- import circles ----------------------------------------------------------------------------------------------


def _modules(*folders: str) -> dict[str, Path]:
    """Module name -> file, for every ``.py`` under the folders (relative to the repository root)."""
    found = {}
    for folder in folders:
        for path in sorted((ROOT / folder).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join(parts)] = path
    return found


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    """The ids of the import statements under ``if TYPE_CHECKING:`` (read by type checkers, never run)."""
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip.update(id(inner) for stmt in node.body for inner in ast.walk(stmt))
    return skip


def _imported(name: str, path: Path, known: dict[str, Path], type_checking: bool) -> set[str]:
    """The modules of ``known`` that module ``name`` imports anywhere (top level, functions, classes):
    ``from a.b import c`` is the module ``a.b.c`` where there is one, else ``a.b``."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    skip = set() if type_checking else _type_checking_nodes(tree)
    targets = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            targets += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            targets += [f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base for alias in node.names]
    found = set()
    for target in targets:
        while target and target not in known:
            target = target.rpartition(".")[0]
        if target and target != name:
            found.add(target)
    return found


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every circle a depth-first walk of ``graph`` meets (empty: the graph is acyclic)."""
    state: dict[str, int] = {}  # 1: on the walk's stack, 2: done
    stack: list[str] = []
    found: list[list[str]] = []

    def walk(node: str) -> None:
        state[node] = 1
        stack.append(node)
        for child in sorted(graph[node]):
            if state.get(child) == 1:
                found.append([*stack[stack.index(child) :], child])
            elif child not in state:
                walk(child)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            walk(node)
    return found


def _graph(*folders: str, type_checking: bool) -> dict[str, set[str]]:
    known = _modules(*folders)
    return {name: _imported(name, path, known, type_checking) for name, path in known.items()}


def test_the_sweep_package_has_no_import_circle() -> None:
    """Counting every import, also those inside functions and under ``TYPE_CHECKING``: a circle broken by an
    import inside a function is still a circle."""
    graph = _graph("sb3_i2nac/sweep", type_checking=True)
    assert {"sb3_i2nac.sweep.store", "sb3_i2nac.sweep.shard"} <= graph.keys()
    assert "sb3_i2nac.sweep.checkpoint" in graph["sb3_i2nac.sweep.shard"]  # the walk sees imports
    assert _cycles(graph) == []


def test_config_is_a_leaf() -> None:
    """sb3_i2nac.config (defaults and rules) imports nothing of envs or the rest of the package, anywhere in it
    (functions and ``TYPE_CHECKING`` blocks included): the population's settings that need the pendulum's
    constants are sb3_i2nac.sweep.spec's."""
    known = _modules("sb3_i2nac", "envs")
    assert "envs.params" in _imported("sb3_i2nac.sweep.spec", known["sb3_i2nac.sweep.spec"], known, True)  # it sees
    assert _imported("sb3_i2nac.config", known["sb3_i2nac.config"], known, type_checking=True) == set()


def test_the_packages_have_no_import_circle() -> None:
    """sb3_i2nac and envs together, imports that run (``TYPE_CHECKING`` blocks left out: ``envs/__init__.py``
    names its lazy attributes' modules there for type checkers)."""
    assert _cycles(_graph("sb3_i2nac", "envs", type_checking=False)) == []


def test_the_cycle_check_finds_a_circle() -> None:
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == [["a", "b", "c", "a"]]
