"""Stores that are parts of one grid (run with ``--step-sizes``, ``--algorithms`` or ``--beta-rules``), joined:
the settings they must share, the grid of all their sets, and their rows as that grid's rows."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sb3_i2nac.sweep.grid import Grid, parse_grid
from sb3_i2nac.sweep.rows import Triple, algorithm_labels, group_key, set_summaries, triple
from sb3_i2nac.sweep.store import load_results

#: what must agree between stores reported or compared together (everything that makes a triple's runs a pair)
SHARED_KEYS = ("seed", "runs", "episodes", "learner")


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
        for key in sorted({(group_key(r), triple(r)) for r in rows}):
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


def folder_list(folders: str | Path | list[str | Path]) -> list[str | Path]:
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
