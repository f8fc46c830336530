"""One-off measurement: the numba engine against the torch engine it replaced, in ONE process.

The torch engine (compiled with ``torch.compile``, float64) was deleted by the commit that added
``sb3_i2nac/kernels.py``; this script imports it from a copy of the previous checkout renamed to
``sb3_i2nac_old`` / ``envs_old`` (made by ``make_old_copy`` below from ``git worktree add DIR <old commit>``),
runs both on the paper grid's first K runs, interleaved, and prints JSON. Kept to document how the number in
benchmarks/README.md was obtained; it needs that copy, so it is not part of ``make bench``.

    git worktree add /tmp/old df46e3b
    python benchmarks/engine_vs_torch.py --old-tree /tmp/old [--k 1024] [--steps 200] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import platform
import re
import shutil
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def make_old_copy(old_tree: Path, dest: Path) -> None:
    """Copy the old packages as ``sb3_i2nac_old`` and ``envs_old`` with their imports renamed."""
    for name in ("sb3_i2nac", "envs"):
        target = dest / f"{name}_old"
        shutil.rmtree(target, ignore_errors=True)
        shutil.copytree(old_tree / name, target)
    for path in dest.rglob("*.py"):
        text = path.read_text()
        text = re.sub(r"\bsb3_i2nac\b", "sb3_i2nac_old", text)
        text = re.sub(r"(from|import) envs\b", r"\1 envs_old", text)
        text = text.replace('"envs.', '"envs_old.').replace("(sb3_i2nac_old, envs)", "(sb3_i2nac_old, envs_old)")
        path.write_text(text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old-tree", type=Path, required=True, help="a checkout of the torch engine's commit")
    parser.add_argument("--k", type=int, default=1024)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    copy = Path("/tmp/sb3_i2nac_old_copy")
    make_old_copy(args.old_tree, copy)
    sys.path.insert(0, str(copy))
    import numba
    import torch as th
    from sb3_i2nac_old.sweep.grid import load_grid as load_grid_old
    from sb3_i2nac_old.sweep.run import measure_throughput as measure_old
    from sweep_throughput import measure_throughput  # (this folder: the script's own)

    from sb3_i2nac.sweep.grid import load_grid

    grid_file = ROOT / "grids" / "paper_grid.yml"
    new_grid, old_grid = load_grid(grid_file), load_grid_old(grid_file)
    th.set_num_threads(1)
    rates: dict[str, list[float]] = {"torch_compiled_1thread": [], "numba_1thread": [], "numba_2threads": []}
    measure_old(old_grid, args.k, 20, compile=True)  # compile outside the timing
    for _ in range(args.repeats):
        rates["torch_compiled_1thread"].append(measure_old(old_grid, args.k, args.steps, compile=True))
        rates["numba_1thread"].append(measure_throughput(new_grid, args.k, args.steps, threads=1))
        rates["numba_2threads"].append(measure_throughput(new_grid, args.k, args.steps, threads=2))
    median = {name: statistics.median(values) for name, values in rates.items()}
    print(
        json.dumps(
            {
                "K": args.k,
                "steps": args.steps,
                "learner_steps_per_s": {name: [round(v) for v in values] for name, values in rates.items()},
                "median": {name: round(v) for name, v in median.items()},
                "numba_1thread_over_torch": round(median["numba_1thread"] / median["torch_compiled_1thread"], 2),
                "numba_2threads_over_1thread": round(median["numba_2threads"] / median["numba_1thread"], 2),
                "machine": {"cpus": platform.processor() or platform.machine(), "numba": numba.__version__},
                "torch": th.__version__,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
