"""Numbers in the docs computed from the committed results, not typed.

A doc marks a computed value in place: ``<!--{expression}-->value<!--{}-->``, where ``expression`` is a Python
expression over the functions of :func:`namespace` (which read the committed result files,
``docs/bench/mujoco/<folder>/...``) and ``value`` is what it gave when the doc was last rendered. The markers are
HTML comments, so a rendered page shows the value alone; a value may span lines (a table between markers on
lines of their own). Rendering replaces each value by its expression's value now. So adding a results folder
needs no test code, only a marked line in a doc; and a number edited by hand between markers fails
``tests/test_render_docs.py``, which renders every marked doc and compares it with the committed one.

    python tools/render_docs.py            # rewrite every marked value of every tracked Markdown file
    python tools/render_docs.py --check    # write nothing; exit 1 naming each doc that differs from its render
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import re
import subprocess
import sys
from functools import cache
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
MUJOCO = ROOT / "docs" / "bench" / "mujoco"
#: ``<!--{expression}-->value<!--{}-->``: the expression, then the value (on one line or several)
FIELD = re.compile(r"<!--\{(.+?)\}-->(.*?)<!--\{\}-->", re.S)


class RenderError(ValueError):
    """A marked expression failed, or a marker is unclosed: the doc, its line and the expression are named."""


@cache
def _bench() -> Any:
    """``benchmarks/continuous_control.py`` as a module (its report and formatting functions)."""
    spec = importlib.util.spec_from_file_location("continuous_control", ROOT / "benchmarks" / "continuous_control.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@cache
def table(folder: str) -> dict[str, Any]:
    """A MuJoCo folder's ``table.json`` (its report): env -> contender -> summary."""
    return json.loads((MUJOCO / folder / "table.json").read_text())


def table_rows(folder: str) -> str:
    """A MuJoCo folder's ``table.md`` (header and rows), as its report wrote it."""
    return (MUJOCO / folder / "table.md").read_text().rstrip("\n")


def headline(folder: str = "table") -> str:
    """The README's MuJoCo table: ``continuous_control.headline_rows`` of a folder's table."""
    return "\n".join(_bench().headline_rows(table(folder)))


@cache
def run(folder: str, env: str, contender: str, seed: int) -> dict[str, Any]:
    """One run's JSON file: ``docs/bench/mujoco/<folder>/<env>/<contender>/seed_<seed>.json``."""
    return json.loads((MUJOCO / folder / env / contender / f"seed_{seed}.json").read_text())


def seeds(folder: str, env: str, contender: str) -> list[int]:
    """The seeds a folder holds for an env and contender, in order."""
    return sorted(int(p.stem.split("_")[1]) for p in (MUJOCO / folder / env / contender).glob("seed_*.json"))


def stat(folder: str, env: str, contender: str, key: str = "final_eval") -> str:
    """A summary's mean with its 95 % interval, as the tables print it (``1716 [1347, 2085]``; one seed: ``1716``)."""
    return _bench()._fmt(table(folder)[env][contender][key])


def mean(folder: str, env: str, contender: str, key: str = "final_eval") -> float:
    """A summary's mean over seeds."""
    return float(table(folder)[env][contender][key]["mean"])


def final(folder: str, env: str, contender: str, seed: int) -> float:
    """A run's last evaluation (the mean return of its deterministic episodes)."""
    return float(run(folder, env, contender, seed)["evaluations"][-1]["mean"])


def finals(folder: str, env: str, contender: str) -> str:
    """Every seed's last evaluation, in seed order, rounded: ``1000, 1000, 51``."""
    return ", ".join(f"{final(folder, env, contender, s):.0f}" for s in seeds(folder, env, contender))


def best(folder: str, env: str, contender: str, seed: int) -> dict[str, Any]:
    """A run's best evaluation: its point (``steps``, ``mean``, ``returns``, ``lengths``)."""
    return max(run(folder, env, contender, seed)["evaluations"], key=lambda p: p["mean"])


def late(folder: str, env: str, contender: str, seed: int, field: str = "return") -> float:
    """A run's mean return (or length) over the training episodes of its last 10 % of steps."""
    return float(_bench().late_episode_mean(run(folder, env, contender, seed), field))


def evaluation_at(folder: str, env: str, contender: str, seed: int, steps: int) -> float:
    """A run's evaluation at ``steps`` env steps (``KeyError`` if it has none there)."""
    for point in run(folder, env, contender, seed)["evaluations"]:
        if point["steps"] == steps:
            return float(point["mean"])
    raise KeyError(f"{folder}/{env}/{contender}/seed_{seed}: no evaluation at {steps} steps")


@cache
def bench_json(name: str) -> dict[str, Any]:
    """A benchmark's JSON file under ``docs/bench/``: ``bench_json('speed_deep_2026-12-21')``."""
    return json.loads((ROOT / "docs" / "bench" / f"{name}.json").read_text())


def training_window(folder: str, env: str, contender: str, seed: int, start: int, end: int) -> float:
    """A run's mean training-episode return over the episodes that ended in ``(start, end]`` env steps."""
    returns = [ep[1] for ep in run(folder, env, contender, seed)["episodes"] if start < ep[0] <= end]
    return sum(returns) / len(returns)


def paired_finals(env: str, a: tuple[str, str], b: tuple[str, str]) -> str:
    """The final evaluations of ``a = (folder, contender)`` minus those of ``b``, seed by seed over the seeds both
    hold, as the tables print a mean with its 95 % interval, then the number of pairs: ``1551 [984, 2118] over 7
    seeds``."""
    common = sorted(set(seeds(a[0], env, a[1])) & set(seeds(b[0], env, b[1])))
    if not common:
        raise ValueError(f"{a} and {b} share no seed on {env}")
    diffs = [final(a[0], env, a[1], k) - final(b[0], env, b[1], k) for k in common]
    return f"{_bench()._fmt(_bench().mean_interval(diffs))} over {len(common)} seed{'s' if len(common) > 1 else ''}"


def namespace() -> dict[str, Any]:
    """What a template's expressions can call (besides Python's builtins), with the public functions of
    ``tools/paper_values.py`` (the values of README.md, docs/results/README.md and docs/bench/race/README.md)."""
    names = (table, table_rows, headline, run, seeds, stat, mean, final, finals, best, late, evaluation_at, bench_json,
             training_window, paired_finals)  # fmt: skip
    if "paper_values" not in sys.modules:  # imported by its path, once: tools/ is no package
        spec = importlib.util.spec_from_file_location("paper_values", ROOT / "tools" / "paper_values.py")
        sys.modules["paper_values"] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules["paper_values"])
    values = sys.modules["paper_values"]
    return {f.__name__: f for f in names} | {name: getattr(values, name) for name in values.__all__}


def render(text: str, source: str = "<doc>") -> str:
    """``text`` with the value of each marked expression replaced by ``str`` of its value now (the newlines
    around a value kept as they are); ``RenderError`` names the first expression that fails, or an opening marker
    without its closing one, with ``source`` and its line."""
    scope = namespace()

    def value(match: re.Match[str]) -> str:
        expression, old = match.group(1).strip(), match.group(2)
        at_line_start = match.start() == 0 or text[match.start() - 1] == "\n"
        if at_line_start and not old.startswith("\n"):  # a value on the line: the comment would open an HTML block
            line = text.count("\n", 0, match.start()) + 1
            raise RenderError(f"{source}:{line}: a marked value starts the line, which makes the line raw HTML in "
                              "Markdown: put a word before it, or the value on lines of its own")  # fmt: skip
        lead, trail = old[: len(old) - len(old.lstrip("\n"))], old[len(old.rstrip("\n")) :]
        if not old.strip():  # an empty value: on a line of its own if its markers are on lines of their own
            lead = trail = "\n" if "\n" in old else ""
        try:
            new = str(eval(expression, scope))  # noqa: S307 (the repository's own docs)
        except Exception as err:  # noqa: BLE001 (any failure is the doc's, named)
            line = text.count("\n", 0, match.start()) + 1
            raise RenderError(f"{source}:{line}: <!--{{{expression}}}-->: {type(err).__name__}: {err}") from err
        return f"<!--{{{match.group(1)}}}-->{lead}{new}{trail}<!--{{}}-->"

    out = FIELD.sub(value, text)
    opened, closed = len(re.findall(r"<!--\{(?!\}-->)", text)), text.count("<!--{}-->")
    if opened != closed:
        raise RenderError(f"{source}: {opened} opening markers <!--{{...}}--> but {closed} closing <!--{{}}-->")
    return out


def targets() -> list[Path]:
    """Every tracked Markdown file that marks a value."""
    names = subprocess.run(["git", "ls-files", "-z", "*.md"], cwd=ROOT, check=True, capture_output=True, text=True)
    paths = [ROOT / name for name in names.stdout.split("\0") if name]
    return [p for p in paths if p.exists() and "<!--{" in p.read_text()]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 if a doc differs from its render")
    args = parser.parse_args(argv)
    stale = []
    for doc in targets():
        text = doc.read_text()
        rendered = render(text, str(doc.relative_to(ROOT)))
        if rendered != text:
            stale.append(doc.relative_to(ROOT))
            if not args.check:
                doc.write_text(rendered)
                print(f"rendered {doc.relative_to(ROOT)}")
    if args.check:
        for doc in stale:
            print(f"{doc}: a marked value differs from its render (python tools/render_docs.py rewrites it)",
                  file=sys.stderr)  # fmt: skip
        return 1 if stale else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
