"""Speed benchmark: environment steps per second of ``model.learn`` on PendulumSwingUp-v0 (or ``--env``).

Compares I2NAC and INAC (this package) against SB3's A2C and PPO ("MlpPolicy", SB3 default
hyperparameters, ``device="cpu"``) in one process, one environment (``n_envs = 1``). Every algorithm gets
the plain env id, so each wraps it the same way (Monitor + DummyVecEnv).

Each run constructs the model (not timed) and then times ``model.learn(steps)``; the rate is
``model.num_timesteps / seconds``, since PPO rounds the budget up to whole rollouts of 2048 steps.
Repeats are interleaved (a2c, ppo, i2nac, inac, a2c, ...) so that slow drifts of the machine hit every
algorithm alike; the median over repeats is reported.

``--warmup-episodes`` defaults to 0 for I2NAC/INAC (the library default is 100 episodes = 100k steps), so
that the policy update ``theta += alpha_theta w`` is part of what is timed.

Not a test: prints one JSON object on stdout (progress goes to stderr). Usage::

    python benchmarks/speed.py [--steps 20000] [--repeats 3] [--warmup-episodes 0] [--env CartPole-v1]

The first I2NAC/INAC model of the process loads (or, on a fresh machine, compiles) the kernels: a short
untimed ``learn`` of each runs before the timed repeats.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
import warnings
from typing import Any

import numpy as np
import torch

import sb3_i2nac  # noqa: F401  (registers PendulumSwingUp-v0)
from sb3_i2nac import I2NAC, INAC

ENV_ID = "PendulumSwingUp-v0"
ALGOS = ("a2c", "ppo", "i2nac", "inac", "i2nac_vec", "ppo_vec")


def make_model(algo: str, seed: int, warmup_episodes: int, env_id: str = ENV_ID) -> Any:
    """The model for one timed run (constructed outside the timer). ``*_vec``: the algorithm on
    :class:`envs.PendulumSwingUpVecEnv` (the same task, one compiled call per step) instead of the env id."""
    from stable_baselines3 import A2C, PPO

    if algo.endswith("_vec"):
        if env_id != ENV_ID:
            raise ValueError(f"{algo} runs on PendulumSwingUpVecEnv: only for --env {ENV_ID}, not {env_id}")
        from envs import PendulumSwingUpVecEnv

        env_id = PendulumSwingUpVecEnv(n_envs=1, seed=seed)
        algo = algo.removesuffix("_vec")
    if algo == "a2c":
        return A2C("MlpPolicy", env_id, device="cpu", seed=seed, verbose=0)
    if algo == "ppo":
        return PPO("MlpPolicy", env_id, device="cpu", seed=seed, verbose=0)
    cls = I2NAC if algo == "i2nac" else INAC
    return cls("MlpPolicy", env_id, warmup_episodes=warmup_episodes, device="cpu", seed=seed, verbose=0)


def time_learn(algo: str, steps: int, seed: int, warmup_episodes: int, env_id: str = ENV_ID) -> dict[str, float]:
    model = make_model(algo, seed, warmup_episodes, env_id)
    start = time.perf_counter()
    model.learn(steps)
    seconds = time.perf_counter() - start
    n = int(model.num_timesteps)
    return {"steps": n, "seconds": seconds, "steps_per_s": n / seconds}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000, help="env steps per algorithm and repeat")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per algorithm (median reported)")
    parser.add_argument(
        "--warmup-episodes",
        type=int,
        default=0,
        help="I2NAC/INAC warmup_episodes (default 0: the policy update is timed too)",
    )
    parser.add_argument("--algos", nargs="+", choices=ALGOS, default=None,
                        help="subset to time (default: all; without the *_vec ones for another --env)")  # fmt: skip
    parser.add_argument("--threads", type=int, default=1, help="torch.set_num_threads (default 1)")
    parser.add_argument("--env", default=ENV_ID, help=f"gymnasium id (default {ENV_ID})")
    args = parser.parse_args(argv)
    if args.algos is None:
        args.algos = [a for a in ALGOS if args.env == ENV_ID or not a.endswith("_vec")]
    if args.steps < 1 or args.repeats < 1 or args.warmup_episodes < 0:
        parser.error("--steps and --repeats must be >= 1, --warmup-episodes >= 0")

    torch.set_num_threads(args.threads)
    runs: dict[str, list[dict[str, float]]] = {a: [] for a in args.algos}
    caught: list[str] = []
    with warnings.catch_warnings(record=True) as records:
        warnings.simplefilter("always")
        for algo in args.algos:
            if algo in ("i2nac", "inac", "i2nac_vec"):
                make_model(algo, 0, args.warmup_episodes, args.env).learn(200)  # load the compiled kernels
        for rep in range(args.repeats):
            for algo in args.algos:
                result = time_learn(algo, args.steps, seed=rep, warmup_episodes=args.warmup_episodes, env_id=args.env)
                runs[algo].append(result)
                print(
                    f"[speed] repeat {rep + 1}/{args.repeats} {algo}: {result['steps_per_s']:.0f} steps/s "
                    f"({result['steps']} steps in {result['seconds']:.2f} s)",
                    file=sys.stderr,
                    flush=True,
                )
    for rec in records:
        msg = f"{rec.category.__name__}: {rec.message}"
        if msg not in caught:
            caught.append(msg)

    algorithms: dict[str, Any] = {}
    for algo, results in runs.items():
        rates = [r["steps_per_s"] for r in results]
        algorithms[algo] = {
            "steps_per_s_median": statistics.median(rates),
            "steps_per_s_repeats": rates,
            "seconds_repeats": [r["seconds"] for r in results],
            "steps_timed": results[0]["steps"],
        }
    median = {algo: entry["steps_per_s_median"] for algo, entry in algorithms.items()}
    ratios = {
        f"i2nac/{base}": median["i2nac"] / median[base]
        for base in ("a2c", "ppo", "inac")
        if "i2nac" in median and base in median
    }
    for algo in ("i2nac", "ppo"):  # what the compiled VecEnv gives each (same task, same seeds)
        if algo in median and f"{algo}_vec" in median:
            ratios[f"{algo}_vec/{algo}"] = median[f"{algo}_vec"] / median[algo]

    import gymnasium
    import stable_baselines3

    out: dict[str, Any] = {
        "benchmark": "speed",
        "env": args.env,
        "n_envs": 1,
        "steps_requested": args.steps,
        "repeats": args.repeats,
        "i2nac_warmup_episodes": args.warmup_episodes,
        "torch_threads": torch.get_num_threads(),
        "algorithms": algorithms,
        "ratios": ratios,
        "target_i2nac_over_a2c": 10.0,
        "target_met": ratios["i2nac/a2c"] >= 10.0 if "i2nac/a2c" in ratios else None,
        "warnings": caught,
        "versions": {
            "python": platform.python_version(),
            "torch": torch.__version__,
            "numpy": np.__version__,
            "gymnasium": gymnasium.__version__,
            "stable_baselines3": stable_baselines3.__version__,
            "sb3_i2nac": sb3_i2nac.__version__,
        },
        "machine": {
            "processor": platform.processor(),
            "machine": platform.machine(),
            "cpu_count": os.cpu_count(),
            "platform": platform.platform(),
        },
    }
    print(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main()
