"""The report's learning-curve figures (``curves_<group>.png``) and the panels they share with ``i2nac-sweep
compare``'s block figures. matplotlib is imported by the function that draws (Agg backend)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sb3_i2nac.sweep.rows import by_group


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
    """The panels of a group's learning-curve figure (:func:`plot_curves`,
    :func:`~sb3_i2nac.sweep.compare.plot_block_curves`): per alpha_theta every set's ``curve(row) -> (x, y)`` up
    to its first divergence, an x there and a rug of first divergences at the bottom (a set that diverged in its
    first episode has no curve), the warm-up shaded, one y-range for all panels; unused panels off, the outer
    axes labelled."""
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

    groups = by_group(rows)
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
