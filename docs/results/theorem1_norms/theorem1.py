"""Theorem 1 and Remark 1 made visible: the spectral norms of eqs. (10) and (11) along NTD's and I2NAC's runs.

For one (alpha, alpha_v, alpha_theta) triple and repetition of the paper grid (``grids/paper_grid.yml``:
its seed, settings and random-stream keys, so NTD and I2NAC, beta = alpha, share theta0, episode starts and
noise, and each is the very run of the grid's stores), both learners are stepped one env step at a time by
the engine. After each step: ``e_t`` (the engine's trace) and ``psi_t = e_t - gamma lambda e_{t-1}``, and from
them (``sb3_i2nac.updates.theorem1_norms``) the explicit norm ``||I - alpha e psi^T||_2`` (eq. 10: NTD's
amplification of ``w`` when ``delta = 0``) and the implicit norm ``||I - alpha eta e psi^T||_2`` (eq. 11,
``eta = 1 / (1 + beta ||e||^2)``: I2NAC's), ``eta``, ``||w||`` and the policy's ``sigma`` at the step's state.

    python docs/results/theorem1_norms/theorem1.py --out docs/results/theorem1_norms

writes ``theorem1.json`` (per episode: max and mean of each norm, mean eta, sigma, ||w|| at the episode's
end; the divergence record) and ``theorem1_<case>.png``.
"""

from __future__ import annotations

import argparse
import copy
import json
import time
from pathlib import Path

import numpy as np
import yaml

from sb3_i2nac.sweep.engine import QUANTITIES
from sb3_i2nac.sweep.grid import parse_grid
from sb3_i2nac.sweep.shard import population_for
from sb3_i2nac.updates import implicit_eta, theorem1_norms

ROOT = Path(__file__).resolve().parents[3]
#: (name, alpha, alpha_v, alpha_theta, repetition, episodes, steps drawn one by one): NTD diverges (w) in its
#: first episode, under the initial policy; and NTD diverges (w) at episode 540, long after the warm-up
#: (docs/results/ntd_r10_e2000)
CASES = (
    ("warmup", 0.05, 1e-3, 5e-6, 0, 3, 3000),
    ("later", 0.01, 5e-4, 1e-6, 8, 545, 0),
)
STEP_KEYS = ("explicit", "implicit", "eta", "w_norm", "sigma")


def record(alpha: float, alpha_v: float, alpha_theta: float, repetition: int, episodes: int, steps: int = 0) -> dict:
    """The per-episode summary of both learners' runs, and of their first ``steps`` steps each value."""
    config = yaml.safe_load((ROOT / "grids" / "paper_grid.yml").read_text())
    triple = {"alpha": [alpha], "alpha_v": [alpha_v], "alpha_theta": [alpha_theta]}
    config["algorithms"] = {"NTD": copy.deepcopy(triple), "I2NAC": {**triple, "beta": ["alpha"]}}
    grid = parse_grid(config, episodes=episodes, runs=repetition + 1)
    population = population_for(grid, np.array([repetition, grid.runs + repetition]))  # NTD, I2NAC
    spec, policy = population.spec, population.policy
    steps = min(steps, episodes * spec.episode_steps)
    decay = spec.gamma * spec.trace_lambda
    names = ("explicit_max", "explicit_mean", "implicit_max", "implicit_mean", "eta_mean", "sigma_mean", "w_norm")
    series = {name: np.full((2, episodes), np.nan) for name in names}
    per_step = {name: np.full((2, steps), np.nan) for name in STEP_KEYS}
    t = 0
    for episode in range(episodes):
        population.reset_episode()
        sums = np.zeros((5, 2))  # explicit, implicit, eta, sigma, steps
        peaks = np.zeros((2, 2))
        for _ in range(spec.episode_steps):
            alive = population.active.copy()
            if not alive.any():
                break
            obs = np.stack([np.cos(population.q), np.sin(population.q), population.qdot], axis=1)
            sigma = policy.distribution_params(population.theta, obs)[1][:, 0]
            e_before = population.e.copy()
            population.step(1)
            applied = alive & population.active  # a step that diverged was not applied
            e = population.e
            psi = e - decay * e_before
            norms = theorem1_norms(e, psi, population.alpha, population.beta)
            eta = implicit_eta(e, population.beta)
            for row, values in enumerate((norms.explicit, norms.implicit, eta, sigma, np.ones(2))):
                sums[row] += np.where(applied, values, 0.0)
            peaks[0] = np.maximum(peaks[0], np.where(applied, norms.explicit, 0.0))
            peaks[1] = np.maximum(peaks[1], np.where(applied, norms.implicit, 0.0))
            if t < steps:
                w_norm = np.linalg.norm(population.w, axis=1)
                for key, values in zip(STEP_KEYS, (norms.explicit, norms.implicit, eta, w_norm, sigma), strict=True):
                    per_step[key][:, t] = np.where(applied, values, np.nan)
            t += 1
        population.end_episode()
        counted = sums[4]  # applied steps of the episode, per learner
        ok = counted > 0
        with np.errstate(invalid="ignore", divide="ignore"):
            series["explicit_mean"][:, episode] = np.where(ok, sums[0] / counted, np.nan)
            series["implicit_mean"][:, episode] = np.where(ok, sums[1] / counted, np.nan)
            series["eta_mean"][:, episode] = np.where(ok, sums[2] / counted, np.nan)
            series["sigma_mean"][:, episode] = np.where(ok, sums[3] / counted, np.nan)
        series["explicit_max"][:, episode] = np.where(ok, peaks[0], np.nan)
        series["implicit_max"][:, episode] = np.where(ok, peaks[1], np.nan)
        series["w_norm"][:, episode] = np.where(population.active, np.linalg.norm(population.w, axis=1), np.nan)
    diverged_episode, diverged_quantity = population.divergence_record()
    learners = {}
    for row, name in enumerate(("NTD", "I2NAC beta=alpha")):
        learners[name] = {key: [None if np.isnan(v) else round(float(v), 6) for v in values[row]]
                          for key, values in series.items()}  # fmt: skip
        learners[name]["steps"] = {key: [None if np.isnan(v) else round(float(v), 6) for v in values[row]]
                                   for key, values in per_step.items()}  # fmt: skip
        learners[name]["diverged_episode"] = int(diverged_episode[row])
        quantity = diverged_quantity[row]
        learners[name]["diverged_quantity"] = QUANTITIES[quantity] if quantity >= 0 else None
    return {"alpha": alpha, "alpha_v": alpha_v, "alpha_theta": alpha_theta, "repetition": repetition,
            "episodes": episodes, "warmup_episodes": spec.warmup_episodes, "learners": learners}  # fmt: skip


def plot(case: str, result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = (
        ("explicit_max", "max ||I - alpha e psi^T||_2 (eq. 10)"),
        ("implicit_max", "max ||I - alpha eta e psi^T||_2 (eq. 11)"),
        ("eta_mean", "mean eta"),
        ("w_norm", "||w|| (episode end)"),
        ("sigma_mean", "mean sigma"),
    )
    by_step = bool(result["learners"]["NTD"]["steps"]["explicit"])
    if by_step:  # the first steps one by one (all within the warm-up)
        panels = (
            ("explicit", "||I - alpha e psi^T||_2 (eq. 10)"),
            ("implicit", "||I - alpha eta e psi^T||_2 (eq. 11)"),
            ("eta", "eta"),
            ("w_norm", "||w||"),
            ("sigma", "sigma"),
        )
    fig, axes = plt.subplots(len(panels), 1, figsize=(7, 9), sharex=True)
    for ax, (key, label) in zip(axes, panels, strict=True):
        for name, style, z in (("NTD", "C3", 3), ("I2NAC beta=alpha", "C0", 2)):  # NTD's short run drawn on top
            learner = result["learners"][name]
            raw = learner["steps"][key] if by_step else learner[key]
            values = np.array([np.nan if v is None else v for v in raw])
            x = np.arange(1, len(values) + 1)
            ax.plot(x, values, color=style, lw=0.7 if by_step else 0.9, label=name, zorder=z)
            end = learner["diverged_episode"]
            if end >= 0:
                last = np.flatnonzero(np.isfinite(values))
                at = (last[-1] + 2 if last.size else 1) if by_step else end + 1
                ax.axvline(at, color=style, ls=":", lw=1)
        if key in ("explicit_max", "implicit_max", "w_norm", "explicit", "implicit"):
            ax.set_yscale("log")
        if not by_step:
            ax.axvspan(0, result["warmup_episodes"], color="0.92", lw=0)
        ax.set_title(label + (" per step" if by_step else " per episode"), fontsize=8, loc="left")
        ax.tick_params(labelsize=7)
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel(
        "step (all in the warm-up: theta frozen; dotted: NTD's diverging step)"
        if by_step
        else "episode (grey: warm-up; dotted: the episode a learner diverged in)"
    )
    fig.suptitle(
        f"{case}: alpha={result['alpha']:g}, alpha_v={result['alpha_v']:g}, alpha_theta={result['alpha_theta']:g}, "
        f"repetition {result['repetition']}",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--episodes", type=int, default=None, help="override every case's episodes (a quick check)")
    parser.add_argument("--plot-only", action="store_true", help="redraw the figures from OUT/theorem1.json")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.plot_only:
        results = json.loads((out / "theorem1.json").read_text())
        for case, result in results.items():
            plot(case, result, out / f"theorem1_{case}.png")
        return results
    results = {}
    for case, alpha, alpha_v, alpha_theta, repetition, episodes, steps in CASES:
        start = time.perf_counter()
        episodes = args.episodes or episodes
        results[case] = record(alpha, alpha_v, alpha_theta, repetition, episodes, steps)
        results[case]["seconds"] = round(time.perf_counter() - start, 1)
        plot(case, results[case], out / f"theorem1_{case}.png")
    (out / "theorem1.json").write_text(json.dumps(results) + "\n")
    return results


if __name__ == "__main__":
    main()
