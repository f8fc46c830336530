"""Why do I2NAC runs settle into spinning? Measurements over training, and interventions, with the engine.

Each *variant* is a population of K I2NAC learners (engine, the paper's pendulum) that differs from the base
setting in one thing (discount, Fourier order, exploration floor sigma0, policy step size, ...). All variants
use the same seed, so learner ``i`` of every variant starts from the same theta0 and sees the same episode
starts and action noise (common random numbers). Every ``--every`` episodes each learner is measured:

- ``eval``: the deterministic policy (the mean action) from hanging at rest, 1000 steps: average reward per
  step, and the number of full turns in the last 500 steps; a learner *balances* if ``eval >= 0.8``, *spins*
  if it makes >= 2 turns in those 10 s, else *other* (swinging without turning, or hanging);
- ``sigma_top``: the policy's standard deviation upright at rest; ``sigma_path``: its mean along the
  deterministic trajectory;
- the critic: ``v_top`` = V(upright, at rest), ``v_hang`` = V(hanging, at rest), ``v_path_end`` = the mean of V
  over the trajectory's last 500 steps (on the spinning orbit for a spinner), and ``return_path_end`` = the
  discounted return that orbit actually earns (what V should be there);
- ``w_norm``; ``rms_psi_w`` = sqrt(w^T F w) estimated on the path (actions sampled from the policy):
  ``alpha_theta * rms_psi_w`` is the RMS change of ``log pi(a|s)`` that one policy step makes;
- the summed training reward per step of the last episode.

Prints one JSON object (progress on stderr); ``--plot`` writes a figure of the balancing fraction and sigma.

    python benchmarks/spinning.py --learners 32 --episodes 2000 --variants base gamma_0.99 sigma0_0.1 > out.json
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from envs.pendulum import pendulum_step
from sb3_i2nac.demo import BALANCING
from sb3_i2nac.sweep.engine import Population
from sb3_i2nac.sweep.spec import LearnerSpec

EVAL_STEPS = 1000
#: the base setting of these measurements: the demo's setting when they were made (2026-12-17; the demo has since
#: moved to a smaller policy step, sb3_i2nac.demo.RECOMMENDED, chosen from what they found)
BASE: dict[str, Any] = {"alpha": 1e-3, "alpha_v": 1e-2, "alpha_theta": 1e-4, "beta": 1e-3, "critic": "implicit"}
#: variants: overrides of the base setting (BASE, the paper's spec); keys of the setting or the spec
VARIANTS: dict[str, dict[str, Any]] = {
    "base": {},
    "gamma_0.99": {"gamma": 0.99},
    "gamma_0.995": {"gamma": 0.995},
    "order_11": {"fourier_order": 11},
    "sigma0_0.1": {"sigma0": 0.1},
    "alpha_theta_5e-5": {"alpha_theta": 5e-5},
    "alpha_theta_2e-5": {"alpha_theta": 2e-5},
    "alpha_theta_3e-4": {"alpha_theta": 3e-4},
    "td_critic": {"critic": "td", "alpha_v": 1e-3},
    "alpha_theta_1e-5": {"alpha_theta": 1e-5},
    # the policy step bounded in KL: alpha_theta is the RMS change of log pi per step
    "kl_1e-6": {"policy_step": "kl", "alpha_theta": 1e-6},
    "kl_2e-6": {"policy_step": "kl", "alpha_theta": 2e-6},
    "kl_5e-6": {"policy_step": "kl", "alpha_theta": 5e-6},
    "kl_1e-5": {"policy_step": "kl", "alpha_theta": 1e-5},
}
SETTING_KEYS = ("alpha", "alpha_v", "alpha_theta", "beta", "critic")


def build(variant: dict[str, Any], k: int, seed: int, warmup: int) -> tuple[Population, dict[str, Any]]:
    setting = {**BASE, **{key: variant[key] for key in SETTING_KEYS if key in variant}}
    spec_kwargs: dict[str, Any] = {"warmup_episodes": warmup}
    for key in ("gamma", "trace_lambda", "fourier_order", "policy_step", "fisher_rate"):
        if key in variant:
            spec_kwargs[key] = variant[key]
    if "sigma0" in variant:
        spec_kwargs["policy_kwargs"] = {"sigma0": variant["sigma0"]}
    spec = LearnerSpec(**spec_kwargs)
    pop = Population(
        [setting["alpha"]] * k, [setting["alpha_v"]] * k, [setting["alpha_theta"]] * k, [setting["beta"]] * k,
        spec, seed=seed, critic=setting["critic"],
    )  # fmt: skip
    return pop, {**setting, "gamma": spec.gamma, "fourier_order": spec.fourier_order,
                 "sigma0": pop.policy.sigma0, "warmup_episodes": warmup, "policy_step": spec.policy_step,
                 "fisher_rate": spec.fisher_rate}  # fmt: skip


def measure(pop: Population) -> dict[str, list[float]]:
    """The deterministic trajectory from hanging of every learner, and what the policy and critic say."""
    k, policy, basis = pop.num_learners, pop.policy, pop.policy.value_basis
    gamma = pop.spec.gamma
    q, qdot = np.full(k, math.pi), np.zeros(k)
    rewards = np.empty((EVAL_STEPS, k))
    sigmas = np.empty((EVAL_STEPS, k))
    values = np.empty((EVAL_STEPS, k))
    turned = np.zeros(k)
    fisher = np.zeros(k)  # sum over the path of (psi^T w)^2 with a sampled action: w^T F w along the path
    rng = np.random.default_rng(0)
    for t in range(EVAL_STEPS):
        obs = np.stack([q, qdot], axis=1)
        _, psi, (mean, std, _) = policy.sample_and_psi(pop.theta, obs, rng.standard_normal((k, 1)))
        fisher += np.einsum("kp,kp->k", psi, pop.w) ** 2
        sigmas[t] = std[:, 0]
        values[t] = np.einsum("kf,kf->k", basis.features(obs), pop.v)
        q, qdot, rewards[t] = pendulum_step(q, qdot, mean[:, 0], pop.spec.env_params)
        if t >= EVAL_STEPS // 2:
            turned += qdot * pop.spec.env_params.dt  # the unwrapped angle travelled
    # discounted return from each step of the last half, on the trajectory (truncated at its end)
    tail = rewards[EVAL_STEPS // 2 :]
    ret = np.zeros_like(tail)
    acc = np.zeros(k)
    for t in range(tail.shape[0] - 1, -1, -1):
        acc = tail[t] + gamma * acc
        ret[t] = acc
    cut = tail.shape[0] - int(5 / (1 - gamma))  # returns far from the truncation
    top = np.array([[0.0, 0.0]] * k)
    hang = np.array([[math.pi, 0.0]] * k)
    turns = np.abs(turned) / (2 * math.pi)
    score = rewards.mean(axis=0)
    kind = np.where(score >= BALANCING, "balance", np.where(turns >= 2, "spin", "other"))
    return {
        "eval": score.tolist(),
        "turns_last_10s": turns.tolist(),
        "kind": kind.tolist(),
        "sigma_top": policy.distribution_params(pop.theta, top)[1][:, 0].tolist(),
        "sigma_path": sigmas.mean(axis=0).tolist(),
        "v_top": np.einsum("kf,kf->k", basis.features(top), pop.v).tolist(),
        "v_hang": np.einsum("kf,kf->k", basis.features(hang), pop.v).tolist(),
        "v_path_end": values[EVAL_STEPS // 2 :].mean(axis=0).tolist(),
        "return_path_end": ret[: max(cut, 1)].mean(axis=0).tolist(),
        "w_norm": np.linalg.norm(pop.w, axis=1).tolist(),
        # sqrt(w^T F w) on the path; times alpha_theta: the RMS change of log pi(a|s) one policy step makes
        "rms_psi_w": np.sqrt(fisher / EVAL_STEPS).tolist(),
    }


def run_variant(name: str, args: argparse.Namespace) -> dict[str, Any]:
    pop, setting = build(VARIANTS[name], args.learners, args.seed, args.warmup_episodes)
    snapshots = []
    start = time.perf_counter()
    train = []
    for episode in range(1, args.episodes + 1):
        train.append(pop.run_episode())
        if episode % args.every == 0 or episode == args.episodes:
            snap = measure(pop)
            snap["episode"] = episode
            snap["train_last_episode"] = [None if not math.isfinite(x) else x for x in train[-1].tolist()]
            snap["active"] = pop.active.tolist()
            snapshots.append(snap)
            kinds = snap["kind"]
            print(
                f"[spinning] {name} ep {episode}: balance {kinds.count('balance')} spin {kinds.count('spin')} "
                f"other {kinds.count('other')} diverged {int((~pop.active).sum())} "
                f"sigma_top median {np.median(snap['sigma_top']):.3f} ({time.perf_counter() - start:.0f} s)",
                file=sys.stderr, flush=True,
            )  # fmt: skip
    rewards = np.array(train)  # episodes x learners
    tail = max(1, args.episodes // 10)
    return {
        "setting": setting,
        "seconds": time.perf_counter() - start,
        "final_train_reward": np.nanmean(rewards[-tail:], axis=0).tolist(),
        "diverged": int((~pop.active).sum()),
        "snapshots": snapshots,
    }


def plot(result: dict[str, Any], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    for name, res in result["variants"].items():
        eps = [s["episode"] for s in res["snapshots"]]
        frac = [s["kind"].count("balance") / len(s["kind"]) for s in res["snapshots"]]
        ax1.plot(eps, frac, label=name)
        ax2.plot(eps, [np.median(s["sigma_top"]) for s in res["snapshots"]], label=name)
    ax1.set(xlabel="episode", ylabel=f"fraction balancing (deterministic eval >= {BALANCING})")
    ax2.set(xlabel="episode", ylabel="median sigma upright", yscale="log")
    ax1.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def summary_table(paths: list[str], episodes: tuple[int, ...] = (1000, 2000, 3000)) -> str:
    """A markdown table from result files (``.json`` or ``.json.gz``): per variant, the learners that balance
    at the given episodes, the median sigma upright and ``alpha_theta * rms_psi_w`` at the last of them."""
    import gzip

    header = "| variant | policy step | alpha_theta | " + " | ".join(f"balance @{e}" for e in episodes)
    lines = [header + " | sigma upright (median) | RMS change of log pi per step (median) | file |",
             "|---|---|---|" + "---|" * len(episodes) + "---|---|---|"]  # fmt: skip
    for path in paths:
        opener = gzip.open if path.endswith(".gz") else open
        with opener(path, "rt") as f:
            result = json.load(f)
        for name, res in result["variants"].items():
            by_episode = {s["episode"]: s for s in res["snapshots"]}
            setting = res["setting"]
            cells = []
            for e in episodes:
                snap = by_episode.get(e)
                cells.append("—" if snap is None else f"{snap['kind'].count('balance')}/{len(snap['kind'])}")
            last = by_episode[max(e for e in episodes if e in by_episode)]
            if setting.get("policy_step", "natural") == "kl":  # the kl step fixes the RMS change at alpha_theta
                step_cell = f"{setting['alpha_theta']:.0e} (fixed)"
            elif "rms_psi_w" in last:
                step_cell = f"{setting['alpha_theta'] * np.median(last['rms_psi_w']):.1e}"
            else:
                step_cell = "—"
            lines.append(
                f"| {name} | {setting.get('policy_step', 'natural')} | {setting['alpha_theta']:g} | "
                + " | ".join(cells)
                + f" | {np.median(last['sigma_top']):.2f} | {step_cell} | {Path(path).name} |"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", nargs="+", choices=sorted(VARIANTS), default=list(VARIANTS))
    parser.add_argument("--learners", type=int, default=32)
    parser.add_argument("--episodes", type=int, default=2000)
    parser.add_argument("--every", type=int, default=100, help="episodes between measurements")
    parser.add_argument("--warmup-episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--plot", default=None, help="write a figure here (png)")
    parser.add_argument(
        "--summarise",
        nargs="+",
        default=None,
        metavar="FILE",
        help="print the markdown table of result files (.json or .json.gz) instead of running",
    )
    args = parser.parse_args(argv)
    if args.summarise:
        print(summary_table(args.summarise))
        return {}
    if min(args.learners, args.episodes, args.every) < 1 or args.warmup_episodes < 0:
        parser.error("--learners, --episodes, --every must be >= 1 and --warmup-episodes >= 0")
    result = {
        "benchmark": "spinning",
        "learners": args.learners,
        "episodes": args.episodes,
        "seed": args.seed,
        "variants": {name: run_variant(name, args) for name in args.variants},
    }
    if args.plot:
        plot(result, args.plot)
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
