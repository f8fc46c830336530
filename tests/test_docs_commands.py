"""The ``i2nac-sweep`` commands the docs show run with today's CLI: every ``run``, ``report`` and ``compare`` line
of a fenced shell block in a tracked Markdown file parses (no flag the CLI does not have), and a ``run``
line's grid file loads with its overrides."""

from __future__ import annotations

import re
import shlex
import subprocess
from pathlib import Path

import pytest

from sb3_i2nac.sweep.cli import _grid_options, _parser
from sb3_i2nac.sweep.grid import load_grid

ROOT = Path(__file__).resolve().parent.parent
BLOCK = re.compile(r"```(?:bash|sh)\n(.*?)```", re.DOTALL)
COMMAND = re.compile(r"i2nac-sweep (?:run|report|compare)\b.*")


def docs_commands() -> list[tuple[str, str]]:
    """``(file, command)`` for every i2nac-sweep run/report/compare command in a tracked Markdown file."""
    names = subprocess.run(["git", "ls-files", "*.md"], cwd=ROOT, check=True, capture_output=True, text=True)
    found = []
    for name in names.stdout.split():
        for block in BLOCK.findall((ROOT / name).read_text()):
            for line in block.replace("\\\n", " ").splitlines():
                line = re.sub(r"\s#.*", "", line)  # a trailing comment
                for part in line.split("&&"):
                    match = COMMAND.search(part)
                    if match:
                        found.append((name, re.sub(r"\$\{?s\}?", "1", match.group(0)).strip()))  # init_scale's $s
    return found


COMMANDS = docs_commands()


def test_the_docs_show_commands():
    assert len(COMMANDS) > 40 and any(f.startswith("docs/results/") for f, _ in COMMANDS)


@pytest.mark.parametrize(("name", "command"), COMMANDS, ids=[f"{f}:{i}" for i, (f, _) in enumerate(COMMANDS)])
def test_a_docs_command_runs_with_todays_cli(name, command):
    argv = shlex.split(command)[1:]
    try:
        args = _parser().parse_args(argv)
    except SystemExit:
        pytest.fail(f"{name}: today's i2nac-sweep refuses `{command}`")
    if args.command == "run":
        grid = load_grid(ROOT / args.config, **_grid_options(args))  # the options as `run` passes them
        assert grid.num_runs > 0


def test_a_flag_the_cli_does_not_have_is_caught():
    """The check above would fail on a doc command with a flag today's CLI does not take."""
    with pytest.raises(SystemExit):
        _parser().parse_args(["run", "grids/paper_grid.yml", "--out", "o", "--no-such-flag"])


def test_sweeps_doc_shows_the_command_that_built_table1():
    """docs/sweeps.md's ``compare --paper --slice`` command is the one docs/results/table1_r10_e8000 was built with,
    and every file it says ``--paper`` and ``--slice`` write is in that folder."""
    folder = "docs/results/table1_r10_e8000"

    def compare_command(name: str) -> list[str]:
        (command,) = [c for f, c in COMMANDS if f == name and f"--out {folder} " in c]
        return shlex.split(command)[1:]

    assert compare_command("docs/sweeps.md") == compare_command(f"{folder}/README.md")
    text = (ROOT / "docs" / "sweeps.md").read_text()
    for written in ("sets.csv", "divergence_by_step_size.csv", "slice_alpha_v-0.005_alpha_theta-5e-06.png"):
        assert f"`{written}`" in text and (ROOT / folder / written).exists(), written
    assert "`curves_blocks_<group>.png`" in text and list((ROOT / folder).glob("curves_blocks_*.png"))
