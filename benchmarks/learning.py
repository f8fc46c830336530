"""Learning benchmark: I2NAC, INAC and PPO on PendulumSwingUp-v0 with the same env-step budget.

For each algorithm and seed: construct the model on the plain ``"PendulumSwingUp-v0"`` id (Monitor +
DummyVecEnv, ``n_envs = 1``), ``model.learn(--steps)``, then report two numbers, both average reward per
step (the reward is in ``[-1 - 1/pi^2, 1]``; 1 is the pendulum held upright at rest):

- ``train_reward_per_step``: over the last ``--eval-episodes`` completed training episodes (Monitor's
  episode info, ``model.ep_info_buffer``): ``sum(r) / sum(l)``;
- ``eval_reward_per_step``: deterministic policy (the mean action), ``evaluate_policy`` over 5 episodes
  on a fresh env seeded ``10_000 + seed``, mean episode return divided by the episode length 1000.

I2NAC/INAC use ``sb3_i2nac.DEFAULTS`` unless ``--alpha`` (npg_learning_rate), ``--alpha-v``
(critic_learning_rate), ``--alpha-theta`` (learning_rate), ``--beta`` (I2NAC only; INAC is beta = 0) or
``--warmup-episodes`` override them. PPO keeps SB3's defaults (``device="cpu"``). A run that raises
``sb3_i2nac.DivergenceError`` is reported as diverged, with the message, and left out of mean/std.

Not a test: prints one JSON object on stdout (progress goes to stderr). Usage::

    python benchmarks/learning.py [--steps 300000] [--seeds 0 1 2] [--algos i2nac inac ppo]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time
import traceback
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

import sb3_i2nac  # (registers PendulumSwingUp-v0)
from sb3_i2nac import DEFAULTS, I2NAC, INAC, DivergenceError

ENV_ID = "PendulumSwingUp-v0"
EPISODE_LENGTH = 1000
N_EVAL_EPISODES = 5
ALGOS = ("i2nac", "inac", "ppo")


def i2nac_kwargs(algo: str, args: argparse.Namespace) -> dict[str, Any]:
    """The library's DEFAULTS with the command-line overrides (INAC: no beta, it is forced to 0)."""
    overrides = {
        "learning_rate": args.alpha_theta,
        "npg_learning_rate": args.alpha,
        "critic_learning_rate": args.alpha_v,
        "warmup_episodes": args.warmup_episodes,
    }
    if algo == "i2nac":
        overrides["beta"] = args.beta
    return {key: DEFAULTS[key] if value is None else value for key, value in overrides.items()}


def make_model(algo: str, seed: int, args: argparse.Namespace) -> tuple[Any, dict[str, Any]]:
    stats_window = max(100, args.eval_episodes)
    if algo == "ppo":
        from stable_baselines3 import PPO

        return PPO("MlpPolicy", ENV_ID, device="cpu", seed=seed, stats_window_size=stats_window), {}
    kwargs = i2nac_kwargs(algo, args)
    cls = I2NAC if algo == "i2nac" else INAC
    model = cls("MlpPolicy", ENV_ID, device="cpu", seed=seed, stats_window_size=stats_window, **kwargs)
    return model, kwargs


def train_reward_per_step(model: Any, n_episodes: int) -> tuple[float | None, int]:
    episodes = list(model.ep_info_buffer)[-n_episodes:]
    if not episodes:
        return None, 0
    return sum(ep["r"] for ep in episodes) / sum(ep["l"] for ep in episodes), len(episodes)


def eval_reward_per_step(model: Any, seed: int) -> float:
    env = Monitor(gym.make(ENV_ID))
    env.reset(seed=10_000 + seed)
    mean_return, _ = evaluate_policy(model, env, n_eval_episodes=N_EVAL_EPISODES, deterministic=True)
    env.close()
    return float(mean_return) / EPISODE_LENGTH


def run_one(algo: str, seed: int, args: argparse.Namespace) -> dict[str, Any]:
    result: dict[str, Any] = {"seed": seed, "diverged": False}
    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as records:
        warnings.simplefilter("always")
        model, _ = make_model(algo, seed, args)
        theta0 = model.policy.theta.detach().clone() if algo != "ppo" else None
        try:
            model.learn(args.steps)
        except DivergenceError as err:
            result.update(diverged=True, message=str(err), quantity=err.quantity, step=err.step)
        except Exception as err:  # noqa: BLE001  (a crash of one run is reported, not fatal)
            result.update(error=f"{type(err).__name__}: {err}", traceback=traceback.format_exc())
        result["train_seconds"] = time.perf_counter() - start
        result["steps_done"] = int(model.num_timesteps)
        if not result["diverged"] and "error" not in result:
            value, count = train_reward_per_step(model, args.eval_episodes)
            result["train_reward_per_step"] = value
            result["train_episodes_used"] = count
            try:
                result["eval_reward_per_step"] = eval_reward_per_step(model, seed)
            except Exception as err:  # noqa: BLE001
                result["eval_error"] = f"{type(err).__name__}: {err}"
                result["traceback"] = traceback.format_exc()
        if algo != "ppo":
            result["episodes_completed"] = int(model.episodes_completed)
            result["warmup_done"] = bool(model.warmup_done)
            # 0 when the budget ends within the warm-up: the policy is then the untrained initial one
            result["policy_update_steps"] = max(0, result["steps_done"] - model.warmup_episodes * EPISODE_LENGTH)
            result["theta_change_norm"] = float((model.policy.theta.detach() - theta0).norm())
    result["wall_seconds"] = time.perf_counter() - start
    messages = []
    for rec in records:
        msg = f"{rec.category.__name__}: {rec.message}"
        if msg not in messages:
            messages.append(msg)
    if messages:
        result["warnings"] = messages
    return result


def summary(values: list[float | None]) -> dict[str, Any]:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return {
        "mean": statistics.fmean(finite) if finite else None,
        "std": statistics.pstdev(finite) if finite else None,
        "n": len(finite),
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300_000, help="env-step budget per run")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--algos", nargs="+", choices=ALGOS, default=list(ALGOS))
    parser.add_argument("--eval-episodes", type=int, default=10, help="last training episodes averaged")
    parser.add_argument("--alpha", type=float, default=None, help="I2NAC/INAC npg_learning_rate")
    parser.add_argument("--alpha-v", type=float, default=None, help="I2NAC/INAC critic_learning_rate")
    parser.add_argument("--alpha-theta", type=float, default=None, help="I2NAC/INAC learning_rate")
    parser.add_argument("--beta", type=float, default=None, help="I2NAC beta (INAC is always 0)")
    parser.add_argument("--warmup-episodes", type=int, default=None, help="I2NAC/INAC warmup_episodes")
    parser.add_argument("--threads", type=int, default=1, help="torch.set_num_threads (default 1)")
    args = parser.parse_args(argv)
    if args.steps < 1 or args.eval_episodes < 1:
        parser.error("--steps and --eval-episodes must be >= 1")

    torch.set_num_threads(args.threads)
    warmup = DEFAULTS["warmup_episodes"] if args.warmup_episodes is None else args.warmup_episodes
    if {"i2nac", "inac"} & set(args.algos) and args.steps <= warmup * EPISODE_LENGTH:
        print(
            f"[learning] WARNING: --steps {args.steps} <= warm-up ({warmup} episodes x {EPISODE_LENGTH} steps): "
            "I2NAC/INAC will not update their policy (see policy_update_steps)",
            file=sys.stderr,
            flush=True,
        )
    algorithms: dict[str, Any] = {}
    for algo in args.algos:
        start = time.perf_counter()
        runs = []
        for seed in args.seeds:
            print(f"[learning] {algo} seed {seed}: {args.steps} steps ...", file=sys.stderr, flush=True)
            run = run_one(algo, seed, args)
            runs.append(run)
            status = "DIVERGED" if run["diverged"] else ("ERROR" if "error" in run else "ok")
            print(
                f"[learning] {algo} seed {seed}: {status} train={run.get('train_reward_per_step')} "
                f"eval={run.get('eval_reward_per_step')} ({run['wall_seconds']:.0f} s)",
                file=sys.stderr,
                flush=True,
            )
        algorithms[algo] = {
            "hyperparameters": "SB3 PPO defaults" if algo == "ppo" else {**i2nac_kwargs(algo, args)},
            "runs": runs,
            "train_reward_per_step": summary([r.get("train_reward_per_step") for r in runs]),
            "eval_reward_per_step": summary([r.get("eval_reward_per_step") for r in runs]),
            "n_diverged": sum(r["diverged"] for r in runs),
            "n_errors": sum("error" in r for r in runs),
            "wall_seconds": time.perf_counter() - start,
        }
        if algo == "inac":
            algorithms[algo]["hyperparameters"]["beta"] = 0.0

    out: dict[str, Any] = {
        "benchmark": "learning",
        "env": ENV_ID,
        "n_envs": 1,
        "steps": args.steps,
        "seeds": args.seeds,
        "eval_episodes": args.eval_episodes,
        "deterministic_eval_episodes": N_EVAL_EPISODES,
        "metric": "average reward per step (max 1)",
        "torch_threads": torch.get_num_threads(),
        "algorithms": algorithms,
        "versions": {
            "torch": torch.__version__,
            "numpy": np.__version__,
            "sb3_i2nac": sb3_i2nac.__version__,
        },
        "machine": {"processor": platform.processor(), "cpu_count": os.cpu_count()},
    }
    print(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main()
