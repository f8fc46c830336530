"""``i2nac-sweep compare DIR... --out OUT``: one Table 1, the paired comparisons and the heat maps over stores.

The paper's grid is run in slices (one store per algorithm, beta rule or critic); what the paper compares
lies across them. This reads only each store's ``sets.csv`` and ``manifest.json`` (what ``docs/results/``
keeps of a store), so it is recomputable from committed files:

- ``table1.md`` / ``table1.csv``: :func:`~sb3_i2nac.sweep.tables.table1` over every group of every store;
- ``paired.json`` / the paired tables of ``table1.md``: per (alpha, alpha_v, alpha_theta) triple, which of
  two groups diverged, and where both survive, which ends higher (exact sign test) and by how much (mean
  difference with a bootstrap interval over triples). The engine gives every algorithm of one triple and
  repetition the same theta0, episode starts and noise, so a triple is a paired comparison. Pairs: NTD vs
  each I2NAC beta rule (same critic), the beta rules against each other (same critic), TD(lambda) vs
  implicit critic (same algorithm and beta rule);
- learning speed per beta rule: over the triples where every rule survives, the mean reward over the whole
  run (the area under the curve: a slower learner has less) and the final reward;
- ``heatmap_<group>.png``: alpha x alpha_v cells, one panel per alpha_theta, colour = final reward on one
  fixed scale (:data:`HEATMAP_RANGE`, the same in every folder), a divergent cell grey if its first divergence
  was in the warm-up and orange if after it, with the number of its runs that diverged; ``heatmaps.png``: every
  group's, a row each.

With ``paper=True`` (``--paper``) also what the paper prints, from the same files: ``sets.csv`` (every group's
rows, each with its store), ``curves_blocks_<group>.png`` (every set's learning curve, the mean over its runs
per block of episodes as ``sets.csv`` holds it, up to the first block in which a run diverged: the form of the
paper's Figs. 1-5) and the divergent-set rate per step-size value with its Wilson interval
(``divergence_by_step_size.csv`` / ``.png``); with ``slices`` (``--slice alpha_v=V alpha_theta=T``) one
figure per (alpha_v, alpha_theta) slice: every group's curves at each alpha on shared axes, and the final
reward against alpha.
"""

from __future__ import annotations

import csv
import itertools
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from sb3_i2nac.sweep.figures import draw_set_panels, slug
from sb3_i2nac.sweep.grid import GridError, parse_grid
from sb3_i2nac.sweep.parts import check_parts
from sb3_i2nac.sweep.rows import STEP_SIZES, block_layout, by_group, read_sets_csv, triple
from sb3_i2nac.sweep.stats import Z95, bootstrap_mean_interval, sign_test_p, wilson_interval
from sb3_i2nac.sweep.tables import table1, table1_lines, table1_scope, write_table1_csv

BETA_ORDER = ("alpha", "2alpha", "10alpha", "1")

#: the colour scale of every heat map (final average reward per step), fixed so that folders compare by eye
HEATMAP_RANGE = (-0.5, 1.0)
#: a divergent heat-map cell's colour: first divergence during the warm-up, after it
DIVERGED_COLOURS = {"warm-up": "0.55", "after": "#f6b26b"}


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
    (:func:`~sb3_i2nac.sweep.parts.check_parts`) if the stores differ in seed, runs, episodes or learner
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


def run_noise(a: dict[str, Any], b: dict[str, Any], runs: int) -> float:
    """The standard error of one triple's final-reward difference ``b - a`` from its two sets' run-to-run
    spread: ``sqrt((s_a^2 + s_b^2) / n)`` with each ``s`` the sample s.d. over the ``n = runs`` runs (``sets.csv``'s
    ``final_reward_std`` is the population s.d., so ``s^2 / n = std^2 / (n - 1)``). The runs of a triple are
    paired across groups (same theta0, starts, noise); per-run finals are not in ``sets.csv``, so the pairing's
    covariance is left out."""
    return float(np.hypot(a["final_reward_std"], b["final_reward_std"]) / np.sqrt(runs - 1))


def paired(a: list[dict[str, Any]], b: list[dict[str, Any]], runs: int | None = None) -> dict[str, Any]:
    """Group ``b`` against group ``a`` over their common triples (``b_minus_a``: final rewards' difference):
    divergence counts; where both survive the sign test (exact, two-sided, ties dropped), the mean difference
    with its percentile bootstrap interval over triples (:func:`~sb3_i2nac.sweep.stats.bootstrap_mean_interval`:
    10 000 resamples, seed 0), the median difference and, given ``runs``, how many triples' difference exceeds
    1.96 times its own run noise (:func:`run_noise`) either way."""
    by_a, by_b = {triple(r): r for r in a}, {triple(r): r for r in b}
    common = sorted(set(by_a) & set(by_b))
    div_a = {t: by_a[t]["divergent"] for t in common}
    div_b = {t: by_b[t]["divergent"] for t in common}
    both = [t for t in common if not div_a[t] and not div_b[t]]
    diff = np.array([by_b[t]["final_reward"] - by_a[t]["final_reward"] for t in both])
    higher, lower = int((diff > 0).sum()), int((diff < 0).sum())
    low, high = bootstrap_mean_interval(diff)
    noise = {}
    if runs is not None and runs > 1:
        se = np.array([run_noise(by_a[t], by_b[t], runs) for t in both])
        beyond = np.abs(diff) > Z95 * se  # a difference with no run spread at all (se 0) counts if not a tie
        noise = {
            "b_higher_beyond_run_noise": int((beyond & (diff > 0)).sum()),
            "a_higher_beyond_run_noise": int((beyond & (diff < 0)).sum()),
        }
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
        "median_b_minus_a": float(np.median(diff)) if diff.size else float("nan"),
        **noise,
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


def _heat_row(
    plt: Any, axes: Any, rows: list[dict[str, Any]], warmup: int, labels: bool = True, first: bool = True
) -> Any:
    """One group's panels (one per alpha_theta): alpha x alpha_v cells coloured by final reward on
    :data:`HEATMAP_RANGE`; a divergent cell grey (its first divergence in the warm-up, episode < ``warmup``) or
    orange (after it), with the number of its runs that diverged. Tick labels: alpha only on the first panel
    (none that could run into the panel to its left); alpha_v below every panel if ``labels``."""
    vmin, vmax = HEATMAP_RANGE
    alphas = sorted({r["alpha"] for r in rows}, reverse=True)
    alpha_vs = sorted({r["alpha_v"] for r in rows}, reverse=True)
    thetas = sorted({r["alpha_theta"] for r in rows}, reverse=True)
    by = {triple(r): r for r in rows}
    image = None
    for k, (ax, theta) in enumerate(zip(axes, thetas, strict=False)):
        cells = np.full((len(alphas), len(alpha_vs)), np.nan)
        for i, a in enumerate(alphas):
            for j, av in enumerate(alpha_vs):
                r = by.get((a, av, theta))
                if r is None:
                    continue
                if r["divergent"]:
                    when = "warm-up" if r["first_diverged_episode"] < warmup else "after"
                    ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, color=DIVERGED_COLOURS[when], lw=0))
                    colour = "white" if when == "warm-up" else "black"
                    ax.text(j, i, str(r["diverged_runs"]), ha="center", va="center", fontsize=5, color=colour)
                else:
                    cells[i, j] = r["final_reward"]
        image = ax.imshow(cells, vmin=vmin, vmax=vmax, cmap="viridis", aspect="equal")
        ax.set_title(f"alpha_theta={theta:g}", fontsize=8)
        ax.set_xticks(range(len(alpha_vs)), [f"{v:g}" for v in alpha_vs] if labels else [], rotation=90, fontsize=6)
        ax.set_yticks(range(len(alphas)), [f"{v:g}" for v in alphas] if first and k == 0 else [], fontsize=6)
        if labels:
            ax.set_xlabel("alpha_v", fontsize=7)
    for ax in axes[len(thetas) :]:
        ax.axis("off")
    return image


def _colour_bar(fig: Any, image: Any, axes: list[Any], values: list[float], shrink: float) -> None:
    """The heat maps' colour bar on :data:`HEATMAP_RANGE`, with an arrow at an end some value lies beyond."""
    vmin, vmax = HEATMAP_RANGE
    below, above = any(v < vmin for v in values), any(v > vmax for v in values)
    extend = {(False, False): "neither", (True, False): "min", (False, True): "max", (True, True): "both"}
    fig.colorbar(image, ax=axes, shrink=shrink, extend=extend[(below, above)], label="final reward")


def _heat_legend(runs: int) -> str:
    return (
        f"colour: final reward ({HEATMAP_RANGE[0]:g} to {HEATMAP_RANGE[1]:g} in every folder); divergent: the number "
        f"of its {runs} runs that diverged, grey if the set's first divergence was in the warm-up, orange if after"
    )


def plot_heatmaps(groups: dict[str, list[dict[str, Any]]], out: Path, warmup: int = 100, runs: int = 10) -> list[Path]:
    """One PNG per group (``heatmap_<group>.png``) and all groups in one (``heatmaps.png``, a row each): alpha
    (rows) x alpha_v (columns) per alpha_theta panel, colour = final reward on :data:`HEATMAP_RANGE` (the same
    in every folder), divergent sets grey (first divergence during the warm-up) or orange (after), each with the
    number of its ``runs`` runs that diverged."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    finals = [r["final_reward"] for rows in groups.values() for r in rows if not r["divergent"]]
    width = max(len({r["alpha_theta"] for r in rows}) for rows in groups.values())

    def title(name: str, rows: list[dict[str, Any]]) -> str:
        return f"{name}: final reward per set ({sum(r['divergent'] for r in rows)} of {len(rows)} sets divergent)"

    paths = []
    for name, rows in groups.items():
        fig, axes = plt.subplots(1, width, figsize=(1.9 * width + 1.6, 2.9), squeeze=False)
        fig.subplots_adjust(wspace=0.08)
        image = _heat_row(plt, axes[0], rows, warmup)
        axes[0][0].set_ylabel("alpha", fontsize=7)
        fig.suptitle(f"{title(name, rows)}\n{_heat_legend(runs)}", fontsize=8, y=1.04)
        _colour_bar(fig, image, axes[0].tolist(), finals, 0.8)
        path = out / f"heatmap_{slug(name)}.png"
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        paths.append(path)
    if len(groups) > 1:
        fig, axes = plt.subplots(len(groups), width, figsize=(1.9 * width + 1.6, 2.5 * len(groups)), squeeze=False)
        fig.subplots_adjust(hspace=0.5, wspace=0.08)
        for k, (row_axes, (name, rows)) in enumerate(zip(axes, groups.items(), strict=True)):
            image = _heat_row(plt, row_axes, rows, warmup, labels=k == len(groups) - 1)
            row_axes[0].set_ylabel(f"{name}\n\nalpha", fontsize=8)
            row_axes[width // 2].text(
                0.5, 1.3, title(name, rows), transform=row_axes[width // 2].transAxes, ha="center", fontsize=9
            )
        fig.suptitle(_heat_legend(runs), fontsize=8, y=0.94 if len(groups) > 2 else 1.0)
        _colour_bar(fig, image, axes.ravel().tolist(), finals, 0.6)
        path = out / "heatmaps.png"
        fig.savefig(path, dpi=100, bbox_inches="tight")
        plt.close(fig)
        paths.append(path)
    return paths


def parse_slice(items: list[str]) -> tuple[float, float]:
    """``["alpha_v=5e-3", "alpha_theta=5e-6"]`` (either order) -> ``(5e-3, 5e-6)``; ``ValueError`` otherwise."""
    values: dict[str, float] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or key not in ("alpha_v", "alpha_theta") or key in values:
            raise ValueError(f"--slice: expected alpha_v=V alpha_theta=T, got {' '.join(items)!r}")
        try:
            values[key] = float(value)
        except ValueError:
            raise ValueError(f"--slice {key}: {value!r} is not a number") from None
    if set(values) != {"alpha_v", "alpha_theta"}:
        raise ValueError(f"--slice: expected alpha_v=V alpha_theta=T, got {' '.join(items)!r}")
    return values["alpha_v"], values["alpha_theta"]


#: the columns of ``divergence_by_step_size.csv`` (:func:`divergence_by_step_size`)
BY_STEP_SIZE_COLUMNS = ("group", "step_size", "value", "sets", "divergent_sets", "rate", "rate_low", "rate_high")


def divergence_by_step_size(groups: dict[str, list[dict[str, Any]]]) -> list[dict[str, Any]]:
    """Per group, step size (alpha, alpha_v, alpha_theta) and value: the sets at that value (over the other
    two step sizes), how many diverged, the rate and its Wilson 95 % interval (the sets at the value are the
    trials: the interval describes the spread over the grid's cells, not a sample)."""
    out = []
    for name, rows in groups.items():
        for key in STEP_SIZES:
            for value in sorted({r[key] for r in rows}, reverse=True):
                members = [r for r in rows if r[key] == value]
                k = sum(r["divergent"] for r in members)
                low, high = wilson_interval(k, len(members))
                out.append(
                    {
                        "group": name,
                        "step_size": key,
                        "value": value,
                        "sets": len(members),
                        "divergent_sets": k,
                        "rate": k / len(members),
                        "rate_low": low,
                        "rate_high": high,
                    }
                )
    return out


def plot_divergence_by_step_size(table: list[dict[str, Any]], out: Path) -> Path:
    """``divergence_by_step_size.png``: one panel per step size, the divergent-set rate against its value, a
    line per group with its Wilson 95 % band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(STEP_SIZES), figsize=(4.0 * len(STEP_SIZES), 3.4), sharey=True)
    groups = list(dict.fromkeys(t["group"] for t in table))
    for ax, key in zip(axes, STEP_SIZES, strict=True):
        for k, name in enumerate(groups):
            mine = sorted((t for t in table if t["group"] == name and t["step_size"] == key), key=lambda t: t["value"])
            x = [t["value"] for t in mine]
            style = {"marker": "osD^v<>"[k % 7], "ms": 7 - 0.8 * (k % 5), "ls": ("-", "--", "-.", ":")[k % 4]}
            (line,) = ax.plot(x, [t["rate"] for t in mine], lw=1.2, label=name, zorder=3 + k, mfc="none", **style)
            low, high = [t["rate_low"] for t in mine], [t["rate_high"] for t in mine]
            ax.fill_between(x, low, high, color=line.get_color(), alpha=0.12, lw=0)
        ax.set_xscale("log")
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel(key, fontsize=9)
        sets = {t["sets"] for t in table if t["step_size"] == key}
        ax.set_title(f"per {key} value ({'/'.join(map(str, sorted(sets)))} sets each)", fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("divergent sets (any run diverged)", fontsize=9)
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, fontsize=8, loc="lower center", ncol=min(len(names), 5), frameon=False)
    fig.suptitle(
        "Divergent-set rate against each step size; band: Wilson 95 % over the sets at the value (the grid's cells; "
        "lines that coincide are drawn one over another)",
        fontsize=9,
    )
    fig.tight_layout(rect=(0, 0.09, 1, 1))
    path = out / "divergence_by_step_size.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _block_x(blocks: int, size: int) -> np.ndarray:
    """The episode at the middle of each block (1-based episodes)."""
    return (np.arange(blocks) + 0.5) * size + 0.5


def plot_block_curves(groups: dict[str, list[dict[str, Any]]], out: Path, episodes: int, warmup: int) -> list[Path]:
    """``curves_blocks_<group>.png`` per group, the paper's Figs. 1-5 from ``sets.csv``: one panel per alpha_theta,
    every set's learning curve (its mean over runs of the average reward per step, per block of episodes, drawn at
    the blocks' middles) up to the first block in which any of its runs diverged; an x at that episode, and a rug
    of every set's first divergence at the bottom; the warm-up shaded; one y-range for all panels."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    blocks, size = block_layout(episodes)
    x_all = _block_x(blocks, size)
    paths = []
    for name, members in groups.items():
        thetas = sorted({r["alpha_theta"] for r in members}, reverse=True)
        cols = min(4, len(thetas))
        nrows = -(-len(thetas) // cols)
        fig, axes = plt.subplots(nrows, cols, figsize=(3.4 * cols, 2.6 * nrows + 0.7), squeeze=False, sharey=True)
        draw_set_panels(axes, members, thetas, warmup, episodes, lw=0.7, alpha=0.7,
                        curve=lambda r: (x_all[: len(r["blocks"])], np.asarray(r["blocks"])))  # fmt: skip
        divergent = sum(r["divergent"] for r in members)
        fig.suptitle(
            f"{name}: {len(members)} sets, {divergent} divergent ({100 * divergent / len(members):.1f} %)\nevery set: "
            f"mean over its runs per block of {size} episodes, up to the first block in which a run diverged; x and "
            "bottom ticks: first divergence; grey: warm-up",
            fontsize=9,
        )
        fig.tight_layout()
        path = out / f"curves_blocks_{slug(name)}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths


def slice_name(alpha_v: float, alpha_theta: float) -> str:
    """``slice_alpha_v-0.005_alpha_theta-5e-06``: the file name (without ``.png``) of a slice's figure."""
    return f"slice_alpha_v-{alpha_v:g}_alpha_theta-{alpha_theta:g}"


def plot_slice(
    groups: dict[str, list[dict[str, Any]]], out: Path, alpha_v: float, alpha_theta: float, episodes: int, runs: int
) -> Path:
    """One (alpha_v, alpha_theta) slice: a panel per alpha, every group's curve in it (block means, as
    :func:`plot_block_curves`; one colour per group in every panel; an x where a run diverged, at the bottom for a
    set with no complete block; at the last block a bar of +-1 s.d. of the runs' final rewards, the only spread
    over runs ``sets.csv`` holds), all panels on shared axes; and a last panel with every group's final reward
    against alpha (bars: +-1 s.d. over runs; divergent alphas marked x at the bottom)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    blocks, size = block_layout(episodes)
    x_all = _block_x(blocks, size)
    chosen = {name: {r["alpha"]: r for r in rows if r["alpha_v"] == alpha_v and r["alpha_theta"] == alpha_theta}
              for name, rows in groups.items()}  # fmt: skip
    chosen = {name: by_alpha for name, by_alpha in chosen.items() if by_alpha}
    if not chosen:
        raise ValueError(f"--slice alpha_v={alpha_v:g} alpha_theta={alpha_theta:g}: no set of any group there")
    alphas = sorted({a for by_alpha in chosen.values() for a in by_alpha}, reverse=True)
    colours = {name: f"C{k}" for k, name in enumerate(chosen)}
    cols = min(4, len(alphas) + 1)
    nrows = -(-(len(alphas) + 1) // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(3.3 * cols, 2.7 * nrows + 0.8), squeeze=False)
    flat = list(axes.flat)
    values = [v for by_alpha in chosen.values() for r in by_alpha.values() for v in r["blocks"]]
    values += [r["final_reward"] + s * r["final_reward_std"] for by_alpha in chosen.values()
               for r in by_alpha.values() if not r["divergent"] for s in (-1, 1)]  # fmt: skip
    low, high = (min(values), max(values)) if values else (-1.0, 1.0)
    pad = 0.08 * max(high - low, 0.1)
    for ax, alpha in zip(flat, alphas, strict=False):
        for k, (name, by_alpha) in enumerate(chosen.items()):
            r = by_alpha.get(alpha)
            if r is None:
                continue
            y = np.asarray(r["blocks"])
            ax.plot(x_all[: len(y)], y, lw=1.2, color=colours[name], label=name)
            if r["divergent"]:
                at = y[-1] if len(y) else low - 0.4 * pad
                ax.plot([r["first_diverged_episode"] + 1], [at], marker="x", ms=7, mew=1.6, color=colours[name])
            else:
                x_end = x_all[-1] + (k - (len(chosen) - 1) / 2) * 0.06 * size
                ax.errorbar([x_end], [r["final_reward"]], yerr=[r["final_reward_std"]], color=colours[name], capsize=2)
        dead = [name for name, by_alpha in chosen.items() if alpha in by_alpha and by_alpha[alpha]["divergent"]]
        ax.set_title(f"alpha={alpha:g}" + (f" (divergent: {', '.join(dead)})" if dead else ""), fontsize=7)
        ax.set_xlim(-0.02 * episodes, episodes * 1.04)
        ax.set_ylim(low - pad, high + pad)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        ax.set_xlabel("episode", fontsize=7)
    for row in axes:
        row[0].set_ylabel("average reward per step", fontsize=7)
    last = flat[len(alphas)]
    for k, (name, by_alpha) in enumerate(chosen.items()):
        mine = [by_alpha[a] for a in sorted(by_alpha)]  # a divergent alpha breaks the line (nan)
        final = [np.nan if r["divergent"] else r["final_reward"] for r in mine]
        spread = [np.nan if r["divergent"] else r["final_reward_std"] for r in mine]
        last.errorbar([r["alpha"] for r in mine], final, yerr=spread, marker="o", ms=3, lw=1.2, capsize=2,
                      color=colours[name], label=name)  # fmt: skip
        dead = [r["alpha"] for r in mine if r["divergent"]]
        bottom = low - pad - 0.05 * (k + 1) * (high - low)
        last.plot(dead, [bottom] * len(dead), "x", ms=6, mew=1.5, color=colours[name])
    last.set_xscale("log")
    last.set_ylim(low - pad - 0.05 * (len(chosen) + 1) * (high - low), high + pad)
    last.set_xlabel("alpha", fontsize=7)
    last.set_title("final reward against alpha (x: divergent)", fontsize=7)
    last.tick_params(labelsize=7)
    last.grid(alpha=0.3)
    handles, names = last.get_legend_handles_labels()
    fig.legend(handles, names, fontsize=7, loc="lower center", ncol=min(len(names), 5), frameon=False)
    for ax in flat[len(alphas) + 1 :]:
        ax.axis("off")
    fig.suptitle(
        f"alpha_v = {alpha_v:g}, alpha_theta = {alpha_theta:g}, every alpha: each set's mean over its {runs} runs per "
        f"block of {size} episodes, cut at the first block in which a run diverged (x)\nbars: +-1 s.d. of the runs' "
        "final rewards (mean of the last 10 % of episodes; the only spread over runs sets.csv holds)",
        fontsize=8,
    )
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    path = out / f"{slice_name(alpha_v, alpha_theta)}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_joined_sets_csv(folders: list[str | Path], path: Path) -> int:
    """Every store's ``sets.csv`` rows, as written there, in one file with a first column ``store`` (the folder
    as given; ``set`` stays that store's set number): returns the rows written."""
    header: list[str] = ["store"]
    rows: list[dict[str, str]] = []
    for folder in folders:
        with open(Path(folder) / "sets.csv", newline="") as fh:
            reader = csv.DictReader(fh)
            header += [k for k in reader.fieldnames or [] if k not in header]
            rows += [{"store": str(folder), **raw} for raw in reader]
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=header, restval="")
        writer.writeheader()
        writer.writerows(rows)
    return len(rows)


def _pair_lines(results: list[dict[str, Any]]) -> list[str]:
    lines = [
        "| comparison | A | B | triples | divergent: only A / only B / both | both survive | B higher / A higher "
        "(sign test p) | mean final B - A [95 % bootstrap] | median B - A | beyond run noise: B higher / A higher |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for p in results:
        low, high = p["mean_b_minus_a_95ci"]
        noise = (
            f"{p['b_higher_beyond_run_noise']} / {p['a_higher_beyond_run_noise']}"
            if "b_higher_beyond_run_noise" in p
            else ""
        )
        lines.append(
            f"| {p['kind']} | {p['a']} | {p['b']} | {p['triples']} | {p['only_a_divergent']} / "
            f"{p['only_b_divergent']} / {p['both_divergent']} | {p['both_survive']} | {p['b_higher']} / "
            f"{p['a_higher']} (p = {p['sign_test_p']:.2g}) | {p['mean_b_minus_a']:+.3f} [{low:+.3f}, {high:+.3f}] | "
            f"{p['median_b_minus_a']:+.3f} | {noise} |"
        )
    return lines


#: what ``table1.md`` says of the statistics (the code's recipes: :mod:`sb3_i2nac.sweep.stats`, :func:`paired`)
STATISTICS_NOTE = (
    "The grid is a fixed design (every combination of the listed step sizes), not a sample: an interval over "
    "sets or triples describes the spread over the grid's cells. Rates: Wilson score interval, 95 %, the sets "
    "the trials. Paired: the exact two-sided sign test (ties dropped); the mean difference with a percentile "
    "bootstrap interval over triples (10 000 resamples, numpy default_rng seed 0); the median difference; "
    '"beyond run noise": triples whose difference exceeds 1.96 times its standard error from the two sets\' '
    "run-to-run s.d. (sample s.d. over the runs; the runs' pairing left out, as sets.csv holds no per-run "
    "finals). p-values are not adjusted for the number of pairs in this table."
)


def write_comparison(
    folders: list[str | Path],
    out: str | Path,
    paper: bool = False,
    slices: list[tuple[float, float]] | tuple = (),
) -> dict[str, Any]:
    """Write ``table1.md``, ``table1.csv``, ``paired.json`` and the heat maps of the stores into ``out``; with
    ``paper`` also ``sets.csv``, the block-mean learning curves of every group and the divergent-set rate per
    step size (``divergence_by_step_size.csv`` / ``.png``); a figure per ``(alpha_v, alpha_theta)`` of ``slices``
    (see the module doc)."""
    parts = _read_stores(folders)
    shared = check_parts(parts)
    rows = [{**r, "store": folder} for folder, _, mine in parts for r in mine]
    partial = partly_finished(parts)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    warmup = int((shared["learner"] or {}).get("warmup_episodes", 100))
    runs, episodes = int(shared["runs"]), int(shared["episodes"])
    table = table1(rows, warmup)
    write_table1_csv(table, out / "table1.csv")
    groups = by_group(rows)
    pairs = [
        {"kind": kind, "a": a, "b": b, **paired(groups[a], groups[b], runs)} for kind, a, b in comparison_pairs(groups)
    ]
    speed = learning_speed(groups)
    figures = plot_heatmaps(groups, out, warmup, runs)
    paper_figures: list[Path] = []
    by_step_size: list[dict[str, Any]] = []
    if paper:
        write_joined_sets_csv([folder for folder, _, _ in parts], out / "sets.csv")
        by_step_size = divergence_by_step_size(groups)
        with open(out / "divergence_by_step_size.csv", "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(BY_STEP_SIZE_COLUMNS))
            writer.writeheader()
            writer.writerows(by_step_size)
        paper_figures += plot_block_curves(groups, out, episodes, warmup)
        paper_figures.append(plot_divergence_by_step_size(by_step_size, out))
    for alpha_v, alpha_theta in slices:
        paper_figures.append(plot_slice(groups, out, alpha_v, alpha_theta, episodes, runs))
    stores = sorted({r["store"] for r in rows})
    lines = [
        f"# Table 1 over {len(stores)} stores ({table1_scope(runs, episodes)})",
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
        "mean over runs of its last 10 % of episodes.",
        "",
        STATISTICS_NOTE,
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
    if by_step_size:
        lines += ["", "## Divergent-set rate by step size (Wilson 95 % over the sets at each value)", ""]
        for name in groups:
            for key in STEP_SIZES:
                cells = ", ".join(
                    f"{t['value']:g}: {t['divergent_sets']}/{t['sets']}"
                    for t in by_step_size
                    if t["group"] == name and t["step_size"] == key
                )
                lines.append(f"- {name}, {key}: {cells}")
    lines += ["", "## Heat maps", ""] + [f"![{p.stem}]({p.name})" for p in figures]
    if paper_figures:
        lines += ["", "## Learning curves and rates from sets.csv", ""]
        lines += [f"![{p.stem}]({p.name})" for p in paper_figures]
    (out / "table1.md").write_text("\n".join(lines) + "\n")
    summary = {"stores": stores, "table1": table, "paired": pairs, "learning_speed": speed}
    if partial:
        summary["partly_finished"] = partial
    (out / "paired.json").write_text(json.dumps(summary, indent=2) + "\n")
    return {
        **summary,
        "partly_finished": partial,
        "figures": [str(p) for p in figures],
        "paper_figures": [str(p) for p in paper_figures],
    }
