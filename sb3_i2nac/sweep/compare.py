"""``i2nac-sweep compare DIR... --out OUT``: one Table 1, the paired comparisons and the heat maps over stores.

The paper's grid is run in slices (one store per algorithm, beta rule or critic); what the paper compares
lies across them. This reads only each store's ``sets.csv`` and ``manifest.json`` (what ``docs/results/``
keeps of a store), so it is recomputable from committed files:

- ``table1.md`` / ``table1.csv``: :func:`~sb3_i2nac.sweep.report.table1` over every group of every store;
- ``paired.json`` / the paired tables of ``table1.md``: per (alpha, alpha_v, alpha_theta) triple, which of
  two groups diverged, and where both survive, which ends higher (exact sign test) and by how much (mean
  difference with a bootstrap interval over triples). The engine gives every algorithm of one triple and
  repetition the same theta0, episode starts and noise, so a triple is a paired comparison. Pairs: NTD vs
  each I2NAC beta rule (same critic), the beta rules against each other (same critic), TD(lambda) vs
  implicit critic (same algorithm and beta rule);
- learning speed per beta rule: over the triples where every rule survives, the mean reward over the whole
  run (the area under the curve: a slower learner has less) and the final reward;
- ``heatmap_<group>.png``: alpha x alpha_v cells, one panel per alpha_theta, colour = final reward on one
  scale for all groups, divergent cells crossed out; ``heatmaps.png``: every group's, a row each.
"""

from __future__ import annotations

import csv
import itertools
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from sb3_i2nac.sweep.grid import GridError, parse_grid
from sb3_i2nac.sweep.report import (
    TABLE1_COLUMNS,
    _group_key,
    check_parts,
    read_sets_csv,
    slug,
    table1,
    table1_lines,
    triple,
)
from sb3_i2nac.sweep.stats import bootstrap_mean_interval, sign_test_p

BETA_ORDER = ("alpha", "2alpha", "10alpha", "1")


def _read_stores(folders: list[str | Path]) -> list[tuple[str, dict[str, Any], list[dict[str, Any]]]]:
    """Per store ``(folder, config, rows of sets.csv)``."""
    parts = []
    for folder in map(Path, folders):
        try:
            config = json.loads((folder / "manifest.json").read_text())["config"]
            mine = read_sets_csv(folder / "sets.csv")
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise ValueError(f"{folder}: needs manifest.json and sets.csv of an i2nac-sweep report ({err})") from None
        parts.append((str(folder), config, mine))
    return parts


def load_stores(folders: list[str | Path]) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The rows of every store's ``sets.csv`` (with ``store``: the folder) and the settings they share.

    A group may lie in several stores — parts of one grid run with ``--step-sizes`` (e.g. alpha_theta's first
    four values in one store, the last three in another): their rows are joined. Raises ``ValueError``
    (:func:`~sb3_i2nac.sweep.report.check_parts`) if the stores differ in seed, runs, episodes or learner
    settings (their triples would not be paired), or if two stores hold the same set (group and step-size
    triple)."""
    parts = _read_stores(folders)
    shared = check_parts(parts)
    return [{**r, "store": folder} for folder, _, mine in parts for r in mine], shared


def partly_finished(parts: list[tuple[str, dict[str, Any], list[dict[str, Any]]]]) -> list[dict[str, Any]]:
    """The stores whose ``sets.csv`` holds fewer sets than their grid (a store reported before all its shards
    were finished, or with unusable shard files): ``{"store", "sets", "grid_sets"}`` each."""
    out = []
    for folder, config, rows in parts:
        try:
            grid_sets = len(parse_grid(config).sets)
        except GridError:
            continue  # a config this version cannot read: nothing to count against
        if len(rows) < grid_sets:
            out.append({"store": folder, "sets": len(rows), "grid_sets": grid_sets})
    return out


def paired(a: list[dict[str, Any]], b: list[dict[str, Any]]) -> dict[str, Any]:
    """Group ``b`` against group ``a`` over their common triples (``b_minus_a``: final rewards' difference)."""
    by_a, by_b = {triple(r): r for r in a}, {triple(r): r for r in b}
    common = sorted(set(by_a) & set(by_b))
    div_a = {t: by_a[t]["divergent"] for t in common}
    div_b = {t: by_b[t]["divergent"] for t in common}
    both = [t for t in common if not div_a[t] and not div_b[t]]
    diff = np.array([by_b[t]["final_reward"] - by_a[t]["final_reward"] for t in both])
    higher, lower = int((diff > 0).sum()), int((diff < 0).sum())
    low, high = bootstrap_mean_interval(diff)
    return {
        "triples": len(common),
        "a_divergent": sum(div_a.values()),
        "b_divergent": sum(div_b.values()),
        "only_a_divergent": sum(div_a[t] and not div_b[t] for t in common),
        "only_b_divergent": sum(div_b[t] and not div_a[t] for t in common),
        "both_divergent": sum(div_a[t] and div_b[t] for t in common),
        "both_survive": len(both),
        "b_higher": higher,
        "a_higher": lower,
        "sign_test_p": sign_test_p(higher, lower),
        "mean_b_minus_a": float(diff.mean()) if diff.size else float("nan"),
        "mean_b_minus_a_95ci": [low, high],
    }


def comparison_pairs(groups: dict[str, list[dict[str, Any]]]) -> list[tuple[str, str, str]]:
    """``(kind, a, b)`` for every pair of present groups the paper's claims are about (see the module doc)."""
    info = {name: (rows[0]["beta"] == 0, rows[0]["critic"], rows[0]["beta_rule"]) for name, rows in groups.items()}
    pairs = []
    for a, b in itertools.permutations(groups, 2):
        (ntd_a, critic_a, rule_a), (ntd_b, critic_b, rule_b) = info[a], info[b]
        if ntd_a and not ntd_b and critic_a == critic_b:
            pairs.append(("NTD vs I2NAC", a, b))
        elif not ntd_a and not ntd_b and critic_a == critic_b and _rule_rank(rule_a) < _rule_rank(rule_b):
            pairs.append(("beta rules", a, b))
        elif ntd_a == ntd_b and rule_a == rule_b and critic_a == "td" and critic_b != "td":
            pairs.append(("critic", a, b))
    order = {"NTD vs I2NAC": 0, "beta rules": 1, "critic": 2}
    return sorted(pairs, key=lambda p: order[p[0]])


def _rule_rank(rule: str) -> tuple[int, str]:
    return (BETA_ORDER.index(rule), rule) if rule in BETA_ORDER else (len(BETA_ORDER), rule)


def learning_speed(groups: dict[str, list[dict[str, Any]]]) -> dict[str, dict[str, Any]]:
    """Per critic, the I2NAC beta rules over the triples where all of them survive: mean reward over the run
    (mean of the block means: the area under the learning curve) and final reward, each with a bootstrap
    interval over triples, and the paired difference of the area to beta = alpha's."""
    out: dict[str, dict[str, Any]] = {}
    by_critic: dict[str, dict[str, list]] = defaultdict(dict)
    for name, rows in groups.items():
        if rows[0]["beta"] != 0:
            by_critic[rows[0]["critic"]][name] = rows
    for critic, rules in by_critic.items():
        if len(rules) < 2:
            continue
        alive = [{triple(r): r for r in rows if not r["divergent"]} for rows in rules.values()]
        common = sorted(set.intersection(*(set(a) for a in alive)))
        if not common:
            continue
        entry: dict[str, Any] = {"triples": len(common), "rules": {}}
        reference = None
        ordered = sorted(zip(rules, alive, strict=True), key=lambda pair: _rule_rank(rules[pair[0]][0]["beta_rule"]))
        for name, by in ordered:
            area = np.array([np.mean(by[t]["blocks"]) for t in common])
            final = np.array([by[t]["final_reward"] for t in common])
            rule = {
                "mean_reward_over_run": float(area.mean()),
                "mean_reward_over_run_95ci": list(bootstrap_mean_interval(area)),
                "final_reward": float(final.mean()),
                "final_reward_95ci": list(bootstrap_mean_interval(final)),
            }
            if reference is None:
                reference = (name, area)
            else:
                diff = area - reference[1]
                rule[f"area_minus_{reference[0]}"] = float(diff.mean())
                rule[f"area_minus_{reference[0]}_95ci"] = list(bootstrap_mean_interval(diff))
            entry["rules"][name] = rule
        out[critic] = entry
    return out


def _heat_row(plt: Any, axes: Any, rows: list[dict[str, Any]], vmin: float, vmax: float) -> Any:
    """One group's panels (one per alpha_theta): alpha x alpha_v cells, divergent ones grey and crossed out."""
    alphas = sorted({r["alpha"] for r in rows}, reverse=True)
    alpha_vs = sorted({r["alpha_v"] for r in rows}, reverse=True)
    thetas = sorted({r["alpha_theta"] for r in rows}, reverse=True)
    by = {triple(r): r for r in rows}
    image = None
    for ax, theta in zip(axes, thetas, strict=False):
        cells = np.full((len(alphas), len(alpha_vs)), np.nan)
        for i, a in enumerate(alphas):
            for j, av in enumerate(alpha_vs):
                r = by.get((a, av, theta))
                if r is None:
                    continue
                if r["divergent"]:
                    ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, color="0.85"))
                    ax.plot(j, i, marker="x", color="0.45", ms=5, mew=1)
                else:
                    cells[i, j] = r["final_reward"]
        image = ax.imshow(cells, vmin=vmin, vmax=vmax, cmap="viridis", aspect="equal")
        ax.set_title(f"alpha_theta={theta:g}", fontsize=8)
        ax.set_xticks(range(len(alpha_vs)), [f"{v:g}" for v in alpha_vs], rotation=90, fontsize=6)
        ax.set_yticks(range(len(alphas)), [f"{v:g}" for v in alphas], fontsize=6)
        ax.set_xlabel("alpha_v", fontsize=7)
    for ax in axes[len(thetas) :]:
        ax.axis("off")
    return image


def plot_heatmaps(groups: dict[str, list[dict[str, Any]]], out: Path) -> list[Path]:
    """One PNG per group (``heatmap_<group>.png``) and all groups in one (``heatmaps.png``, a row each): alpha
    (rows) x alpha_v (columns) per alpha_theta panel, colour = final reward on one scale for every group,
    divergent sets crossed out (grey)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    finals = [r["final_reward"] for rows in groups.values() for r in rows if not r["divergent"]]
    vmin, vmax = (min(finals), max(finals)) if finals else (-1.0, 1.0)
    width = max(len({r["alpha_theta"] for r in rows}) for rows in groups.values())

    def title(name: str, rows: list[dict[str, Any]]) -> str:
        return f"{name}: final reward per set; x = divergent ({sum(r['divergent'] for r in rows)} of {len(rows)} sets)"

    paths = []
    for name, rows in groups.items():
        fig, axes = plt.subplots(1, width, figsize=(2.1 * width + 1.2, 2.6), squeeze=False)
        image = _heat_row(plt, axes[0], rows, vmin, vmax)
        axes[0][0].set_ylabel("alpha", fontsize=7)
        fig.suptitle(title(name, rows), fontsize=9)
        fig.colorbar(image, ax=axes[0].tolist(), shrink=0.8, label="final reward")
        path = out / f"heatmap_{slug(name)}.png"
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        paths.append(path)
    if len(groups) > 1:
        fig, axes = plt.subplots(len(groups), width, figsize=(2.1 * width + 1.2, 2.7 * len(groups)), squeeze=False)
        fig.subplots_adjust(hspace=0.55)
        for row_axes, (name, rows) in zip(axes, groups.items(), strict=True):
            image = _heat_row(plt, row_axes, rows, vmin, vmax)
            row_axes[0].set_ylabel(f"{name}\n\nalpha", fontsize=8)
            row_axes[width // 2].text(
                0.5, 1.25, title(name, rows), transform=row_axes[width // 2].transAxes, ha="center", fontsize=9
            )
        fig.colorbar(image, ax=axes.ravel().tolist(), shrink=0.6, label="final reward")
        path = out / "heatmaps.png"
        fig.savefig(path, dpi=100, bbox_inches="tight")
        plt.close(fig)
        paths.append(path)
    return paths


def _pair_lines(results: list[dict[str, Any]]) -> list[str]:
    lines = [
        "| comparison | A | B | triples | divergent: only A / only B / both | both survive | B higher / A higher "
        "(sign test p) | mean final B - A [95 % bootstrap] |",
        "|---|---|---|---:|---:|---:|---:|---:|",
    ]
    for p in results:
        low, high = p["mean_b_minus_a_95ci"]
        lines.append(
            f"| {p['kind']} | {p['a']} | {p['b']} | {p['triples']} | {p['only_a_divergent']} / "
            f"{p['only_b_divergent']} / {p['both_divergent']} | {p['both_survive']} | {p['b_higher']} / "
            f"{p['a_higher']} (p = {p['sign_test_p']:.2g}) | {p['mean_b_minus_a']:+.3f} [{low:+.3f}, {high:+.3f}] |"
        )
    return lines


def write_comparison(folders: list[str | Path], out: str | Path) -> dict[str, Any]:
    """Write ``table1.md``, ``table1.csv``, ``paired.json`` and the heat maps of the stores into ``out``."""
    parts = _read_stores(folders)
    shared = check_parts(parts)
    rows = [{**r, "store": folder} for folder, _, mine in parts for r in mine]
    partial = partly_finished(parts)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    warmup = int((shared["learner"] or {}).get("warmup_episodes", 100))
    table = table1(rows, warmup)
    with open(out / "table1.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(TABLE1_COLUMNS))
        writer.writeheader()
        writer.writerows(table)
    groups: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[_group_key(r)].append(r)
    pairs = [{"kind": kind, "a": a, "b": b, **paired(groups[a], groups[b])} for kind, a, b in comparison_pairs(groups)]
    speed = learning_speed(groups)
    figures = plot_heatmaps(groups, out)
    stores = sorted({r["store"] for r in rows})
    lines = [
        f"# Table 1 over {len(stores)} stores ({shared['runs']} runs per set, {shared['episodes']} episodes per run)",
        "",
        "Stores: " + ", ".join(f"`{s}`" for s in stores) + ".",
        "",
        *(
            f"**Partly finished**: `{p['store']}` reports {p['sets']} of its grid's {p['grid_sets']} sets; the "
            "missing sets are in no table or pair below."
            for p in partial
        ),
        *([""] if partial else []),
        "A set is divergent if any of its runs diverged; interval: Wilson, 95 %, over sets.",
        "",
        *table1_lines(table, warmup),
        "",
        "## Paired comparisons per (alpha, alpha_v, alpha_theta)",
        "",
        "Same theta0, episode starts and noise for every group of one triple and repetition. Final reward: a set's "
        "mean over runs of its last 10 % of episodes; interval: bootstrap over triples.",
        "",
        *_pair_lines(pairs),
    ]
    for critic, entry in speed.items():
        lines += [
            "",
            f"## Learning speed per beta rule (critic {critic}; the {entry['triples']} triples where every rule "
            "survives)",
            "",
            "| group | mean reward over the run [95 %] | final reward [95 %] | area minus the first rule's [95 %] |",
            "|---|---:|---:|---:|",
        ]
        for name, r in entry["rules"].items():
            diff = next((k for k in r if k.startswith("area_minus_") and not k.endswith("_95ci")), None)
            cell = "" if diff is None else f"{r[diff]:+.3f} [{r[diff + '_95ci'][0]:+.3f}, {r[diff + '_95ci'][1]:+.3f}]"
            lines.append(
                f"| {name} | {r['mean_reward_over_run']:.3f} [{r['mean_reward_over_run_95ci'][0]:.3f}, "
                f"{r['mean_reward_over_run_95ci'][1]:.3f}] | {r['final_reward']:.3f} [{r['final_reward_95ci'][0]:.3f}, "
                f"{r['final_reward_95ci'][1]:.3f}] | {cell} |"
            )
    lines += ["", "## Heat maps", ""] + [f"![{p.stem}]({p.name})" for p in figures]
    (out / "table1.md").write_text("\n".join(lines) + "\n")
    summary = {"stores": stores, "table1": table, "paired": pairs, "learning_speed": speed}
    if partial:
        summary["partly_finished"] = partial
    (out / "paired.json").write_text(json.dumps(summary, indent=2) + "\n")
    return {**summary, "partly_finished": partial, "figures": [str(p) for p in figures]}
