"""Population-engine throughput: learner-steps/s against K and threads, and the projected wall time of a grid.

Not a test: prints one JSON object. Each configuration builds K learners with the grid's settings at the
library's default step sizes (none diverges: frozen learners would cost nothing and flatter the number), runs
two steps (compiling or loading the kernel), then times ``--steps`` steps of all K in one kernel call.

    python benchmarks/sweep_throughput.py [--k 256 1024 4096] [--steps 3000] [--threads 1 2] [--episodes 2000]

The projection assumes no learner diverges (an upper bound: a divergent learner costs nothing after it froze).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import sys
import time
from pathlib import Path

import numba

from sb3_i2nac.config import DEFAULTS
from sb3_i2nac.sweep.engine import Population
from sb3_i2nac.sweep.grid import Grid

ROOT = Path(__file__).resolve().parents[1]


def measure_throughput(grid: Grid, num_learners: int, steps: int, threads: int = 1) -> float:
    """Learner-steps per second of the engine (also engine_vs_torch.py's measure): ``num_learners`` learners
    with the grid's settings at the library's default step sizes, policy updates on (no warm-up), ``steps``
    steps in one kernel call after a short call that compiles or loads the kernel. Frozen learners cost
    nothing, so a benchmark of divergent sets would flatter the engine: this one raises if any learner
    diverged."""
    # one episode long enough for the measurement (an episode's steps cost the same whatever its length)
    spec = dataclasses.replace(grid.learner_spec(), warmup_episodes=0, episode_steps=steps + 2)
    k = num_learners
    population = Population(
        [DEFAULTS["npg_learning_rate"]] * k,
        [DEFAULTS["critic_learning_rate"]] * k,
        [DEFAULTS["learning_rate"]] * k,
        [DEFAULTS["beta"]] * k,
        spec,
        seed=grid.seed,
    )
    before = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        population.reset_episode()
        population.step(2)
        start = time.perf_counter()
        population.step(steps)
        seconds = time.perf_counter() - start
    finally:
        numba.set_num_threads(before)
    if not population.active.all():
        raise RuntimeError("a learner diverged during the throughput measurement; its steps were not computed")
    return k * steps / seconds


def main() -> None:
    from sb3_i2nac.sweep.grid import load_grid

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--k", type=int, nargs="+", default=[256, 1024, 4096])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--episodes", type=int, default=None, help="episodes per run for the projection")
    parser.add_argument("--grid", default=str(ROOT / "grids" / "paper_grid.yml"))
    args = parser.parse_args()

    grid = load_grid(args.grid, episodes=args.episodes)
    total_steps = grid.num_runs * grid.episodes * grid.learner_spec().episode_steps
    rows = []
    for k in args.k:
        for threads in args.threads:
            start = time.perf_counter()
            rate = measure_throughput(grid, k, args.steps, threads=threads)
            rows.append(
                {
                    "K": k,
                    "threads": threads,
                    "learner_steps_per_s": round(rate),
                    "seconds_including_setup": round(time.perf_counter() - start, 1),
                }
            )
            print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    best = max(rows, key=lambda r: r["learner_steps_per_s"])
    print(
        json.dumps(
            {
                "benchmark": "sweep_throughput",
                "rows": rows,
                "best": best,
                "grid": {"runs": grid.num_runs, "episodes": grid.episodes, "learner_steps": total_steps},
                "projected_grid_hours_without_divergence": round(total_steps / best["learner_steps_per_s"] / 3600, 2),
                "versions": {"numba": numba.__version__, "python": platform.python_version()},
                "cpu_count": os.cpu_count(),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
