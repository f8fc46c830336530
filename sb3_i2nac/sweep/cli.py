"""``i2nac-sweep``: run a step-size grid with the population engine, and report it.

i2nac-sweep run CONFIG --out DIR [--episodes E] [--runs N] [--seed S]
                [--algorithms NAME ...] [--beta-rules RULE ...] [--step-sizes KEY=[V,...] ...]
                [--shard-size K] [--learner KEY=VALUE ...]
                [--no-progress]
                [--workers N] [--threads T] [--checkpoint-seconds S] [--continue-from OLD]
                [--executor local|ray] [--address auto|HOST:PORT] [--shards-per-worker N] [--ray-num-cpus N]
i2nac-sweep report DIR [--tensorboard LOGDIR] (table1.md/.csv, sets.csv, divergence.json, best_sets.json,
                curves_*.png; every set as a TensorBoard run with its hyperparameters and outcome)
i2nac-sweep report DIR DIR ... --out OUT [--tensorboard LOGDIR]   (stores that are parts of one grid, as one)
i2nac-sweep compare DIR [DIR ...] --out OUT   (one Table 1, paired comparisons, heat maps over stores' sets.csv)
                [--paper] [--slice alpha_v=V alpha_theta=T ...]   (also sets.csv of every group, the learning
                curves of every set, the divergent-set rate per step size; a figure per (alpha_v, alpha_theta) slice)
i2nac-sweep status DIR
i2nac-sweep export DIR --set S --run R --out MODEL.zip   (a stored run's final state as an I2NAC/INAC model)

A failure is one line on stderr naming the file, folder or key, exit code 2 (1: a worker or Ray task failed;
130: interrupted, Ctrl-C: rerun the same command to resume from the last checkpoint).
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from typing import Any

from sb3_i2nac.sweep.executors import check_options
from sb3_i2nac.sweep.grid import GridError, load_grid
from sb3_i2nac.sweep.ray_executor import INSTALL_HINT as RAY_INSTALL_HINT
from sb3_i2nac.sweep.shard import CHECKPOINT_SECONDS

#: ``run_grid``'s options as ``i2nac-sweep run`` spells them (in the messages of ``check_options``)
FLAGS = {
    "executor": "--executor",
    "workers": "--workers",
    "threads": "--threads",
    "checkpoint_seconds": "--checkpoint-seconds",
    "continue_from": "--continue-from",
    "address": "--address",
    "num_cpus": "--ray-num-cpus",
    "shards_per_task": "--shards-per-worker",
    "max_retries": "--ray-max-retries",
}


class _UsageError(Exception):
    """Arguments that do not go together: ``main`` reports them as argparse does (usage, exit code 2)."""


def _grid_options(args: argparse.Namespace) -> dict[str, Any]:
    """``run``'s options as :func:`load_grid`'s keyword arguments (the grid file's overrides); ``ValueError``
    naming a malformed ``--learner`` or ``--step-sizes`` pair."""
    return {
        "learner": _key_values(args.learner),
        "episodes": args.episodes,
        "runs": args.runs,
        "seed": args.seed,
        "beta_rules": args.beta_rules,
        "shard_size": args.shard_size,
        "algorithms": args.algorithms,
        "step_sizes": _key_values(args.step_sizes, "--step-sizes"),
    }


def _key_values(items: list[str] | None, flag: str = "--learner") -> dict[str, object] | None:
    """``["gamma=0.99", "policy_kwargs.init_scale=1"]`` -> ``{"gamma": 0.99, ...}`` (values read as YAML)."""
    import yaml

    if items is None:
        return None
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"{flag}: expected KEY=VALUE, got {item!r}")
        try:
            out[key] = yaml.safe_load(value)
        except yaml.YAMLError:
            raise ValueError(f"{flag} {key}: cannot read {value!r} (YAML)") from None
    return out


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="i2nac-sweep", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run (or resume) a grid into a results folder")
    run.set_defaults(handler=_run)
    run.add_argument("config", help="grid file, e.g. grids/paper_grid.yml")
    run.add_argument("--out", required=True, help="results folder (resumable)")
    run.add_argument("--episodes", type=int, default=None, help="override the file's episodes per run")
    run.add_argument("--runs", type=int, default=None, help="override the file's runs per set")
    run.add_argument(
        "--seed", type=int, default=None, help="override the file's seed: other random numbers (a replication)"
    )
    run.add_argument("--algorithms", nargs="+", default=None, help="keep only these algorithms of the file")
    run.add_argument("--beta-rules", nargs="+", default=None, help="keep only these beta entries, e.g. alpha")
    run.add_argument(
        "--step-sizes",
        nargs="+",
        default=None,
        metavar="KEY=[V,...]",
        help="keep only these values of a step-size list, e.g. alpha_theta=[1e-4,5e-5] (a part of the grid whose "
        "runs are the whole grid's; compare joins the parts' reports)",
    )
    run.add_argument("--shard-size", type=int, default=None, help="override the file's learners per shard")
    run.add_argument(
        "--learner",
        nargs="+",
        default=None,
        metavar="KEY=VALUE",
        help="override learner settings, e.g. gamma=0.99 policy_kwargs.init_scale=1 (values read as YAML)",
    )
    run.add_argument("--workers", type=int, default=None, help="shards run at once in worker processes")
    run.add_argument(
        "--threads", type=int, default=None, help="numba threads of a single worker (default: one per core)"
    )
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument(
        "--continue-from",
        default=None,
        metavar="OLD",
        help="a finished store of the same grid at fewer episodes: its runs continue to --episodes, only the new "
        "episodes are computed (local executor)",
    )
    run.add_argument(
        "--checkpoint-seconds",
        type=float,
        default=None,
        help="seconds between checkpoints of the shards in flight, which a rerun continues "
        f"(local executor; default {CHECKPOINT_SECONDS:g}, 0: after every episode)",
    )
    ray_opts = run.add_argument_group("Ray executor (--executor ray)", f"needs Ray: {RAY_INSTALL_HINT}")
    ray_opts.add_argument("--executor", choices=["local", "ray"], default="local", help="where the shards run")
    ray_opts.add_argument("--address", default=None, help="Ray cluster to join (auto, HOST:PORT); default: a local one")
    ray_opts.add_argument("--ray-num-cpus", type=int, default=None, help="CPUs of the local Ray runtime (default all)")
    ray_opts.add_argument(
        "--shards-per-worker", type=int, default=None, help="shards per Ray task, run in one worker process (default 1)"
    )
    ray_opts.add_argument("--ray-max-retries", type=int, default=None, help="reruns of a task whose worker died (3)")
    report = sub.add_parser("report", help="write Table 1, figures and breakdowns into the results folder")
    report.set_defaults(handler=_report)
    report.add_argument("folders", nargs="+", metavar="folder", help="a store, or stores that are parts of one grid")
    report.add_argument(
        "--out", default=None, help="where the report goes (default: the store; needed for several stores)"
    )
    report.add_argument(
        "--tensorboard", default=None, metavar="LOGDIR", help="also write every set as a TensorBoard HParams run"
    )
    compare = sub.add_parser(
        "compare", help="one Table 1, paired comparisons and heat maps over stores' reports (their sets.csv)"
    )
    compare.set_defaults(handler=_compare)
    compare.add_argument("folders", nargs="+", help="reported stores (each with manifest.json and sets.csv)")
    compare.add_argument("--out", required=True, help="folder for table1.md/.csv, paired.json, heatmap_*.png")
    compare.add_argument(
        "--paper",
        action="store_true",
        help="also sets.csv of every group, every group's learning curves from the block means "
        "(curves_blocks_*.png, the paper's figure form) and the divergent-set rate per step size "
        "(divergence_by_step_size.csv/.png)",
    )
    compare.add_argument(
        "--slice",
        nargs=2,
        action="append",
        default=None,
        metavar=("alpha_v=V", "alpha_theta=T"),
        help="a figure of one (alpha_v, alpha_theta) slice: every group's curves at each alpha on shared axes, and "
        "the final reward against alpha (repeatable)",
    )
    status = sub.add_parser("status", help="finished shards and checkpoints of a results folder (computes nothing)")
    status.set_defaults(handler=_status)
    status.add_argument("folder")
    export = sub.add_parser("export", help="a stored run's final state as an SB3 model zip (I2NAC.load takes it)")
    export.set_defaults(handler=_export)
    export.add_argument("folder")
    export.add_argument("--set", type=int, required=True, help="the set's index (sets.csv's 'set' column)")
    export.add_argument("--run", type=int, required=True, help="the run of the set, 0..runs-1")
    export.add_argument("--out", required=True, help="the model file to write (.zip)")
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    """A warning as one line on stderr (``warnings.showwarning`` while ``main`` runs)."""
    print(f"i2nac-sweep: warning: {message}", file=sys.stderr)


def _os_error(err: OSError) -> str:
    """An OSError in one line naming the file (``str(err)`` for ours, which carry their message)."""
    if err.filename is not None and err.strerror:
        return f"{err.filename}: {err.strerror}"
    return str(err)


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    with warnings.catch_warnings():  # restores the display on return: main may run in-process
        warnings.showwarning = _show_warning  # a warning is one line too
        try:
            return args.handler(args)
        except _UsageError as err:
            parser.error(str(err))
        except KeyboardInterrupt:
            resume = "; rerun the same command to resume from the last checkpoint" if args.command == "run" else ""
            print(f"\ni2nac-sweep: interrupted{resume}", file=sys.stderr)
            return 130


def _run(args: argparse.Namespace) -> int:
    options = {
        "workers": args.workers,
        "threads": args.threads,
        "checkpoint_seconds": args.checkpoint_seconds,
        "address": args.address,
        "num_cpus": args.ray_num_cpus,
        "shards_per_task": args.shards_per_worker,
        "max_retries": args.ray_max_retries,
    }
    try:  # before anything is loaded or written
        check_options(args.executor, **options, continue_from=args.continue_from, names=FLAGS)
        grid_options = _grid_options(args)
    except ValueError as err:
        raise _UsageError(str(err)) from None
    try:
        grid = load_grid(args.config, **grid_options)
    except (GridError, OSError) as err:
        print(f"i2nac-sweep: {args.config}: {err}", file=sys.stderr)
        return 2
    from sb3_i2nac.sweep.executors import WorkerDiedError, run_grid
    from sb3_i2nac.sweep.ray_executor import RayNotInstalledError, ShardsFailedError, require_ray
    from sb3_i2nac.sweep.store import StoreInUseError, StoreMismatchError, continue_store

    if args.executor == "ray":
        try:
            require_ray()
        except RayNotInstalledError as err:
            print(f"i2nac-sweep: {err}", file=sys.stderr)
            return 1
    if args.continue_from is not None:
        try:
            seeded = continue_store(grid, args.out, args.continue_from)
        except StoreInUseError as err:
            print(f"i2nac-sweep: {err}", file=sys.stderr)
            return 2
        except (StoreMismatchError, ValueError) as err:
            print(f"i2nac-sweep: --continue-from {args.continue_from}: {err}", file=sys.stderr)
            return 2
        except OSError as err:  # a source that is not a store (its message names it), or an --out not writable
            print(f"i2nac-sweep: {_os_error(err)}", file=sys.stderr)
            return 2
        print(f"continuing {len(seeded)} shards of {args.continue_from}", file=sys.stderr)

    print(
        f"grid {grid.config.get('name', args.config)}: {len(grid.sets)} sets x {grid.runs} runs = {grid.num_runs} "
        f"runs of {grid.episodes} episodes, {grid.num_shards} shards of {grid.shard_size}",
        file=sys.stderr,
    )
    try:
        done = run_grid(grid, args.out, progress=not args.no_progress, executor=args.executor, **options)
    except (StoreMismatchError, StoreInUseError) as err:
        print(f"i2nac-sweep: {err}", file=sys.stderr)
        return 2
    except (WorkerDiedError, ShardsFailedError) as err:
        print(f"i2nac-sweep: {err}", file=sys.stderr)
        return 1
    except ConnectionError as err:  # no Ray cluster at --address
        if args.executor != "ray":
            raise
        print(f"i2nac-sweep: {err}", file=sys.stderr)
        return 1
    except OSError as err:  # an --out that cannot be written (read-only, a file, no space left)
        print(f"i2nac-sweep: cannot write the store {args.out}: {_os_error(err)}", file=sys.stderr)
        return 2
    print(json.dumps({"out": args.out, "shards_run": len(done), "num_shards": grid.num_shards}))
    return 0


def _report(args: argparse.Namespace) -> int:
    from sb3_i2nac.sweep.report import write_report
    from sb3_i2nac.sweep.store import shard_path
    from sb3_i2nac.sweep.tensorboard_runs import write_tensorboard

    if len(args.folders) > 1 and args.out is None:
        raise _UsageError(f"a report over {len(args.folders)} stores needs --out")
    try:
        result = write_report(args.folders, args.out)
    except ValueError as err:
        print(f"i2nac-sweep report: {err}", file=sys.stderr)
        return 2
    except OSError as err:  # not a store, no finished shard, a folder that cannot be written
        print(f"i2nac-sweep report: {_os_error(err)}", file=sys.stderr)
        return 2
    for part in result["parts"]:
        for shard, reason in part["unusable_shards"].items():
            print(
                f"i2nac-sweep report: warning: {shard_path(part['store'], int(shard))}: {reason}; counted as missing "
                "(the next run recomputes it)",
                file=sys.stderr,
            )
    summary = {"table1": result["table"], "figures": result["figures"]}
    if args.tensorboard is not None:
        written = write_tensorboard(args.folders, args.tensorboard)
        summary["tensorboard"] = {"logdir": args.tensorboard, "sets": written}
    print(json.dumps(summary, indent=2))
    return 0


def _compare(args: argparse.Namespace) -> int:
    from sb3_i2nac.sweep.compare import parse_slice, write_comparison

    try:
        slices = [parse_slice(items) for items in args.slice or []]
    except ValueError as err:
        raise _UsageError(str(err)) from None
    try:
        result = write_comparison(args.folders, args.out, paper=args.paper, slices=slices)
    except ValueError as err:
        print(f"i2nac-sweep compare: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"i2nac-sweep compare: {_os_error(err)}", file=sys.stderr)
        return 2
    for part in result["partly_finished"]:
        print(
            f"i2nac-sweep compare: warning: {part['store']} reports {part['sets']} of its grid's {part['grid_sets']} "
            "sets (partly finished, or reported before it finished)",
            file=sys.stderr,
        )
    figures = result["figures"] + result["paper_figures"]
    print(json.dumps({"out": args.out, "table1": result["table1"], "figures": figures}, indent=2))
    return 0


def _status(args: argparse.Namespace) -> int:
    from sb3_i2nac.sweep.store import store_status

    try:
        status = store_status(args.folder)
    except (OSError, ValueError) as err:
        print(f"i2nac-sweep status: {_os_error(err) if isinstance(err, OSError) else err}", file=sys.stderr)
        return 2
    for bad in status["unusable_shards"]:
        print(
            f"i2nac-sweep status: warning: {bad['file']}: {bad['reason']}; counted as missing (the next run "
            "recomputes it)",
            file=sys.stderr,
        )
    print(json.dumps(status, indent=2))
    return 0


def _export(args: argparse.Namespace) -> int:
    from sb3_i2nac.sweep.store import export_run, model_file

    try:
        model = export_run(args.folder, args.set, args.run, args.out)
    except (ValueError, KeyError) as err:
        named = "" if str(args.folder) in str(err) else f"{args.folder}: "
        print(f"i2nac-sweep export: {named}{err}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"i2nac-sweep export: {_os_error(err)}", file=sys.stderr)
        return 2
    written = str(model_file(args.out))
    print(json.dumps({"model": written, "class": type(model).__name__, "episodes": model.episodes_completed}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
