"""The race: how soon does each algorithm swing the pendulum up and balance it, on one core?

For each contender and seed, on ``PendulumSwingUp-v0``: train with one ``model.learn(budget)`` call; every
``eval_every`` env steps a callback pauses the clocks and evaluates the deterministic policy (10 episodes on
its own env, a ``PendulumSwingUpVecEnv`` seeded ``10_000 + seed`` — the scores of ``Monitor(gym.make(ENV_ID))``
seeded alike; score = mean return / 1000, the average reward per step, at most 1).
The run stops at the first evaluation that scores ``>= 0.8`` (*reached*), at the budget, or at a divergence.
Each run records the evaluations, and at the one that reached: the env steps, and the training time on two
clocks, both without the evaluations: the process CPU time (``time.process_time``; one thread: torch and
numba are pinned to one) and the wall time. On an otherwise idle machine both agree; beside other work only
the CPU time stays meaningful.

Contenders (:data:`CONTENDERS`): SB3 PPO with its defaults and with rl-zoo3's tuned ``Pendulum-v1``
hyperparameters, SB3 SAC with rl-zoo3's tuned ``Pendulum-v1`` hyperparameters (read from the installed
rl_zoo3's ``hyperparams/*.yml``: one source of truth), I2NAC with the library's defaults, with the best set
of the 2000-episode I2NAC beta = alpha grid and with the best set of the small-policy-step grid
(``grids/swingup_grid.yml``), both read from their committed ``best_sets.json``, and that last set
trained by the population engine (one learner: the compiled pendulum inside the kernel's loop, no gym env and
no SB3 loop), exported to an SB3 model for each evaluation; the constant-step swing-up setting recommended
until 2026-12-18 (:data:`CONSTANT_STEP`, ``i2nac_constant*``), and the library's recommended swing-up setting
(:data:`sb3_i2nac.demo.RECOMMENDED`, whose policy step ramps over the budget: a :class:`~sb3_i2nac.Ramp` through
SB3, ``alpha_theta_growth`` on the engine), through SB3 and through the engine. ``*_vec``: the same SB3 contender on
:class:`envs.PendulumSwingUpVecEnv` (the same trajectories for a seed as on ``make_vec_env``'s DummyVecEnv, so
the same learning, in less time).

Each (contender, seed) writes ``<out>/<contender>/seed_<k>.json`` when it ends, and an existing file is not run
again: a race split over several invocations resumes. ``--report`` summarises every file present into
``<out>/race.json`` (per contender: the fraction of seeds that reached with a Wilson interval, the medians over
the seeds that reached, and the median over all seeds, which is "not reached" unless more than half reached) and a
figure ``<out>/race.png`` (every seed's evaluations against training CPU seconds).

    python benchmarks/race.py --contenders ppo_default i2nac_default --seeds 0 1 2 --out docs/bench/race
    python benchmarks/race.py --report --out docs/bench/race
"""

from __future__ import annotations

import os

if __name__ == "__main__":  # run as a script: one core per run (set before numba is imported; not when a
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # test imports this file after numba has started its threads)

import argparse
import json
import math
import platform
import statistics
import sys
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

import sb3_i2nac  # registers PendulumSwingUp-v0
from envs import PendulumSwingUpVecEnv
from sb3_i2nac import I2NAC, DivergenceError, Ramp
from sb3_i2nac.config import alpha_theta_schedule
from sb3_i2nac.sweep.stats import wilson_interval

ENV_ID = "PendulumSwingUp-v0"
EPISODE_LENGTH = 1000
TARGET = 0.8
#: the env-step budget of every contender but SAC (whose steps cost ~100x more: 100k, evaluated every 10k)
BUDGET = 3_000_000
EVAL_EPISODES = 10
ROOT = Path(__file__).resolve().parents[1]
GRID_BEST = ROOT / "docs/results/i2nac_beta_alpha_r10_e2000/best_sets.json"
SWINGUP_BEST = ROOT / "docs/results/swingup_r10_e3000/best_sets.json"


def zoo_hyperparams(algo: str, env_id: str = "Pendulum-v1") -> dict[str, Any]:
    """rl-zoo3's tuned hyperparameters for ``env_id`` from the installed package's yml (``!!float`` read)."""
    import rl_zoo3

    path = Path(rl_zoo3.__file__).parent / "hyperparams" / f"{algo}.yml"
    return dict(yaml.load(path.read_text(), Loader=yaml.UnsafeLoader)[env_id])


def i2nac_args(setting: dict[str, Any], **extra: Any) -> dict[str, Any]:
    """A setting in the paper's names (``alpha``, ``alpha_v``, ``alpha_theta``, ``beta``; optionally
    ``alpha_theta_growth``: the policy step ramps from ``alpha_theta`` to that times it over the race's budget,
    :class:`~sb3_i2nac.Ramp`) as I2NAC arguments."""
    return {
        "npg_learning_rate": setting["alpha"],
        "critic_learning_rate": setting["alpha_v"],
        "learning_rate": alpha_theta_schedule(setting["alpha_theta"], setting.get("alpha_theta_growth", 1.0)),
        "beta": setting["beta"],
        **extra,
    }


def best_set(path: Path, group: str, **extra: Any) -> dict[str, Any]:
    """The best set (highest mean final reward of 10 runs) of a committed grid report, as I2NAC arguments."""
    return i2nac_args(json.loads(path.read_text())[group][0], **extra)


def grid_best() -> dict[str, Any]:
    """The best set of the paper's 2000-episode I2NAC beta = alpha grid (TD(lambda) critic)."""
    return best_set(GRID_BEST, "I2NAC beta=alpha")


def swingup_best() -> dict[str, Any]:
    """The best set of the small-policy-step grid (grids/swingup_grid.yml, implicit critic)."""
    return best_set(SWINGUP_BEST, "I2NAC+implicit critic beta=alpha", critic="implicit")


#: the swing-up setting recommended before the ramp (until 2026-12-18; chosen in docs/results/swingup_2_r10_e3000):
#: the race's ``i2nac_constant*`` contenders
CONSTANT_STEP: dict[str, Any] = {
    "alpha": 2e-3,
    "alpha_v": 2e-3,
    "alpha_theta": 2e-5,
    "beta": 2e-3,
    "critic": "implicit",
}


def constant_step() -> dict[str, Any]:
    """:data:`CONSTANT_STEP` as I2NAC arguments."""
    return i2nac_args(CONSTANT_STEP, critic=CONSTANT_STEP["critic"])


def recommended() -> dict[str, Any]:
    """The library's recommended swing-up setting (:data:`sb3_i2nac.demo.RECOMMENDED`), as I2NAC arguments."""
    from sb3_i2nac.demo import RECOMMENDED

    return i2nac_args(RECOMMENDED, critic=RECOMMENDED["critic"])


@dataclass(frozen=True)
class Contender:
    """How to build one contender's model for a seed, its env-step budget and evaluation interval; ``engine``:
    ``make`` builds a one-learner engine population instead of an SB3 model (:func:`run_engine`)."""

    make: Callable[[int], Any]
    budget: int
    eval_every: int
    hyperparameters: Callable[[], Any]
    engine: bool = False


def _engine(seed: int, kwargs: dict[str, Any], budget: int = BUDGET) -> Any:
    """One I2NAC learner of the population engine (the compiled driver with the pendulum inside its loop); a
    :class:`~sb3_i2nac.Ramp` policy step ramps over ``budget`` steps, as SB3's ``learn(budget)`` reads it."""
    from sb3_i2nac.sweep.engine import Population
    from sb3_i2nac.sweep.spec import LearnerSpec

    alpha_theta, spec = kwargs["learning_rate"], LearnerSpec()
    if isinstance(alpha_theta, Ramp):
        growth = alpha_theta.end / alpha_theta.start
        spec = LearnerSpec(alpha_theta_growth=growth, growth_episodes=budget // EPISODE_LENGTH)
        alpha_theta = alpha_theta.start
    return Population(
        [kwargs["npg_learning_rate"]], [kwargs["critic_learning_rate"]], [alpha_theta],
        [kwargs["beta"]], spec, seed=seed, critic=kwargs.get("critic", "td"),
    )  # fmt: skip


def _env(seed: int, n_envs: int = 1, compiled: bool = False) -> Any:
    """The training env: ``make_vec_env``'s DummyVecEnv of Monitor-wrapped gym envs, or (``compiled``) the same
    task as :class:`envs.PendulumSwingUpVecEnv` (identical trajectories for a seed, one compiled call a step)."""
    if compiled:
        return PendulumSwingUpVecEnv(n_envs=n_envs, seed=seed)
    return make_vec_env(ENV_ID, n_envs=n_envs, seed=seed)


def _sb3(algo: str, seed: int, extra: dict[str, Any], compiled: bool = False) -> Any:
    from stable_baselines3 import PPO, SAC

    cls = {"ppo": PPO, "sac": SAC}[algo]
    kwargs = {k: v for k, v in extra.items() if k not in ("n_envs", "n_timesteps", "policy", "callback")}
    env = _env(seed, int(extra.get("n_envs", 1)), compiled)
    return cls("MlpPolicy", env, device="cpu", seed=seed, **kwargs)


def _i2nac(seed: int, kwargs: dict[str, Any], compiled: bool = False) -> Any:
    return I2NAC("MlpPolicy", _env(seed, 1, compiled), device="cpu", seed=seed, **kwargs)


CONTENDERS: dict[str, Contender] = {
    "ppo_default": Contender(lambda s: _sb3("ppo", s, {}), BUDGET, 50_000, lambda: "SB3 PPO defaults"),
    "ppo_zoo": Contender(
        lambda s: _sb3("ppo", s, zoo_hyperparams("ppo")), BUDGET, 50_000, lambda: zoo_hyperparams("ppo")
    ),
    "sac_zoo": Contender(
        lambda s: _sb3("sac", s, zoo_hyperparams("sac")), 100_000, 10_000, lambda: zoo_hyperparams("sac")
    ),
    # the same SAC evaluated every 1k steps: sac_zoo reaches at its first evaluation (10k steps), so its time is
    # only a bound; evaluating does not change the training (deterministic actions, its own env)
    "sac_zoo_1k": Contender(
        lambda s: _sb3("sac", s, zoo_hyperparams("sac")), 100_000, 1_000, lambda: zoo_hyperparams("sac")
    ),
    "i2nac_default": Contender(lambda s: _i2nac(s, {}), BUDGET, 50_000, lambda: "sb3_i2nac.DEFAULTS"),
    "i2nac_grid_best": Contender(lambda s: _i2nac(s, grid_best()), BUDGET, 50_000, grid_best),
    "i2nac_swingup_best": Contender(lambda s: _i2nac(s, swingup_best()), BUDGET, 50_000, swingup_best),
    # the same learner trained by the population engine (K = 1): the env is the compiled pendulum inside the
    # kernel's loop, no gym env, no SB3 loop; evaluated as an SB3 model (Population.to_model) like the others
    "i2nac_swingup_best_engine": Contender(
        lambda s: _engine(s, swingup_best()), BUDGET, 50_000, swingup_best, engine=True
    ),
    # the setting recommended until 2026-12-18 (constant policy step), through SB3, the engine, SB3 on the VecEnv
    "i2nac_constant": Contender(lambda s: _i2nac(s, constant_step()), BUDGET, 50_000, constant_step),
    "i2nac_constant_engine": Contender(
        lambda s: _engine(s, constant_step()), BUDGET, 50_000, constant_step, engine=True
    ),
    # the same through SB3 on envs.PendulumSwingUpVecEnv: the same trajectories as on make_vec_env's env for a
    # seed (so the same learning, evaluation for evaluation), without the DummyVecEnv's per-step Python
    "i2nac_constant_vec": Contender(lambda s: _i2nac(s, constant_step(), compiled=True), BUDGET, 50_000, constant_step),
    # the recommended setting (sb3_i2nac.demo.RECOMMENDED: the policy step ramps over the 3M-step budget)
    "i2nac_recommended_vec": Contender(lambda s: _i2nac(s, recommended(), compiled=True), BUDGET, 50_000, recommended),
    "i2nac_recommended_engine": Contender(
        lambda s: _engine(s, recommended()), BUDGET, 50_000, recommended, engine=True
    ),
    "ppo_default_vec": Contender(
        lambda s: _sb3("ppo", s, {}, compiled=True), BUDGET, 50_000, lambda: "SB3 PPO defaults"
    ),
}


def evaluate(model: Any, eval_env: Any, steps: int, cpu: float, wall: float) -> dict[str, float]:
    """The race's evaluation point: ``EVAL_EPISODES`` deterministic episodes of ``model``, scored as the
    average reward per step, at ``steps`` env steps and the training clocks ``cpu`` / ``wall``."""
    mean_return, _ = evaluate_policy(model, eval_env, n_eval_episodes=EVAL_EPISODES, deterministic=True)
    point = {"steps": int(steps), "cpu_s": cpu, "wall_s": wall, "score": float(mean_return) / EPISODE_LENGTH}
    print(f"[race]   {point}", file=sys.stderr, flush=True)
    return point


class RaceCallback(BaseCallback):
    """Evaluates at every multiple of ``eval_every`` env steps with the clocks paused; stops at ``TARGET``."""

    def __init__(self, eval_env: Any, eval_every: int) -> None:
        super().__init__()
        self.eval_env, self.eval_every = eval_env, eval_every
        self.next_eval = eval_every
        self.paused_cpu = self.paused_wall = 0.0
        self.evaluations: list[dict[str, float]] = []
        self.reached: dict[str, float] | None = None

    def _on_training_start(self) -> None:
        self.cpu0, self.wall0 = time.process_time(), time.perf_counter()

    def clocks(self) -> tuple[float, float]:
        return (time.process_time() - self.cpu0 - self.paused_cpu, time.perf_counter() - self.wall0 - self.paused_wall)

    def _on_step(self) -> bool:
        if self.num_timesteps < self.next_eval:
            return True
        cpu_in, wall_in = time.process_time(), time.perf_counter()
        point = evaluate(self.model, self.eval_env, self.num_timesteps, *self.clocks())
        self.paused_cpu += time.process_time() - cpu_in
        self.paused_wall += time.perf_counter() - wall_in
        self.evaluations.append(point)
        while self.next_eval <= self.num_timesteps:
            self.next_eval += self.eval_every
        if point["score"] >= TARGET:
            self.reached = point
            return False
        return True


def run_engine(contender: Contender, seed: int, eval_env: Any) -> dict[str, Any]:
    """Train a one-learner engine population episode by episode, evaluating its SB3 export every
    ``eval_every`` steps with the clocks paused (the same evaluation as the SB3 contenders)."""
    population = contender.make(seed)
    steps_per_episode = population.spec.episode_steps
    cpu = wall = 0.0
    evaluations, reached, diverged, steps = [], None, False, 0
    while steps < contender.budget and reached is None:
        cpu_in, wall_in = time.process_time(), time.perf_counter()
        for _ in range(max(1, contender.eval_every // steps_per_episode)):
            population.run_episode()
            steps += steps_per_episode
        cpu += time.process_time() - cpu_in
        wall += time.perf_counter() - wall_in
        if not population.active[0]:
            diverged = True
            break
        point = evaluate(population.to_model(0), eval_env, steps, cpu, wall)
        evaluations.append(point)
        if point["score"] >= TARGET:
            reached = point
    return {"diverged": diverged, "reached": reached is not None, "at": reached, "steps_done": steps,
            "train_cpu_s": cpu, "train_wall_s": wall, "evaluations": evaluations}  # fmt: skip


def warm_up(contender: Contender, seed: int) -> None:
    """Load (on a fresh machine: compile) the compiled kernels before any clock starts: a throwaway I2NAC
    model's first rollout, or a throwaway population's first episode. Loading happens once per process, not
    once per learning run, so it is not part of a contender's time (PPO and SAC have nothing to compile)."""
    if contender.engine:
        contender.make(seed).run_episode()
        return
    model = contender.make(seed)
    if isinstance(model, I2NAC):
        model.learn(10)


def _jsonable(value: Any) -> Any:
    """A seed file's hyperparameters as JSON: a :class:`~sb3_i2nac.Ramp` as ``{"ramp": [start, end]}``."""
    if isinstance(value, Ramp):
        return {"ramp": [value.start, value.end]}
    raise TypeError(f"not JSON serialisable: {value!r}")


def run_one(name: str, seed: int) -> dict[str, Any]:
    contender = CONTENDERS[name]
    warm_up(contender, seed)  # before the seed is set: the run itself is as without it
    torch.manual_seed(seed)
    # the evaluation env: scores as on Monitor(gym.make(ENV_ID)).reset(seed=10_000 + seed), which the
    # race's first runs (2026-12-17) used (tests/test_vec.py checks the equality), in a quarter of the time
    eval_env = PendulumSwingUpVecEnv(n_envs=1, seed=10_000 + seed)
    eval_env.reset()
    if contender.engine:
        result = {"contender": name, "seed": seed, "budget": contender.budget, "eval_every": contender.eval_every}
        result.update(run_engine(contender, seed, eval_env), hyperparameters=contender.hyperparameters())
        return result
    model = contender.make(seed)
    callback = RaceCallback(eval_env, contender.eval_every)
    result: dict[str, Any] = {"contender": name, "seed": seed, "budget": contender.budget,
                              "eval_every": contender.eval_every, "diverged": False}  # fmt: skip
    try:
        model.learn(contender.budget, callback=callback)
    except DivergenceError as err:
        result.update(diverged=True, message=str(err))
    except Exception as err:  # noqa: BLE001  (one run's crash is recorded, not fatal)
        result.update(error=f"{type(err).__name__}: {err}", traceback=traceback.format_exc())
    cpu, wall = callback.clocks()
    result.update(
        reached=callback.reached is not None,
        at=callback.reached,
        steps_done=int(model.num_timesteps),
        train_cpu_s=cpu,
        train_wall_s=wall,
        evaluations=callback.evaluations,
        hyperparameters=contender.hyperparameters(),
    )
    return result


def _median(values: list[float]) -> float | None:
    return statistics.median(values) if values else None


def summarise(runs: list[dict[str, Any]]) -> dict[str, Any]:
    n, reached = len(runs), [r for r in runs if r["reached"]]
    low, high = wilson_interval(len(reached), n)

    def median_all(key: str) -> float | None:
        # "not reached" counts as +infinity: the median over all seeds exists only if more than half reached
        values = sorted(r["at"][key] if r["reached"] else math.inf for r in runs)
        mid = statistics.median(values) if values else math.inf
        return None if math.isinf(mid) else mid

    return {
        "seeds": sorted(r["seed"] for r in runs),
        "reached": len(reached),
        "fraction": len(reached) / n,
        "fraction_95ci": [low, high],
        "diverged": sum(r["diverged"] for r in runs),
        "errors": sum("error" in r for r in runs),
        "median_of_reached": {k: _median([r["at"][k] for r in reached]) for k in ("steps", "cpu_s", "wall_s")},
        "median_of_all": {k: median_all(k) for k in ("steps", "cpu_s", "wall_s")},
        "budget": runs[0]["budget"],
        "eval_every": runs[0]["eval_every"],
        "hyperparameters": runs[0]["hyperparameters"],
    }


def report(out: Path) -> dict[str, Any]:
    contenders: dict[str, Any] = {}
    runs_of: dict[str, list[dict[str, Any]]] = {}
    for folder in sorted(p for p in out.iterdir() if p.is_dir()):
        runs = [json.loads(f.read_text()) for f in sorted(folder.glob("seed_*.json"))]
        if runs:
            runs_of[folder.name] = runs
            contenders[folder.name] = summarise(runs)
    result = {"benchmark": "race", "env": ENV_ID, "target": TARGET, "eval_episodes": EVAL_EPISODES,
              "contenders": contenders}  # fmt: skip
    (out / "race.json").write_text(json.dumps(result, indent=2) + "\n")
    plot(runs_of, out / "race.png")
    return result


def plot(runs_of: dict[str, list[dict[str, Any]]], path: Path) -> None:
    """Left: every seed's evaluations against training CPU seconds (a dot where it reached, x where it
    diverged). Right: each contender's seeds on one row at the CPU seconds they reached (a bar at the median
    over all seeds where more than half reached), the unreached seeds as open circles at the seconds they
    trained for; contenders sorted by that median, fastest on top."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("tab20")
    colour = {name: cmap(i % 20) for i, name in enumerate(runs_of)}
    fig, (ax, strip) = plt.subplots(1, 2, figsize=(15, 6), gridspec_kw={"width_ratios": [3, 2]})
    for name, runs in runs_of.items():
        for j, run in enumerate(runs):
            ev = run["evaluations"]
            if not ev:
                continue
            label = f"{name} ({sum(r['reached'] for r in runs)}/{len(runs)} reached)" if j == 0 else None
            ax.plot([p["cpu_s"] for p in ev], [p["score"] for p in ev], color=colour[name], alpha=0.5, lw=1,
                    label=label)  # fmt: skip
            if run["reached"]:
                ax.plot(run["at"]["cpu_s"], run["at"]["score"], "o", color=colour[name], ms=4)
            elif run["diverged"]:
                ax.plot(ev[-1]["cpu_s"], ev[-1]["score"], "x", color=colour[name], ms=6)
    ax.axhline(TARGET, color="k", ls="--", lw=0.8)
    ax.set(xscale="log", xlabel="training CPU seconds (one core; evaluations excluded)",
           ylabel=f"deterministic evaluation, average reward per step ({EVAL_EPISODES} episodes)",
           title=f"{ENV_ID}: time to reach {TARGET} (dot: reached; x: diverged)")  # fmt: skip
    ax.legend(fontsize=7, loc="lower right")

    def median_all(runs: list[dict[str, Any]]) -> float:
        return statistics.median(r["at"]["cpu_s"] if r["reached"] else math.inf for r in runs)

    order = sorted(runs_of, key=lambda n: (median_all(runs_of[n]), n), reverse=True)
    for row, name in enumerate(order):
        runs = runs_of[name]
        hit = [r["at"]["cpu_s"] for r in runs if r["reached"]]
        missed = [r["train_cpu_s"] for r in runs if not r["reached"]]
        strip.plot(hit, [row] * len(hit), "o", color=colour[name], ms=5, alpha=0.8)
        strip.plot(missed, [row] * len(missed), "o", mfc="none", color=colour[name], ms=5, alpha=0.8)
        if not math.isinf(median_all(runs)):
            strip.plot([median_all(runs)] * 2, [row - 0.35, row + 0.35], color="k", lw=2)
    strip.set_yticks(range(len(order)), [f"{n} ({sum(r['reached'] for r in runs_of[n])}/{len(runs_of[n])})"
                                         for n in order], fontsize=8)  # fmt: skip
    strip.set(xscale="log", xlabel="training CPU s to reach 0.8 (open: not reached; at the s trained)",
              title="per seed; bar: median over all seeds")  # fmt: skip
    strip.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def machine() -> dict[str, Any]:
    """What a seed file records of the machine. A seed's run repeats exactly on the same day (``ppo_zoo`` seed
    3 twice on 2026-12-19: the same evaluations) but not always across days, which may run on other hosts
    (``ppo_zoo`` seed 0: unreached in 3 M steps on 2026-12-18, reached at 50k on 2026-12-19). The likely cause,
    not proven: torch picks its float kernels by the CPU (``torch_cpu_capability``), and a last-bit difference
    grows into another run."""
    import stable_baselines3

    cpu = ""
    if Path("/proc/cpuinfo").exists():
        names = [line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                 if line.startswith("model name")]  # fmt: skip
        cpu = names[0] if names else ""
    return {"processor": platform.processor(), "cpu": cpu, "cpu_count": os.cpu_count(),
            "torch": torch.__version__, "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
            "numpy": np.__version__, "stable_baselines3": stable_baselines3.__version__,
            "sb3_i2nac": sb3_i2nac.__version__}  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--contenders", nargs="+", choices=sorted(CONTENDERS), default=[])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(10)))
    parser.add_argument("--out", type=Path, default=Path("docs/bench/race"))
    parser.add_argument("--report", action="store_true", help="summarise the runs in --out (after any runs)")
    args = parser.parse_args(argv)
    if not args.contenders and not args.report:
        parser.error("give --contenders to run, or --report")
    torch.set_num_threads(1)
    for seed in args.seeds:  # interleaved (seed 0 of every contender, then seed 1, ...): drifts of the
        for name in args.contenders:  # machine's speed fall on all contenders alike
            path = args.out / name / f"seed_{seed}.json"
            if path.exists():
                print(f"[race] {name} seed {seed}: done before ({path})", file=sys.stderr, flush=True)
                continue
            print(f"[race] {name} seed {seed} ...", file=sys.stderr, flush=True)
            result = run_one(name, seed)
            result["machine"] = machine()
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(".tmp")
            tmp.write_text(json.dumps(result, indent=2, default=_jsonable) + "\n")
            tmp.replace(path)
            print(f"[race] {name} seed {seed}: reached={result['reached']} at={result['at']} "
                  f"cpu={result['train_cpu_s']:.0f} s", file=sys.stderr, flush=True)  # fmt: skip
    if args.report:
        print(json.dumps(report(args.out), indent=2))


if __name__ == "__main__":
    main()
