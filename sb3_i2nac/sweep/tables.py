"""Table 1 and the breakdowns of divergence and final reward, from set rows (:mod:`sb3_i2nac.sweep.rows`):
what ``i2nac-sweep report`` prints of one grid and ``i2nac-sweep compare`` of several stores."""

from __future__ import annotations

import csv
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from sb3_i2nac.sweep.records import QUANTITIES
from sb3_i2nac.sweep.rows import STEP_SIZES, by_group, group_key
from sb3_i2nac.sweep.stats import wilson_interval

#: the columns of ``table1.csv`` (:func:`table1`)
TABLE1_COLUMNS = (
    "group", "sets", "divergent_sets", "rate", "rate_low", "rate_high", "diverged_in_warmup", "diverged_after",
    "first_w", "first_theta", "first_v",
)  # fmt: skip


def table1(rows: list[dict[str, Any]], warmup_episodes: int) -> list[dict[str, Any]]:
    """Table 1 with its uncertainty: per algorithm and beta rule, and per algorithm over all beta rules (a
    pooled row only for an algorithm with several), the rate of divergent sets with its 95 % Wilson interval
    (``rate_low``, ``rate_high``; the sets are the trials), how many divergent sets diverged first during the
    warm-up (episode < ``warmup_episodes``: the initial policy, theta frozen) and how many after it (the
    paper's Remark 1 is about these), and over the runs, which quantity diverged first (``first_w``,
    ``first_theta``, ``first_v``). Needs only what ``sets.csv`` holds (:func:`~sb3_i2nac.sweep.rows.read_sets_csv`)."""
    groups: dict[str, list[dict[str, Any]]] = defaultdict(list)
    pooled: dict[str, list[dict[str, Any]]] = defaultdict(list)  # per algorithm, over its beta rules
    for row in rows:
        groups[group_key(row)].append(row)
        if row["beta"] != 0:
            pooled[row["label"]].append(row)
    order = list(groups)
    for label, members in pooled.items():  # after the algorithm's last beta rule, if it has several
        if len({group_key(r) for r in members}) < 2:
            continue
        last = max(i for i, name in enumerate(order) if groups[name][0]["label"] == label)
        order.insert(last + 1, f"{label} (all beta)")
        groups[f"{label} (all beta)"] = members
    table = []
    for name in order:
        members = groups[name]
        divergent = [r for r in members if r["divergent"]]
        low, high = wilson_interval(len(divergent), len(members))
        quantities: Counter = Counter()
        for r in members:
            quantities.update(r["diverged_quantities"])
        early = sum(0 <= r["first_diverged_episode"] < warmup_episodes for r in divergent)
        table.append(
            {
                "group": name,
                "sets": len(members),
                "divergent_sets": len(divergent),
                "rate": len(divergent) / len(members),
                "rate_low": low,
                "rate_high": high,
                "diverged_in_warmup": early,
                "diverged_after": len(divergent) - early,
                **{f"first_{q}": int(quantities.get(q, 0)) for q in QUANTITIES},
            }
        )
    return table


def table1_lines(table: list[dict[str, Any]], warmup_episodes: int) -> list[str]:
    """:func:`table1` as a markdown table."""
    lines = [
        f"| algorithm | sets | divergent sets | rate [95 % interval] | first diverged during warm-up (episode < "
        f"{warmup_episodes}) / after | first diverged quantity (runs) w / theta / v |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for t in table:
        lines.append(
            f"| {t['group']} | {t['sets']} | {t['divergent_sets']} | {100 * t['rate']:.1f} % "
            f"[{100 * t['rate_low']:.1f}, {100 * t['rate_high']:.1f}] | {t['diverged_in_warmup']} / "
            f"{t['diverged_after']} | {t['first_w']} / {t['first_theta']} / {t['first_v']} |"
        )
    return lines


def write_table1_csv(table: list[dict[str, Any]], path: Path) -> None:
    """:func:`table1` as ``table1.csv`` (:data:`TABLE1_COLUMNS`)."""
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(TABLE1_COLUMNS))
        writer.writeheader()
        writer.writerows(table)


def table1_scope(runs: int, episodes: int) -> str:
    """``"10 runs per set, 8000 episodes per run"``; ``"1 run per set, 1 episode per run"`` in the singular."""
    return f"{runs} run{'s' if runs != 1 else ''} per set, {episodes} episode{'s' if episodes != 1 else ''} per run"


def divergence_breakdown(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Which quantity diverged first (counted over runs), and the divergent-set rate per step-size value."""
    out: dict[str, Any] = {}
    for algorithm in sorted({r["label"] for r in rows}):
        members = [r for r in rows if r["label"] == algorithm]
        quantities: Counter = Counter()
        for r in members:
            quantities.update(r["diverged_quantities"])
        per_value: dict[str, dict[str, float]] = {}
        for key in STEP_SIZES:
            values = sorted({r[key] for r in members}, reverse=True)
            per_value[key] = {
                f"{v:g}": float(np.mean([r["divergent"] for r in members if r[key] == v])) for v in values
            }
        out[algorithm] = {"first_quantity_runs": dict(quantities), "divergent_rate_by_step_size": per_value}
    return out


def final_reward_by_step_size(rows: list[dict[str, Any]]) -> dict[str, dict[str, dict[str, dict[str, Any]]]]:
    """Learning's counterpart of :func:`divergence_breakdown`: per group (algorithm and beta rule) and per
    value of alpha, alpha_v and alpha_theta, over the sets that did not diverge, their number, the mean of
    their final rewards and the best one with its set. ``{group: {key: {value: {...}}}}``; a value at which
    every set diverged has ``sets: 0`` and no means."""
    out: dict[str, dict[str, dict[str, dict[str, Any]]]] = {}
    for name, members in by_group(rows).items():
        out[name] = {}
        for key in STEP_SIZES:
            out[name][key] = {}
            for value in sorted({r[key] for r in members}, reverse=True):
                alive = [r for r in members if r[key] == value and not r["divergent"]]
                entry: dict[str, Any] = {"sets": len(alive)}
                if alive:
                    best = max(alive, key=lambda r: r["final_reward"])
                    entry["mean_final_reward"] = float(np.mean([r["final_reward"] for r in alive]))
                    entry["best_final_reward"] = best["final_reward"]
                    entry["best_set"] = {k: best[k] for k in ("alpha", "alpha_v", "alpha_theta", "beta")}
                out[name][key][f"{value:g}"] = entry
    return out
