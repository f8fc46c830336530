"""``i2nac-sweep report DIR``: Table 1, the learning-curve figures, the divergence breakdown, the best sets.

Counting as in the paper (section 5): a hyperparameter set is divergent if any of its runs diverged; its
learning curve is the mean over runs of the average reward per step, truncated at the first episode in
which any run diverged.
"""

from __future__ import annotations

import csv
import json
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from sb3_i2nac.sweep.grid import Grid, parse_grid
from sb3_i2nac.sweep.records import QUANTITIES
from sb3_i2nac.sweep.stats import wilson_interval
from sb3_i2nac.sweep.store import NotAStoreError, load_results, read_manifest, shard_path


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


def _group_key(row: dict[str, Any]) -> str:
    return row["label"] if row["beta"] == 0 else f"{row['label']} beta={row['beta_rule']}"


def _by_group(rows: list[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """The rows of each group (algorithm and beta rule, :func:`_group_key`), in order of first appearance."""
    groups: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        groups[_group_key(row)].append(row)
    return groups


#: the step sizes the breakdowns are given by
STEP_SIZES = ("alpha", "alpha_v", "alpha_theta")

#: what must agree between stores reported or compared together (everything that makes a triple's runs a pair)
SHARED_KEYS = ("seed", "runs", "episodes", "learner")

Triple = tuple[float, float, float]


def triple(row: dict[str, Any]) -> Triple:
    """A set's step sizes ``(alpha, alpha_v, alpha_theta)``."""
    return (row["alpha"], row["alpha_v"], row["alpha_theta"])


def check_parts(parts: list[tuple[str, dict[str, Any], list[dict[str, Any]]]]) -> dict[str, Any]:
    """The settings (:data:`SHARED_KEYS`) that the stores ``(folder, config, rows)`` share. Raises
    ``ValueError`` if they differ in one (their triples' runs would not be paired) or if two stores hold the
    same set (group and step-size triple)."""
    shared: dict[str, Any] | None = None
    owner: dict[tuple[str, Triple], str] = {}
    for folder, config, rows in parts:
        settings = {key: config.get(key) for key in SHARED_KEYS}
        if shared is None:
            shared = settings
        elif settings != shared:
            differ = [key for key in SHARED_KEYS if settings[key] != shared[key]]
            raise ValueError(f"{folder}: its {differ} differ from {parts[0][0]}'s; its sets are not paired with theirs")
        for key in sorted({(_group_key(r), triple(r)) for r in rows}):
            if key in owner:
                group, (a, av, at) = key
                raise ValueError(
                    f"{folder}: the set {group!r} (alpha, alpha_v, alpha_theta = {a:g}, {av:g}, {at:g}) is also in "
                    f"{owner[key]}"
                )
            owner[key] = str(folder)
    if shared is None:
        raise ValueError("no store given")
    return shared


def union_config(configs: list[dict[str, Any]]) -> dict[str, Any]:
    """One grid of every set of ``configs`` (parts of a grid: ``--algorithms``, ``--beta-rules`` or
    ``--step-sizes`` slices of it): the first one's settings, and per algorithm, in order of first appearance,
    every part's entries one after another (a list of step-size products: their union). Its sets are therefore
    numbered algorithm by algorithm, then part by part in the order given — not as in the whole file."""
    union = {key: value for key, value in configs[0].items() if key != "algorithms"}
    entries: dict[str, list[Any]] = {}
    for config in configs:
        for name, spec in config["algorithms"].items():
            entries.setdefault(name, []).extend(spec if isinstance(spec, list) else [spec])
    union["algorithms"] = {name: mine[0] if len(mine) == 1 else mine for name, mine in entries.items()}
    return union


def _folder_list(folders: str | Path | list[str | Path]) -> list[str | Path]:
    """One store's folder, or several, as a list."""
    return [folders] if isinstance(folders, str | Path) else list(folders)


def load_parts(folders: list[str | Path]) -> tuple[Grid, list[dict[str, Any]], list[dict[str, Any]]]:
    """``(grid, rows, parts)``: the finished sets (:func:`set_summaries`) of one store, or of several stores
    that are parts of one grid, as the rows of one grid (:func:`union_config`; each row's ``set`` and label
    are that grid's); ``parts``: per store its folder, grid fingerprint, shards and code (``load_results``').
    Raises ``ValueError`` (:func:`check_parts`) for stores that are not parts of one grid."""
    loaded = []
    for folder in map(Path, folders):
        results = load_results(folder)
        grid = parse_grid(results["config"])
        loaded.append((folder, results, grid, set_summaries(grid, results)))
    if not loaded:
        raise ValueError("no store given")
    parts = [
        {
            "store": str(folder),
            "fingerprint": grid.fingerprint(),
            "num_shards": results["num_shards"],
            "finished_shards": results["finished_shards"],
            "computed_by": results["computed_by"],
            "continued_from": results.get("continued_from"),
            "unusable_shards": {str(shard): why for shard, why in results["unusable_shards"].items()},
        }
        for folder, results, grid, _ in loaded
    ]
    if len(loaded) == 1:
        return loaded[0][2], loaded[0][3], parts
    check_parts([(str(folder), results["config"], rows) for folder, results, _, rows in loaded])
    union = parse_grid(union_config([results["config"] for _, results, _, _ in loaded]))
    index = {(s.algorithm, s.beta_rule, s.alpha, s.alpha_v, s.alpha_theta): i for i, s in enumerate(union.sets)}
    labels = algorithm_labels(union)
    rows = [
        {**row, "set": index[(row["algorithm"], row["beta_rule"], *triple(row))], "label": labels[row["algorithm"]]}
        for *_, mine in loaded
        for row in mine
    ]
    return union, sorted(rows, key=lambda r: r["set"]), parts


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
    ``first_theta``, ``first_v``). Needs only what ``sets.csv`` holds (:func:`read_sets_csv`)."""
    groups: dict[str, list[dict[str, Any]]] = defaultdict(list)
    pooled: dict[str, list[dict[str, Any]]] = defaultdict(list)  # per algorithm, over its beta rules
    for row in rows:
        groups[_group_key(row)].append(row)
        if row["beta"] != 0:
            pooled[row["label"]].append(row)
    order = list(groups)
    for label, members in pooled.items():  # after the algorithm's last beta rule, if it has several
        if len({_group_key(r) for r in members}) < 2:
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
    for name, members in _by_group(rows).items():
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


#: a curve has plateaued from the first block after which every block mean stays this close to the last one
PLATEAU_TOLERANCE = 0.02
PLATEAU_BLOCKS = 10


def block_layout(episodes: int, blocks: int = PLATEAU_BLOCKS) -> tuple[int, int]:
    """``(number of blocks, episodes per block)`` for a curve of ``episodes`` (a shorter one: one per episode)."""
    blocks = min(blocks, episodes)
    return blocks, episodes // blocks


def block_means(curve: np.ndarray, blocks: int = PLATEAU_BLOCKS) -> np.ndarray:
    """Means of ``curve`` over ``blocks`` consecutive blocks of equal length (:func:`block_layout`)."""
    blocks, size = block_layout(len(curve), blocks)
    return np.asarray(curve[: blocks * size]).reshape(blocks, size).mean(axis=1)


def plateau_block(means: np.ndarray, tolerance: float = PLATEAU_TOLERANCE) -> int:
    """Index of the first block from which every block mean is within ``tolerance`` of the last block's.

    The last index means "not plateaued before the end": the curve was still moving in its last block.
    """
    close = np.abs(np.asarray(means) - means[-1]) <= tolerance
    first = len(close) - 1
    while first > 0 and close[first - 1]:
        first -= 1
    return int(first)


def best_sets(rows: list[dict[str, Any]], top: int = 5) -> dict[str, list[dict[str, Any]]]:
    """The ``top`` non-divergent sets of each group by final reward, with their block means and plateau.

    ``plateau_episode``: the first episode of :func:`plateau_block`'s block (``None``: still moving in the
    last block, i.e. not plateaued within the run).
    """
    groups = _by_group([row for row in rows if not row["divergent"]])
    keys = ("alpha", "alpha_v", "alpha_theta", "beta", "final_reward")
    out: dict[str, list[dict[str, Any]]] = {}
    for name, members in groups.items():
        out[name] = []
        for r in sorted(members, key=lambda r: -r["final_reward"])[:top]:
            means = block_means(r["curve"])
            first = plateau_block(means)
            size = block_layout(len(r["curve"]))[1]
            entry = {k: r[k] for k in keys}
            entry["block_means"] = [round(float(m), 4) for m in means]
            entry["plateau_episode"] = None if first == len(means) - 1 else first * size
            out[name].append(entry)
    return out


def slug(name: str) -> str:
    """A group's name as a file-name part (``"I2NAC beta=alpha"`` -> ``"I2NAC_beta-alpha"``)."""
    return name.replace(" ", "_").replace("+", "_").replace("=", "-").replace("(", "").replace(")", "")


def trailing_mean(curve: np.ndarray, window: int) -> np.ndarray:
    """Mean of the last ``window`` episodes up to each episode (fewer at the start): the same length as
    ``curve``, so a set that diverged early keeps its few episodes."""
    curve = np.asarray(curve, dtype=np.float64)
    sums = np.cumsum(np.concatenate([[0.0], curve]))
    ends = np.arange(1, len(curve) + 1)
    starts = np.maximum(0, ends - window)
    return (sums[ends] - sums[starts]) / (ends - starts)


def _trailing_curve(row: dict[str, Any], window: int) -> tuple[np.ndarray, np.ndarray]:
    smooth = trailing_mean(row["curve"], window)
    return np.arange(1, len(smooth) + 1), smooth


def draw_set_panels(axes: Any, members: list[dict[str, Any]], thetas: list[float], warmup: int, x_max: int,
                    lw: float, alpha: float, curve: Any) -> None:  # fmt: skip
    """The panels of a group's learning-curve figure (:func:`plot_curves`, ``compare.plot_block_curves``): per
    alpha_theta every set's ``curve(row) -> (x, y)`` up to its first divergence, an x there and a rug of first
    divergences at the bottom (a set that diverged in its first episode has no curve), the warm-up shaded, one
    y-range for all panels; unused panels off, the outer axes labelled."""
    curves = [curve(r) for r in members]
    values = [v for _, y in curves for v in y]
    low, high = (min(values), max(values)) if values else (-1.0, 1.0)
    pad = 0.08 * max(high - low, 0.1)
    for ax, theta in zip(axes.flat, thetas, strict=False):
        mine = [(r, xy) for r, xy in zip(members, curves, strict=True) if r["alpha_theta"] == theta]
        for r, (x, y) in mine:
            (line,) = ax.plot(x, y, lw=lw, alpha=alpha)
            if r["divergent"] and len(y):
                ax.plot([r["first_diverged_episode"] + 1], [y[-1]], marker="x", ms=4, color=line.get_color())
        firsts = [r["first_diverged_episode"] + 1 for r, _ in mine if r["divergent"]]
        ax.plot(firsts, [low - 0.6 * pad] * len(firsts), "|", color="k", ms=6, alpha=0.5)
        early = sum(f <= warmup for f in firsts)
        ax.axvspan(0, warmup, color="0.92", lw=0)
        ax.set_title(f"alpha_theta={theta:g}: {len(firsts)}/{len(mine)} divergent ({early} in warm-up)", fontsize=8)
        ax.set_ylim(low - pad, high + pad)
        ax.set_xlim(0, x_max)
        ax.tick_params(labelsize=7)
    for ax in axes.flat[len(thetas) :]:
        ax.axis("off")
    for ax in axes[-1]:
        ax.set_xlabel("episode", fontsize=8)
    for ax in axes[:, 0]:
        ax.set_ylabel("average reward per step", fontsize=8)


def plot_curves(rows: list[dict[str, Any]], out: Path, warmup_episodes: int = 0) -> list[Path]:
    """One PNG per algorithm and beta rule, one panel per alpha_theta: every set's mean curve (a trailing mean
    over ``episodes / 50`` episodes, which keeps a set's first episodes) up to the first episode any of its
    runs diverged in, where an x marks it; the warm-up is shaded; the y-range fits the data."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = _by_group(rows)
    paths = []
    for name, members in groups.items():
        thetas = sorted({r["alpha_theta"] for r in members}, reverse=True)
        longest = max(max(len(r["curve"]), r["first_diverged_episode"] + 1) for r in members)
        window = max(1, longest // 50)
        cols = min(4, len(thetas))
        nrows = -(-len(thetas) // cols)
        fig, axes = plt.subplots(
            nrows, cols, figsize=(max(7.0, 3.4 * cols), 2.6 * nrows + 0.5), squeeze=False, sharey=True
        )
        draw_set_panels(axes, members, thetas, warmup_episodes, longest, lw=0.6, alpha=0.6,
                        curve=lambda r, w=window: _trailing_curve(r, w))  # fmt: skip
        divergent = sum(r["divergent"] for r in members)
        fig.suptitle(
            f"{name}: {len(members)} sets, {divergent} divergent ({100 * divergent / len(members):.1f} %)\nmean over "
            f"runs, trailing mean over {window} episodes; x and bottom ticks: first divergence; grey: warm-up",
            fontsize=9,
        )
        fig.tight_layout()
        path = out / f"curves_{slug(name)}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def computed_by_line(computed_by: dict[str, int]) -> str:
    """One sentence on the code and device that computed the shards (``load_results``' ``computed_by``)."""
    listed = ", ".join(f"{code} ({n} shards)" for code, n in sorted(computed_by.items()))
    if len(computed_by) == 1:
        return f"Computed by (code fingerprint: sources and numerical libraries' versions; device): {listed}."
    return (
        f"**Computed by {len(computed_by)} code versions or devices**: {listed}; the store was resumed by other "
        "code or on another device, so its shards are not all bit-for-bit what one of them computes."
    )


def _store_lines(part: dict[str, Any]) -> list[str]:
    """What :func:`load_parts` says about one store: its shards, the code that computed them, its origin."""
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


def table1_scope(runs: int, episodes: int) -> str:
    """``"10 runs per set, 8000 episodes per run"``; ``"1 run per set, 1 episode per run"`` in the singular."""
    return f"{runs} run{'s' if runs != 1 else ''} per set, {episodes} episode{'s' if episodes != 1 else ''} per run"


def write_report(folders: str | Path | list[str | Path], out: str | Path | None = None) -> dict[str, Any]:
    """Write ``table1.csv``, ``table1.md``, ``divergence.json``, ``best_sets.json``, ``sets.csv`` and the
    figures of a store into ``out`` (default: the store's folder).

    Several stores — parts of one grid run with ``--step-sizes``, ``--algorithms`` or ``--beta-rules`` — are
    reported as one grid (:func:`load_parts`) into ``out``, which then also gets a ``manifest.json`` holding
    the grid they make up (whose set numbers ``sets.csv`` uses) and the parts; ``i2nac-sweep compare`` reads
    such a folder as it reads a store's report. Raises ``ValueError`` for stores that are not parts of one
    grid, and for an ``out`` that is another store."""
    folders = _folder_list(folders)
    if out is None:
        if len(folders) != 1:
            raise ValueError(f"a report over {len(folders)} stores needs an out folder (--out)")
        out = folders[0]
    folder = Path(out)
    grid, rows, parts = load_parts(folders)
    if not rows:
        raise FileNotFoundError(f"{', '.join(map(str, folders))}: no hyperparameter set has all its runs finished yet")
    in_place = len(parts) == 1 and folder.resolve() == Path(folders[0]).resolve()
    if not in_place and (folder / "manifest.json").exists():
        try:
            theirs = read_manifest(folder)
        except NotAStoreError:
            raise ValueError(f"{folder / 'manifest.json'} is not a report's; write the report elsewhere") from None
        if "parts" not in theirs:
            raise ValueError(f"{folder} is a results store; write a report of other stores elsewhere")
    folder.mkdir(parents=True, exist_ok=True)
    warmup = grid.learner_spec().warmup_episodes
    table = table1(rows, warmup)
    with open(folder / "table1.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(TABLE1_COLUMNS))
        writer.writeheader()
        writer.writerows(table)
    lines = [f"# Table 1: rate of divergent sets ({table1_scope(grid.runs, grid.episodes)})", ""]
    if in_place:
        lines += _store_lines(parts[0])
    else:
        lines += [
            f"Reported from {len(parts)} store{'s' if len(parts) > 1 else ''} (`manifest.json`: them and the "
            "grid of their sets, whose set numbers `sets.csv` uses):",
            "",
        ]
        lines += [f"- `{p['store']}` (grid {p['fingerprint']}): " + " ".join(_store_lines(p)) for p in parts]
        manifest = {"config": grid.config, "parts": parts}
        (folder / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    lines += [
        "",
        "A set is divergent if any of its runs diverged; interval: Wilson, 95 %, over sets.",
        "",
        *table1_lines(table, warmup),
    ]
    breakdown = divergence_breakdown(rows)
    lines += ["", "## Which quantity diverged first (runs)", ""]
    for algorithm, info in breakdown.items():
        lines.append(f"- {algorithm}: {json.dumps(info['first_quantity_runs'], sort_keys=True)}")
    lines += ["", "## Divergent-set rate by step size", ""]
    for algorithm, info in breakdown.items():
        for key, per_value in info["divergent_rate_by_step_size"].items():
            cells = ", ".join(f"{v}: {100 * r:.0f} %" for v, r in per_value.items())
            lines.append(f"- {algorithm}, {key}: {cells}")
    best = best_sets(rows)
    lines += ["", "## Best sets (final average reward per step, mean of the last 10 % of episodes)", ""]
    for name, members in best.items():
        for m in members[:3]:
            lines.append(
                f"- {name}: alpha={m['alpha']:g}, alpha_v={m['alpha_v']:g}, alpha_theta={m['alpha_theta']:g}, "
                f"beta={m['beta']:g}: {m['final_reward']:.3f}"
            )
    lines += [
        "",
        "## Final reward by step size (sets that did not diverge; final: mean of the last 10 % of episodes)",
        "",
        "| group | step size | value | sets | mean final | best final | best set (alpha, alpha_v, alpha_theta) |",
        "|---|---|---:|---:|---:|---:|---|",
    ]
    by_step_size = final_reward_by_step_size(rows)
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
    blocks, size = block_layout(grid.episodes)
    lines += [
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
    figures = plot_curves(rows, folder, warmup)
    lines += ["", "## Figures", ""] + [f"![{p.stem}]({p.name})" for p in figures]
    (folder / "table1.md").write_text("\n".join(lines) + "\n")
    (folder / "divergence.json").write_text(json.dumps(breakdown, indent=2, sort_keys=True) + "\n")
    (folder / "best_sets.json").write_text(json.dumps(best, indent=2) + "\n")
    write_sets_csv(rows, grid.episodes, folder / "sets.csv")
    return {
        "table": table,
        "breakdown": breakdown,
        "best": best,
        "by_step_size": by_step_size,
        "figures": [str(p) for p in figures],
        "parts": parts,  # per store: its shards, code, unusable shard files (load_parts)
    }


def write_tensorboard(folders: str | Path | list[str | Path], logdir: str | Path, every: int = 10) -> int:
    """Every finished set of a store (or of stores that are parts of one grid: :func:`load_parts`) as a
    TensorBoard run, for the HParams dashboard: returns the sets written.

    Run ``LOGDIR/set_00042`` holds the set's mean learning curve (scalar ``set/mean_reward`` per episode, every
    ``every``-th episode and the last, up to its first divergence) and, through the HParams plugin, its step
    sizes, algorithm, critic and beta rule as hyperparameters and its outcome as metrics: ``final_reward``
    (nan for a divergent set), ``divergent`` (0/1), ``diverged_runs``, ``first_diverged_episode`` (-1: none);
    the quantity that diverged first is the hyperparameter ``first_quantity`` ("none", "w", "theta", "v"), so
    sets can be filtered by it. ``tensorboard --logdir LOGDIR`` shows them.
    """
    from torch.utils.tensorboard import SummaryWriter

    if every < 1:
        raise ValueError(f"every must be >= 1, got {every}")
    _, rows, _ = load_parts(_folder_list(folders))
    logdir = Path(logdir)
    for row in rows:
        quantities = row["diverged_quantities"]
        first = max(quantities, key=quantities.get) if quantities else "none"
        hparams = {key: row[key] for key in ("alpha", "alpha_v", "alpha_theta", "beta")}
        hparams.update(algorithm=row["label"], critic=row["critic"], beta_rule=row["beta_rule"], first_quantity=first)
        metrics = {
            "final_reward": row["final_reward"],
            "divergent": float(row["divergent"]),
            "diverged_runs": float(row["diverged_runs"]),
            "first_diverged_episode": float(row["first_diverged_episode"]),
        }
        with SummaryWriter(str(logdir / f"set_{row['set']:05d}")) as writer:
            curve = row["curve"]
            for episode in sorted({*range(0, len(curve), every), len(curve) - 1} - {-1}):
                writer.add_scalar("set/mean_reward", float(curve[episode]), episode + 1)
            writer.add_hparams(hparams, metrics, run_name=".")
    return len(rows)
