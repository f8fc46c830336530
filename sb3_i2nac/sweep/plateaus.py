"""The best sets of each group and whether their curves have plateaued (``best_sets.json``, the report's plateau
table): a curve's block means (:func:`~sb3_i2nac.sweep.rows.block_means`) against its last block's."""

from __future__ import annotations

from typing import Any

import numpy as np

from sb3_i2nac.sweep.rows import block_layout, block_means, by_group

#: a curve has plateaued from the first block after which every block mean stays this close to the last one
PLATEAU_TOLERANCE = 0.02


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
    groups = by_group([row for row in rows if not row["divergent"]])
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
