"""A store's hyperparameter sets as rows: one summary per finished set, its group, its curve's blocks, ``sets.csv``.

Counting as in the paper (section 5): a hyperparameter set is divergent if any of its runs diverged; its
learning curve is the mean over runs of the average reward per step, truncated at the first episode in
which any run diverged. A row (:func:`set_summaries`, or :func:`read_sets_csv` from a report's ``sets.csv``) is
what Table 1, the best sets, the figures and ``i2nac-sweep compare`` are made of.
"""

from __future__ import annotations

import csv
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from sb3_i2nac.sweep.grid import Grid
from sb3_i2nac.sweep.records import QUANTITIES

#: the step sizes the breakdowns are given by
STEP_SIZES = ("alpha", "alpha_v", "alpha_theta")

Triple = tuple[float, float, float]


def algorithm_labels(grid: Grid) -> dict[str, str]:
    """The name each algorithm of the grid is shown under: its own with a TD(lambda) critic, otherwise
    ``"<name>+<critic> critic"`` with a trailing ``"_<critic>"`` of the name dropped (``NTD_implicit`` with
    ``critic: implicit`` -> ``"NTD+implicit critic"``); the name is kept whole where dropping the suffix would
    give two algorithms the same label."""
    critics = {hs.algorithm: hs.critic for hs in grid.sets}
    labels = {}
    for name, critic in critics.items():
        base = name.removesuffix(f"_{critic}") if critic != "td" else name
        labels[name] = name if critic == "td" else f"{base}+{critic} critic"
    taken = Counter(labels.values())
    for name, critic in critics.items():
        if taken[labels[name]] > 1 and critic != "td":
            labels[name] = f"{name}+{critic} critic"
    return labels


def set_summaries(grid: Grid, results: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per hyperparameter set with all its runs finished."""
    labels = algorithm_labels(grid)
    by_set: dict[int, list[int]] = defaultdict(list)
    for row, run in enumerate(results["runs"]):
        by_set[int(run) // grid.runs].append(row)
    rows = []
    for set_index, members in sorted(by_set.items()):
        if len(members) < grid.runs:
            continue  # a set split across a finished and an unfinished shard
        hs = grid.sets[set_index]
        ep = results["diverged_episode"][members]
        quantity = results["diverged_quantity"][members]
        diverged = ep >= 0
        curves = results["rewards"][members]
        cut = int(ep[diverged].min()) if diverged.any() else grid.episodes
        curve = curves[:, :cut].mean(axis=0) if cut > 0 else np.zeros(0)
        tail = max(1, grid.episodes // 10)
        run_finals = curves[:, -tail:].mean(axis=1)
        first_q = Counter(QUANTITIES[q] for q in quantity[diverged])
        rows.append(
            {
                "set": set_index,
                "algorithm": hs.algorithm,
                "label": labels[hs.algorithm],
                "critic": hs.critic,
                "beta_rule": hs.beta_rule,
                "alpha": hs.alpha,
                "alpha_v": hs.alpha_v,
                "alpha_theta": hs.alpha_theta,
                "beta": hs.beta,
                "divergent": bool(diverged.any()),
                "diverged_runs": int(diverged.sum()),
                "first_diverged_episode": cut if diverged.any() else -1,
                "diverged_quantities": dict(first_q),
                "final_reward": float(curve[-tail:].mean()) if not diverged.any() else float("nan"),
                "final_reward_std": float(run_finals.std()) if not diverged.any() else float("nan"),
                "curve": curve,
            }
        )
    return rows


def group_key(row: dict[str, Any]) -> str:
    """A set's group, what Table 1 has a row for: its algorithm's label, and ``" beta=<rule>"`` after it for
    I2NAC (``"I2NAC beta=alpha"``; NTD, beta 0: ``"NTD"``)."""
    return row["label"] if row["beta"] == 0 else f"{row['label']} beta={row['beta_rule']}"


def by_group(rows: list[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """The rows of each group (algorithm and beta rule, :func:`group_key`), in order of first appearance."""
    groups: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        groups[group_key(row)].append(row)
    return groups


def triple(row: dict[str, Any]) -> Triple:
    """A set's step sizes ``(alpha, alpha_v, alpha_theta)``."""
    return (row["alpha"], row["alpha_v"], row["alpha_theta"])


#: the number of equal blocks a curve is cut into (``sets.csv``'s block means, the best sets' plateau)
PLATEAU_BLOCKS = 10


def block_layout(episodes: int, blocks: int = PLATEAU_BLOCKS) -> tuple[int, int]:
    """``(number of blocks, episodes per block)`` for a curve of ``episodes`` (a shorter one: one per episode)."""
    blocks = min(blocks, episodes)
    return blocks, episodes // blocks


def block_means(curve: np.ndarray, blocks: int = PLATEAU_BLOCKS) -> np.ndarray:
    """Means of ``curve`` over ``blocks`` consecutive blocks of equal length (:func:`block_layout`)."""
    blocks, size = block_layout(len(curve), blocks)
    return np.asarray(curve[: blocks * size]).reshape(blocks, size).mean(axis=1)


#: the columns of ``sets.csv``, after which come the block means ``block_1`` ... (see :func:`write_sets_csv`)
SET_COLUMNS = (
    "set", "algorithm", "label", "critic", "beta_rule", "alpha", "alpha_v", "alpha_theta", "beta", "divergent",
    "diverged_runs", "first_diverged_episode", "diverged_quantities", "final_reward", "final_reward_std",
)  # fmt: skip


def write_sets_csv(rows: list[dict[str, Any]], episodes: int, path: Path) -> None:
    """Every set's summary, one row each, so that two stores can be compared set by set without their
    shards: :data:`SET_COLUMNS`, then the mean reward per block (:func:`block_means` of the set's curve;
    empty after the first block a run diverged in). ``diverged_quantities``: ``"v:3 w:1"`` (runs per
    quantity that diverged first); ``final_reward_std``: the spread of the runs' own final rewards."""
    blocks, size = block_layout(episodes)
    block_names = [f"block_{i + 1}" for i in range(blocks)]
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=[*SET_COLUMNS, *block_names])
        writer.writeheader()
        for row in rows:
            out = {k: row[k] for k in SET_COLUMNS}
            out["diverged_quantities"] = " ".join(f"{q}:{n}" for q, n in sorted(row["diverged_quantities"].items()))
            full = len(row["curve"]) // size
            means = block_means(row["curve"][: full * size], full) if full else []
            out.update({name: f"{m:.6g}" for name, m in zip(block_names, means, strict=False)})
            writer.writerow(out)


def read_sets_csv(path: str | Path) -> list[dict[str, Any]]:
    """The rows :func:`write_sets_csv` wrote, typed as :func:`set_summaries` gives them (``curve`` absent;
    ``blocks``: the block means that are present)."""
    rows = []
    with open(path, newline="") as fh:
        for raw in csv.DictReader(fh):
            row: dict[str, Any] = dict(raw)
            for key in ("set", "diverged_runs", "first_diverged_episode"):
                row[key] = int(raw[key])
            for key in ("alpha", "alpha_v", "alpha_theta", "beta", "final_reward", "final_reward_std"):
                row[key] = float(raw[key])
            if raw["divergent"] not in ("True", "False"):
                raise ValueError(f"{path}: set {raw['set']}: divergent is {raw['divergent']!r}")
            row["divergent"] = raw["divergent"] == "True"
            row["diverged_quantities"] = {
                q: int(n) for q, n in (item.split(":") for item in raw["diverged_quantities"].split())
            }
            names = sorted((k for k in raw if k.startswith("block_")), key=lambda k: int(k.split("_")[1]))
            row["blocks"] = [float(raw[k]) for k in names if raw[k] not in ("", None)]
            rows.append(row)
    return rows
