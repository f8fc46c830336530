"""The continuous-control benchmark: I2NAC and INAC against SB3's PPO and SAC on gymnasium's MuJoCo tasks.

Per contender, env and seed, one training run (one ``model.learn(budget)`` call) with a deterministic
evaluation every ``--eval-every`` env steps (``EVAL_EPISODES`` episodes on an env of its own seeded
``10_000 + seed``; the clocks paused while it runs), the return of every training episode (SB3's Monitor), and
the training time on the process CPU clock (``time.process_time``; torch and numba pinned to one thread). A run
that diverges (:class:`sb3_i2nac.DivergenceError`) is recorded as diverged with what it reached, never dropped.

Contenders (:data:`CONTENDERS`): ``i2nac`` and ``inac`` with the env's entry of ``zoo_configs/i2nac.yml`` /
``zoo_configs/inac.yml`` (what ``i2nac-zoo train --algo i2nac --env ENV -conf zoo_configs/i2nac.yml`` trains);
``ppo`` and ``sac`` with rl-zoo3's tuned hyperparameters for the env, read from the installed rl_zoo3's
``hyperparams/*.yml`` (the ``-v4`` entry where the zoo has no ``-v5`` one: the same task), PPO's
``normalize: true`` as SB3's ``VecNormalize`` (its evaluation env shares the training statistics, frozen).

Each run writes ``<out>/<env>/<contender>/seed_<k>.json`` when it ends (machine, versions, hyperparameters,
evaluations, training episodes), and an existing file is not run again: a benchmark split over several
invocations resumes. ``--report`` summarises every file present into ``<out>/table.json``, ``<out>/table.md``
and one ``<out>/<env>.png`` of learning curves per env (every contender on one axis; the mean over seeds with
the range of the seeds shaded).

    python benchmarks/continuous_control.py --envs Hopper-v5 --contenders i2nac ppo --seeds 0 1 2 \
        --out docs/bench/mujoco
    python benchmarks/continuous_control.py --report --out docs/bench/mujoco
    python benchmarks/continuous_control.py --quick --envs Hopper-v5 --out outputs/mujoco_quick   # 1 seed, 200k steps
"""

from __future__ import annotations

import os

if __name__ == "__main__":  # run as a script: one core per run (set before numba is imported; not when a
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # test imports this file after numba has started its threads)

import argparse
import json
import math
import statistics
import sys
import time
import traceback
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize, sync_envs_normalization

sys.path.insert(0, str(Path(__file__).resolve().parent))
from race import machine  # noqa: E402  (the benchmarks' one description of the machine)

from sb3_i2nac import I2NAC, INAC, DivergenceError  # noqa: E402
from sb3_i2nac.zoo import parse_ramp  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ENVS = ("InvertedPendulum-v5", "InvertedDoublePendulum-v5", "Hopper-v5", "Walker2d-v5", "HalfCheetah-v5", "Ant-v5")
EVAL_EPISODES = 10
EVAL_EVERY = 50_000
#: the reduced run of ``--quick`` (``make bench-mujoco``): one seed, this many steps
QUICK_STEPS = 200_000
#: keys of a zoo entry that are not the algorithm's keyword arguments
ZOO_ONLY = ("n_timesteps", "policy", "n_envs", "normalize", "env_wrapper", "frame_stack", "callback")


def _read_yaml(path: Path) -> dict[str, Any]:
    return yaml.load(path.read_text(), Loader=yaml.UnsafeLoader)  # the zoo's loader: !!float tags


def zoo_entry(algo: str, env_id: str) -> dict[str, Any]:
    """The env's hyperparameters for ``algo``: ours from ``zoo_configs/``, PPO's and SAC's from the installed
    rl_zoo3 (its ``-v4``, then ``-v2`` entry when it has no ``-v5`` one: the same task). Raises ``KeyError``
    naming the file if absent."""
    if algo in ("i2nac", "inac"):
        path = ROOT / "zoo_configs" / f"{algo}.yml"
    else:
        import rl_zoo3

        path = Path(rl_zoo3.__file__).parent / "hyperparams" / f"{algo}.yml"
    table = _read_yaml(path)
    for key in (env_id, env_id.replace("-v5", "-v4"), env_id.replace("-v5", "-v2")):
        if key in table:
            return {"source": f"{path.name}:{key}", **dict(table[key])}
    raise KeyError(f"{path} has no entry for {env_id}")


def algo_kwargs(entry: dict[str, Any]) -> dict[str, Any]:
    """A zoo entry as keyword arguments: ``policy_kwargs`` evaluated as the zoo does (``nn`` in scope), a
    ``ramp_<start>_<end>`` learning rate as :class:`sb3_i2nac.Ramp`, the zoo's own keys dropped."""
    kwargs = {k: v for k, v in entry.items() if k not in ZOO_ONLY and k != "source"}
    if isinstance(kwargs.get("policy_kwargs"), str):
        kwargs["policy_kwargs"] = eval(kwargs["policy_kwargs"], {"nn": torch.nn})  # noqa: S307 (the zoo's format)
    if isinstance(kwargs.get("learning_rate"), str):
        if kwargs["learning_rate"].startswith("ramp_"):
            kwargs["learning_rate"] = parse_ramp(kwargs["learning_rate"])
        elif kwargs["learning_rate"].startswith("lin_"):
            start = float(kwargs["learning_rate"][4:])
            kwargs["learning_rate"] = lambda progress, s=start: progress * s
    return kwargs


def _classes() -> dict[str, Any]:
    from stable_baselines3 import PPO, SAC

    return {"i2nac": I2NAC, "inac": INAC, "ppo": PPO, "sac": SAC}


CONTENDERS = ("i2nac", "inac", "ppo", "sac")


class BenchCallback(BaseCallback):
    """Evaluates every ``eval_every`` env steps with the clocks paused; records every training episode."""

    def __init__(self, eval_env: Any, eval_every: int, noisy_env: Any = None) -> None:
        super().__init__()
        self.eval_env, self.eval_every, self.noisy_env = eval_env, eval_every, noisy_env
        self.next_eval = eval_every
        self.paused = 0.0
        self.evaluations: list[dict[str, float]] = []
        self.episodes: list[list[float]] = []  # EPISODE_FIELDS: [env steps at its end, return, length]

    def _on_training_start(self) -> None:
        self.cpu0 = time.process_time()

    def cpu(self) -> float:
        return time.process_time() - self.cpu0 - self.paused

    def evaluate(self) -> None:
        start = time.process_time()
        returns, lengths = evaluate(self.model, self.eval_env)
        point = {"steps": int(self.num_timesteps), "mean": float(np.mean(returns)), "std": float(np.std(returns)),
                 "returns": [float(r) for r in returns], "lengths": lengths}  # fmt: skip
        if self.noisy_env is not None:  # the policy as it trains (sampled actions), on an env of its own
            noisy_returns, noisy_lengths = evaluate(self.model, self.noisy_env, deterministic=False)
            point["stochastic"] = {"mean": float(np.mean(noisy_returns)), "returns": [float(r) for r in noisy_returns],
                                   "lengths": noisy_lengths}  # fmt: skip
        self.paused += time.process_time() - start
        point["cpu_s"] = self.cpu()
        self.evaluations.append(point)
        print(f"[mujoco]   {point['steps']:>8} steps  {point['cpu_s']:7.0f} cpu s  eval {point['mean']:9.1f}",
              file=sys.stderr, flush=True)  # fmt: skip

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            if "episode" in info:
                self.episodes.append([int(self.num_timesteps), float(info["episode"]["r"]), int(info["episode"]["l"])])
        if self.num_timesteps >= self.next_eval:
            self.evaluate()
            while self.next_eval <= self.num_timesteps:
                self.next_eval += self.eval_every
        return True


def evaluate(model: Any, eval_env: Any, deterministic: bool = True) -> tuple[list[float], list[int]]:
    """``EVAL_EPISODES`` episodes of ``model`` on ``eval_env`` (a one-env VecEnv), deterministic (the mean action)
    or not (sampled actions, drawn from torch's generator, not from the model's training noise stream): their
    returns (the raw rewards: a ``VecNormalize`` evaluation env does not normalise them) and lengths."""
    if isinstance(eval_env, VecNormalize):
        sync_envs_normalization(model.get_env(), eval_env)
    returns, lengths, total, length = [], [], 0.0, 0
    obs = eval_env.reset()
    while len(returns) < EVAL_EPISODES:
        action, _ = model.predict(obs, deterministic=deterministic)
        obs, reward, done, infos = eval_env.step(action)
        total += float(eval_env.get_original_reward()[0] if isinstance(eval_env, VecNormalize) else reward[0])
        length += 1
        if done[0]:
            returns.append(total)
            lengths.append(length)
            total, length = 0.0, 0
    return returns, lengths


def parse_overrides(pairs: list[str]) -> dict[str, Any]:
    """``KEY=VALUE`` pairs (``--set``) as a dict, each value read as YAML (``1e-3`` a float, ``true`` a bool,
    a ``policy_kwargs`` string kept as the zoo's string). Raises ``ValueError`` naming a pair without ``=``."""
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ValueError(f"--set takes KEY=VALUE, got {pair!r}")
        out[key] = value if key == "policy_kwargs" else yaml.safe_load(value)
        if isinstance(out[key], str) and key != "policy_kwargs":
            try:
                out[key] = float(out[key])  # YAML 1.1 reads 1e-3 (no dot) as a string
            except ValueError:
                pass
    return out


def build(
    contender: str, env_id: str, seed: int, overrides: dict[str, Any] | None = None
) -> tuple[Any, Any, dict[str, Any], int]:
    """The model, its evaluation envs (the deterministic evaluation's, seeded ``10000 + seed``, and the sampled
    policy's, ``20000 + seed``), the zoo entry it was built from (with ``overrides`` applied), and the entry's
    budget."""
    entry = {**zoo_entry(contender, env_id), **(overrides or {})}
    kwargs = algo_kwargs(entry)
    n_envs = int(entry.get("n_envs", 1))
    wrapper = None
    if entry.get("env_wrapper"):  # the zoo's format: a class path, a list of them, or {path: kwargs}
        from rl_zoo3.utils import get_wrapper_class

        wrapper = get_wrapper_class(entry)
    env = make_vec_env(env_id, n_envs=n_envs, seed=seed, wrapper_class=wrapper)
    eval_env = make_vec_env(env_id, n_envs=1, seed=10_000 + seed, wrapper_class=wrapper)
    noisy_env = make_vec_env(env_id, n_envs=1, seed=20_000 + seed, wrapper_class=wrapper)
    if entry.get("normalize"):
        options = eval(entry["normalize"]) if isinstance(entry["normalize"], str) else {}  # noqa: S307
        env = VecNormalize(env, gamma=kwargs.get("gamma", 0.99), **options)
        eval_env = VecNormalize(eval_env, training=False, norm_reward=False, gamma=kwargs.get("gamma", 0.99))
        noisy_env = VecNormalize(noisy_env, training=False, norm_reward=False, gamma=kwargs.get("gamma", 0.99))
    cls = _classes()[contender]
    model = cls(entry.get("policy", "MlpPolicy"), env, seed=seed, device="cpu", **kwargs)
    return model, (eval_env, noisy_env), entry, int(float(entry["n_timesteps"]))


def warm_up(contender: str, env_id: str) -> None:
    """Load (on a fresh machine: compile) the compiled kernels before any clock starts: a throwaway model's
    first steps. Once per process, so not part of a run's time (PPO and SAC have nothing to compile)."""
    if contender in ("i2nac", "inac"):
        build(contender, env_id, 0)[0].learn(10)


def run_one(contender: str, env_id: str, seed: int, budget: int | None, eval_every: int,
            overrides: dict[str, Any] | None = None) -> dict[str, Any]:  # fmt: skip
    warm_up(contender, env_id)  # before the seed is set: the run itself is as without it
    model, (eval_env, noisy_env), entry, zoo_budget = build(contender, env_id, seed, overrides)
    budget = zoo_budget if budget is None else budget
    callback = BenchCallback(eval_env, eval_every, noisy_env)
    result: dict[str, Any] = {"contender": contender, "env": env_id, "seed": seed, "budget": budget,
                              "overrides": overrides or {},
                              "eval_every": eval_every, "eval_episodes": EVAL_EPISODES, "diverged": False}  # fmt: skip
    try:
        model.learn(budget, callback=callback)
    except DivergenceError as err:
        result.update(diverged=True, message=str(err))
    except Exception as err:  # noqa: BLE001  (one run's crash is recorded, not fatal)
        result.update(error=f"{type(err).__name__}: {err}", traceback=traceback.format_exc())
    cpu = callback.cpu()
    if (
        not result["diverged"]
        and "error" not in result
        and (not callback.evaluations or callback.evaluations[-1]["steps"] < model.num_timesteps)
    ):
        callback.evaluate()  # the final policy  # fmt: skip
    result.update(steps_done=int(model.num_timesteps), train_cpu_s=cpu,
                  cpu_s_per_1m_steps=cpu / max(model.num_timesteps, 1) * 1e6,
                  evaluations=callback.evaluations, episodes=callback.episodes,
                  hyperparameters={k: v for k, v in entry.items()})  # fmt: skip
    return result


def commit() -> str:
    """The checkout's commit (with ``+dirty`` where tracked files differ from it): a run's provenance."""
    import subprocess

    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()  # fmt: skip
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                               capture_output=True, text=True, check=True).stdout.strip()  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


# --- the report -------------------------------------------------------------------------------------------------
#: Student's t quantile (0.975) by degrees of freedom, for 95 % intervals over seeds
T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228,
        11: 2.201, 12: 2.179, 13: 2.160, 14: 2.145, 15: 2.131, 19: 2.093, 29: 2.045}  # fmt: skip


def mean_interval(values: list[float]) -> dict[str, Any]:
    """Mean and its 95 % t interval over seeds (sample s.d., n - 1); no interval for one value."""
    n = len(values)
    mean = statistics.fmean(values) if values else math.nan
    if n < 2:
        return {"n": n, "mean": mean, "ci95": None}
    t = T975.get(n - 1) or T975[max(k for k in T975 if k <= n - 1)]
    half = t * statistics.stdev(values) / math.sqrt(n)
    return {"n": n, "mean": mean, "ci95": [mean - half, mean + half]}


#: the fields of a run's ``episodes`` rows: ``[env steps when it ended, return, length]``
EPISODE_FIELDS = ("steps", "return", "length")


def late_episode_mean(run: dict[str, Any], field: str) -> float:
    """The mean ``field`` ("return" or "length") of the training episodes that ended in the last 10 % of the
    run's steps (nan if none did)."""
    column = EPISODE_FIELDS.index(field)
    cut = 0.9 * run["steps_done"]
    late = [episode[column] for episode in run["episodes"] if episode[0] > cut]
    return statistics.fmean(late) if late else math.nan


def summarise(runs: list[dict[str, Any]]) -> dict[str, Any]:
    finals = [r["evaluations"][-1]["mean"] for r in runs if r["evaluations"]]
    return {
        "seeds": sorted(r["seed"] for r in runs),
        "steps": sorted({r["steps_done"] for r in runs}),
        "final_eval": mean_interval(finals),
        # each seed's best evaluation (a policy that learned and then lost it shows here, not in final_eval)
        "best_eval": mean_interval([max(p["mean"] for p in r["evaluations"]) for r in runs if r["evaluations"]]),
        "last_10pct_training": mean_interval(
            [x for x in (late_episode_mean(r, "return") for r in runs) if not math.isnan(x)]
        ),
        # how long the late episodes last: a policy that stands still lasts 1000 steps at about 1 per step
        "last_10pct_length": mean_interval(
            [x for x in (late_episode_mean(r, "length") for r in runs) if not math.isnan(x)]
        ),
        "diverged": sum(r["diverged"] for r in runs),
        "errors": sum("error" in r for r in runs),
        "cpu_s_per_1m_steps": statistics.median(r["cpu_s_per_1m_steps"] for r in runs),
        "source": runs[0]["hyperparameters"].get("source"),
    } | (  # runs that evaluated the sampled policy too (table.json only; the tables' columns stay)
        {"final_eval_stochastic": mean_interval([r["evaluations"][-1]["stochastic"]["mean"] for r in runs])}
        if runs and all(r["evaluations"] and "stochastic" in r["evaluations"][-1] for r in runs)
        else {}
    )


def _fmt(stat: dict[str, Any]) -> str:
    if stat["n"] == 0:
        return "—"
    if stat["ci95"] is None:
        return f"{stat['mean']:.0f}"
    return f"{stat['mean']:.0f} [{stat['ci95'][0]:.0f}, {stat['ci95'][1]:.0f}]"


#: Stream AC(lambda)'s returns, quoted beside ours, not run: Hopper and Walker2d from its paper's figure (Elsayed,
#: Vasan & Mahmood 2024, the -v4 tasks, 2M steps); Ant and HalfCheetah from independent runs of the official code
STREAM_AC_PUBLISHED = {"Hopper-v5": "2173 (2M)", "Walker2d-v5": "4335 (2M)", "HalfCheetah-v5": "≈ 2750 (1M)",
                       "Ant-v5": "≈ 4200 (2M)"}  # fmt: skip


def headline_rows(table: dict[str, dict[str, Any]]) -> list[str]:
    """The README's MuJoCo table from a report's ``table``: per env (in :data:`ENVS` order) its budget, I2NAC's
    seeds, final evaluation and mean return of the last 10 % of training episodes (the measure Stream AC(lambda)'s
    figure reports) with their intervals, INAC's final evaluation (same settings), and Stream AC(lambda)'s
    published number."""
    lines = [
        "| env | steps | seeds | I2NAC, final evaluation | I2NAC, last 10 % of training | INAC (β = 0), same settings "
        "| Stream AC(λ), training, quoted |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for env_id in ENVS:
        rows = table.get(env_id, {})
        if "i2nac" not in rows:
            continue
        ours, inac = rows["i2nac"], rows.get("inac")
        steps = "/".join(f"{x // 1000}k" if x < 1e6 else f"{x / 1e6:g}M" for x in ours["steps"])
        n_inac = len(inac["seeds"]) if inac else 0
        theirs = f"{_fmt(inac['final_eval'])} ({n_inac} seed{'s' if n_inac != 1 else ''})" if inac else "—"
        cells = [env_id, steps, str(len(ours["seeds"])), _fmt(ours["final_eval"]), _fmt(ours["last_10pct_training"]),
                 theirs, STREAM_AC_PUBLISHED.get(env_id, "—")]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def report(out: Path) -> dict[str, Any]:
    table: dict[str, dict[str, Any]] = {}
    runs_of: dict[str, dict[str, list[dict[str, Any]]]] = {}
    for env_dir in sorted(p for p in out.iterdir() if p.is_dir()):
        for folder in sorted(p for p in env_dir.iterdir() if p.is_dir()):
            runs = [json.loads(f.read_text()) for f in sorted(folder.glob("seed_*.json"))]
            if runs:
                runs_of.setdefault(env_dir.name, {})[folder.name] = runs
                table.setdefault(env_dir.name, {})[folder.name] = summarise(runs)
    (out / "table.json").write_text(json.dumps(table, indent=2) + "\n")
    lines = ["| env | contender | seeds | steps | final evaluation, mean [95 % CI] | best evaluation | last 10 % of "
             "training episodes | their length | diverged | CPU s per 1M steps |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]  # fmt: skip
    for env_id, contenders in table.items():
        for name, s in contenders.items():
            steps = "/".join(f"{x / 1e6:g}M" for x in s["steps"])
            cells = [env_id, name, str(len(s["seeds"])), steps, _fmt(s["final_eval"]), _fmt(s["best_eval"]),
                     _fmt(s["last_10pct_training"]),
                     _fmt(s["last_10pct_length"]), str(s["diverged"]), f"{s['cpu_s_per_1m_steps']:.0f}"]  # fmt: skip
            lines.append("| " + " | ".join(cells) + " |")
    (out / "table.md").write_text("\n".join(lines) + "\n")
    for env_id, contenders in runs_of.items():
        plot(env_id, contenders, out / f"{env_id}.png")
    return table


def plot(env_id: str, contenders: dict[str, list[dict[str, Any]]], path: Path) -> None:
    """Every contender's evaluations against env steps: the mean over seeds, the seeds' range shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for name, runs in contenders.items():
        grid = sorted({p["steps"] for r in runs for p in r["evaluations"]})
        rows = [[_at(r, s) for s in grid] for r in runs]
        values = np.array(rows, dtype=float)
        mean = np.nanmean(values, axis=0)
        (line,) = ax.plot(grid, mean, label=f"{name} ({len(runs)} seeds, {sum(r['diverged'] for r in runs)} diverged)")
        if len(runs) > 1:
            ax.fill_between(grid, np.nanmin(values, axis=0), np.nanmax(values, axis=0), color=line.get_color(),
                            alpha=0.2)  # fmt: skip
    ax.set(xlabel="env steps", ylabel=f"deterministic evaluation return ({EVAL_EPISODES} episodes)", title=env_id)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _at(run: dict[str, Any], steps: int) -> float:
    """A run's evaluation at ``steps`` (nan where the run has none there: it ended or diverged before)."""
    for p in run["evaluations"]:
        if p["steps"] == steps:
            return p["mean"]
    return math.nan


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", nargs="+", choices=ENVS, default=[])
    parser.add_argument("--contenders", nargs="+", choices=CONTENDERS, default=["i2nac"])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(10)))
    parser.add_argument("--steps", type=int, default=None, help="env steps per run (default: the zoo entry's)")
    parser.add_argument("--eval-every", type=int, default=EVAL_EVERY)
    parser.add_argument("--quick", action="store_true", help=f"one seed, {QUICK_STEPS} steps, then the report")
    parser.add_argument("--out", type=Path, default=Path("docs/bench/mujoco"))
    parser.add_argument("--report", action="store_true", help="summarise the runs in --out (after any runs)")
    parser.add_argument(
        "--set",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="override the zoo entry's hyperparameters (one contender; name the row with --label)",
    )
    parser.add_argument("--label", default=None, help="the row's folder name (default: the contender's)")
    args = parser.parse_args(argv)
    try:
        overrides = parse_overrides(args.set)
    except ValueError as err:
        parser.error(str(err))
    if (overrides or args.label) and len(args.contenders) != 1:
        parser.error("--set and --label take one contender")
    if args.quick:
        args.seeds, args.steps, args.report = args.seeds[:1], args.steps or QUICK_STEPS, True
        args.envs = args.envs or ["InvertedPendulum-v5", "Hopper-v5"]
    if not args.envs and not args.report:
        parser.error("give --envs to run, or --report")
    if args.steps is not None and args.steps <= 0:
        parser.error(f"--steps must be a positive number of env steps, got {args.steps}")
    torch.set_num_threads(1)
    for seed in args.seeds:
        for env_id in args.envs:
            for name in args.contenders:
                path = args.out / env_id / (args.label or name) / f"seed_{seed}.json"
                if path.exists():
                    print(f"[mujoco] {env_id} {name} seed {seed}: done before ({path})", file=sys.stderr, flush=True)
                    continue
                print(f"[mujoco] {env_id} {name} seed {seed} ...", file=sys.stderr, flush=True)
                result = run_one(name, env_id, seed, args.steps, args.eval_every, overrides)
                result["machine"] = machine()
                result["date"], result["commit"] = time.strftime("%Y-%m-%d"), commit()
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_suffix(".tmp")
                tmp.write_text(json.dumps(result, default=str) + "\n")  # compact: thousands of episodes
                tmp.replace(path)
                last = result["evaluations"][-1]["mean"] if result["evaluations"] else math.nan
                print(f"[mujoco] {env_id} {name} seed {seed}: final eval {last:.1f}, diverged={result['diverged']}, "
                      f"cpu {result['train_cpu_s']:.0f} s", file=sys.stderr, flush=True)  # fmt: skip
    if args.report and args.out.is_dir():
        print(json.dumps(report(args.out), indent=2))


if __name__ == "__main__":
    main()
