"""The text of a report's ``table1.md``: where its shards came from, Table 1, the breakdowns, the best sets and
their plateaus, the figures; each section from what :mod:`~sb3_i2nac.sweep.tables`,
:mod:`~sb3_i2nac.sweep.plateaus` and :mod:`~sb3_i2nac.sweep.figures` computed."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from sb3_i2nac.sweep.grid import Grid
from sb3_i2nac.sweep.plateaus import PLATEAU_TOLERANCE
from sb3_i2nac.sweep.rows import block_layout
from sb3_i2nac.sweep.store import shard_path
from sb3_i2nac.sweep.tables import table1_lines, table1_scope


def computed_by_line(computed_by: dict[str, int]) -> str:
    """One sentence on the code and device that computed the shards (``load_results``' ``computed_by``)."""
    listed = ", ".join(f"{code} ({n} shards)" for code, n in sorted(computed_by.items()))
    if len(computed_by) == 1:
        return f"Computed by (code fingerprint: sources and numerical libraries' versions; device): {listed}."
    return (
        f"**Computed by {len(computed_by)} code versions or devices**: {listed}; the store was resumed by other "
        "code or on another device, so its shards are not all bit-for-bit what one of them computes."
    )


def store_lines(part: dict[str, Any]) -> list[str]:
    """What :func:`~sb3_i2nac.sweep.parts.load_parts` says about one store: its shards, the code that computed
    them, its origin."""
    lines = [
        f"Finished shards: {part['finished_shards']} of {part['num_shards']}. " + computed_by_line(part["computed_by"])
    ]
    if part.get("unusable_shards"):
        bad = "; ".join(
            f"`{shard_path(part['store'], int(shard)).name}`: {why}" for shard, why in part["unusable_shards"].items()
        )
        lines.append(
            f"**{len(part['unusable_shards'])} shard file(s) unusable**, counted as missing (the next `i2nac-sweep "
            f"run` of the grid recomputes them): {bad}."
        )
    if part.get("continued_from"):
        origin = part["continued_from"]
        lines.append(
            f"Continued from the store `{origin['store']}` (grid {origin['fingerprint']}, "
            f"{origin['episodes']} episodes per run): only the later episodes were computed here."
        )
    return lines


def parts_lines(parts: list[dict[str, Any]]) -> list[str]:
    """The stores a report was written from, a bullet each with its grid and :func:`store_lines`."""
    lines = [
        f"Reported from {len(parts)} store{'s' if len(parts) > 1 else ''} (`manifest.json`: them and the "
        "grid of their sets, whose set numbers `sets.csv` uses):",
        "",
    ]
    return lines + [f"- `{p['store']}` (grid {p['fingerprint']}): " + " ".join(store_lines(p)) for p in parts]


def breakdown_lines(breakdown: dict[str, Any]) -> list[str]:
    """:func:`~sb3_i2nac.sweep.tables.divergence_breakdown`: which quantity diverged first, and the divergent-set
    rate by step size."""
    lines = ["", "## Which quantity diverged first (runs)", ""]
    for algorithm, info in breakdown.items():
        lines.append(f"- {algorithm}: {json.dumps(info['first_quantity_runs'], sort_keys=True)}")
    lines += ["", "## Divergent-set rate by step size", ""]
    for algorithm, info in breakdown.items():
        for key, per_value in info["divergent_rate_by_step_size"].items():
            cells = ", ".join(f"{v}: {100 * r:.0f} %" for v, r in per_value.items())
            lines.append(f"- {algorithm}, {key}: {cells}")
    return lines


def best_set_lines(best: dict[str, list[dict[str, Any]]]) -> list[str]:
    """The three best sets of each group (:func:`~sb3_i2nac.sweep.plateaus.best_sets`) and their final rewards."""
    lines = ["", "## Best sets (final average reward per step, mean of the last 10 % of episodes)", ""]
    for name, members in best.items():
        for m in members[:3]:
            lines.append(
                f"- {name}: alpha={m['alpha']:g}, alpha_v={m['alpha_v']:g}, alpha_theta={m['alpha_theta']:g}, "
                f"beta={m['beta']:g}: {m['final_reward']:.3f}"
            )
    return lines


def final_reward_lines(by_step_size: dict[str, dict[str, dict[str, dict[str, Any]]]]) -> list[str]:
    """:func:`~sb3_i2nac.sweep.tables.final_reward_by_step_size` as a markdown table."""
    lines = [
        "",
        "## Final reward by step size (sets that did not diverge; final: mean of the last 10 % of episodes)",
        "",
        "| group | step size | value | sets | mean final | best final | best set (alpha, alpha_v, alpha_theta) |",
        "|---|---|---:|---:|---:|---:|---|",
    ]
    for name, per_key in by_step_size.items():
        for key, per_value in per_key.items():
            for value, e in per_value.items():
                if not e["sets"]:
                    lines.append(f"| {name} | {key} | {value} | 0 | | | |")
                    continue
                b = e["best_set"]
                lines.append(
                    f"| {name} | {key} | {value} | {e['sets']} | {e['mean_final_reward']:.3f} | "
                    f"{e['best_final_reward']:.3f} | ({b['alpha']:g}, {b['alpha_v']:g}, {b['alpha_theta']:g}) |"
                )
    return lines


def plateau_lines(best: dict[str, list[dict[str, Any]]], episodes: int) -> list[str]:
    """The three best sets of each group, their block means over a run of ``episodes`` and their plateau."""
    blocks, size = block_layout(episodes)
    lines = [
        "",
        f"## Have the best sets plateaued? Mean reward per block of {size} episodes",
        "",
        f"Plateau: the first episode after which every block mean stays within {PLATEAU_TOLERANCE} of the last"
        ' block\'s ("no": still moving in the last block).',
        "",
        "| set | " + " | ".join(f"{i * size + 1}-{(i + 1) * size}" for i in range(blocks)) + " | plateau |",
        "|---|" + "---:|" * (blocks + 1),
    ]
    for name, members in best.items():
        for m in members[:3]:
            label = f"{name} ({m['alpha']:g}, {m['alpha_v']:g}, {m['alpha_theta']:g})"
            plateau = "no" if m["plateau_episode"] is None else str(m["plateau_episode"] + 1)
            lines.append(f"| {label} | " + " | ".join(f"{b:.3f}" for b in m["block_means"]) + f" | {plateau} |")
    return lines


def report_lines(
    grid: Grid,
    parts: list[dict[str, Any]],
    in_place: bool,
    table: list[dict[str, Any]],
    warmup: int,
    breakdown: dict[str, Any],
    best: dict[str, list[dict[str, Any]]],
    by_step_size: dict[str, dict[str, dict[str, dict[str, Any]]]],
    figures: list[Path],
) -> list[str]:
    """The lines of ``table1.md``: the store's shards (``in_place``: the report lies in its one store) or the
    stores it was written from, Table 1, :func:`breakdown_lines`, :func:`best_set_lines`,
    :func:`final_reward_lines`, :func:`plateau_lines` and the figures."""
    lines = [f"# Table 1: rate of divergent sets ({table1_scope(grid.runs, grid.episodes)})", ""]
    lines += store_lines(parts[0]) if in_place else parts_lines(parts)
    lines += [
        "",
        "A set is divergent if any of its runs diverged; interval: Wilson, 95 %, over sets.",
        "",
        *table1_lines(table, warmup),
    ]
    lines += breakdown_lines(breakdown) + best_set_lines(best) + final_reward_lines(by_step_size)
    lines += plateau_lines(best, grid.episodes)
    return lines + ["", "## Figures", ""] + [f"![{p.stem}]({p.name})" for p in figures]
