"""``i2nac-sweep report DIR``: Table 1, the learning-curve figures, the divergence breakdown, the best sets.

:func:`write_report` composes the report's parts: the stores' sets as rows (:mod:`~sb3_i2nac.sweep.rows`; stores
that are parts of one grid joined by :mod:`~sb3_i2nac.sweep.parts`), Table 1 and the breakdowns
(:mod:`~sb3_i2nac.sweep.tables`), the best sets and their plateaus (:mod:`~sb3_i2nac.sweep.plateaus`), the figures
(:mod:`~sb3_i2nac.sweep.figures`) and the text of ``table1.md`` (:mod:`~sb3_i2nac.sweep.report_markdown`). The
TensorBoard runs of ``--tensorboard``: :mod:`~sb3_i2nac.sweep.tensorboard_runs`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from sb3_i2nac.sweep.figures import plot_curves, trailing_mean
from sb3_i2nac.sweep.parts import folder_list, load_parts
from sb3_i2nac.sweep.plateaus import best_sets
from sb3_i2nac.sweep.report_markdown import report_lines
from sb3_i2nac.sweep.rows import set_summaries, write_sets_csv
from sb3_i2nac.sweep.store import NotAStoreError, read_manifest
from sb3_i2nac.sweep.tables import divergence_breakdown, final_reward_by_step_size, table1, write_table1_csv

#: the report's own function, and the two a store's own analyses (``benchmarks/reach.py``) read from here
__all__ = ["set_summaries", "trailing_mean", "write_report"]


def write_report(folders: str | Path | list[str | Path], out: str | Path | None = None) -> dict[str, Any]:
    """Write ``table1.csv``, ``table1.md``, ``divergence.json``, ``best_sets.json``, ``sets.csv`` and the
    figures of a store into ``out`` (default: the store's folder).

    Several stores — parts of one grid run with ``--step-sizes``, ``--algorithms`` or ``--beta-rules`` — are
    reported as one grid (:func:`~sb3_i2nac.sweep.parts.load_parts`) into ``out``, which then also gets a
    ``manifest.json`` holding the grid they make up (whose set numbers ``sets.csv`` uses) and the parts;
    ``i2nac-sweep compare`` reads such a folder as it reads a store's report. Raises ``ValueError`` for stores
    that are not parts of one grid, and for an ``out`` that is another store."""
    folders = folder_list(folders)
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
    write_table1_csv(table, folder / "table1.csv")
    if not in_place:
        manifest = {"config": grid.config, "parts": parts}
        (folder / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    breakdown = divergence_breakdown(rows)
    best = best_sets(rows)
    by_step_size = final_reward_by_step_size(rows)
    figures = plot_curves(rows, folder, warmup)
    lines = report_lines(grid, parts, in_place, table, warmup, breakdown, best, by_step_size, figures)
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
