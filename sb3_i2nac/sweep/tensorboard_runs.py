"""``i2nac-sweep report DIR --tensorboard LOGDIR``: every finished set of a store as a TensorBoard run, for the
HParams dashboard. torch's ``SummaryWriter`` is imported by :func:`write_tensorboard`."""

from __future__ import annotations

from pathlib import Path

from sb3_i2nac.sweep.parts import folder_list, load_parts


def write_tensorboard(folders: str | Path | list[str | Path], logdir: str | Path, every: int = 10) -> int:
    """Every finished set of a store (or of stores that are parts of one grid:
    :func:`~sb3_i2nac.sweep.parts.load_parts`) as a TensorBoard run, for the HParams dashboard: returns the sets
    written.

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
    _, rows, _ = load_parts(folder_list(folders))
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
