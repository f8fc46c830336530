"""Population-engine throughput: learner-steps/s against K, and the projected wall time of the paper grid.

Not a test: prints one JSON object. Each configuration builds a population of the paper grid's first K
runs (the real per-learner step sizes), runs a few warm-up steps (and the compilation, with --compile),
then times ``--steps`` steps of all K learners.

    python benchmarks/sweep_throughput.py [--k 100 1000 4000] [--steps 200] [--device cpu] [--compile]
                                          [--threads 1] [--episodes 1000] [--dtype float64 float32]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import torch as th

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    from sb3_i2nac.sweep.engine import DTYPES
    from sb3_i2nac.sweep.grid import load_grid
    from sb3_i2nac.sweep.run import measure_throughput

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--k", type=int, nargs="+", default=[100, 1000, 4000])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--compile", action="store_true", help="also time the torch.compile'd step")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--episodes", type=int, default=None, help="episodes per run for the projection")
    parser.add_argument("--grid", default=str(ROOT / "zoo_configs" / "paper_grid.yml"))
    parser.add_argument(
        "--dtype", nargs="+", default=["float64"], choices=list(DTYPES), help="precisions, timed in turn"
    )
    args = parser.parse_args()
    th.set_num_threads(args.threads)

    grids = {dtype: load_grid(args.grid, episodes=args.episodes, dtype=dtype) for dtype in args.dtype}
    grid = grids[args.dtype[0]]
    total_steps = grid.num_runs * grid.episodes * grid.learner_spec().episode_steps
    rows = []
    modes = [False, True] if args.compile else [False]
    for k in args.k:
        for compiled in modes:
            for dtype in args.dtype:
                start = time.perf_counter()
                rate = measure_throughput(grids[dtype], k, args.steps, args.device, compile=compiled)
                rows.append(
                    {
                        "K": k,
                        "compiled": compiled,
                        "dtype": dtype,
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
                "device": args.device,
                "torch_threads": args.threads,
                "rows": rows,
                "best": best,
                "target_learner_steps_per_s": 3_000_000,
                "grid": {"runs": grid.num_runs, "episodes": grid.episodes, "learner_steps": total_steps},
                "projected_grid_hours_one_process": round(total_steps / best["learner_steps_per_s"] / 3600, 2),
                "versions": {"torch": th.__version__, "python": platform.python_version()},
                "cpu_count": __import__("os").cpu_count(),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
