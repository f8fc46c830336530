"""``i2nac-sweep``: run a step-size grid with the population engine, and report it.

i2nac-sweep run CONFIG --out DIR [--episodes E] [--runs N] [--device cpu|cuda] [--no-progress]
i2nac-sweep report DIR
"""

from __future__ import annotations

import argparse
import json
import sys

from sb3_i2nac.sweep.grid import GridError, load_grid


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="i2nac-sweep", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run (or resume) a grid into a results folder")
    run.add_argument("config", help="grid file, e.g. zoo_configs/paper_grid.yml")
    run.add_argument("--out", required=True, help="results folder (resumable)")
    run.add_argument("--episodes", type=int, default=None, help="override the file's episodes per run")
    run.add_argument("--runs", type=int, default=None, help="override the file's runs per set")
    run.add_argument("--beta-rules", nargs="+", default=None, help="keep only these beta entries, e.g. alpha")
    run.add_argument("--device", default="cpu", choices=["cpu", "cuda"])
    run.add_argument("--workers", type=int, default=1, help="shards run at once in worker processes (CPU)")
    run.add_argument("--compile", action="store_true", help="fuse the engine step with torch.compile")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    report = sub.add_parser("report", help="write Table 1, figures and breakdowns into the results folder")
    report.add_argument("folder")
    args = parser.parse_args(argv)

    if args.command == "run":
        import torch as th

        try:
            grid = load_grid(args.config, episodes=args.episodes, runs=args.runs, beta_rules=args.beta_rules)
        except (GridError, OSError) as err:
            print(f"i2nac-sweep: {args.config}: {err}", file=sys.stderr)
            return 2
        if args.device == "cuda" and not th.cuda.is_available():
            print("i2nac-sweep: --device cuda, but torch sees no CUDA device", file=sys.stderr)
            return 2
        from sb3_i2nac.sweep.run import StoreMismatchError, run_grid

        print(
            f"grid {grid.config.get('name', args.config)}: {len(grid.sets)} sets x {grid.runs} runs = {grid.num_runs} "
            f"runs of {grid.episodes} episodes, {grid.num_shards} shards of {grid.shard_size}",
            file=sys.stderr,
        )
        try:
            done = run_grid(
                grid,
                args.out,
                device=args.device,
                progress=not args.no_progress,
                workers=args.workers,
                compile=args.compile,
            )
        except StoreMismatchError as err:
            print(f"i2nac-sweep: {err}", file=sys.stderr)
            return 2
        print(json.dumps({"out": args.out, "shards_run": len(done), "num_shards": grid.num_shards}))
        return 0

    from sb3_i2nac.sweep.report import write_report

    result = write_report(args.folder)
    print(json.dumps({"table1": result["table"], "figures": result["figures"]}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
