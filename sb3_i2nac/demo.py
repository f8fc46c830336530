"""``make demo``: many I2NAC learners at once, the best one as an SB3 model, and a picture of it balancing.

Run as ``python -m sb3_i2nac.demo [--learners 32] [--episodes 2000] [--out DIR] [--seed S]``:

1. the population engine trains ``--learners`` I2NAC learners on the paper's pendulum with the recommended
   setting (:data:`RECOMMENDED`) for ``--episodes`` episodes (the first 100 without policy updates), one
   compiled kernel call per episode, with a progress bar;
2. ``learning_curves.png``: every learner's curve, their mean and spread (runs are bimodal: some learn to
   swing up and balance, others settle into spinning, and the figure shows both);
3. the best learner (highest mean reward over the last 10 % of episodes) becomes an ordinary SB3 model
   (:meth:`~sb3_i2nac.sweep.engine.Population.to_model`), saved as ``i2nac_pendulum.zip``: ``I2NAC.load``,
   ``predict`` and ``learn(..., reset_num_timesteps=False)`` take it;
4. the loaded model is evaluated (10 deterministic episodes, ``evaluation.json``) and filmed from the hanging
   position (``swing_up.gif``, from ``render_mode="rgb_array"``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

#: the library's recommended setting for swinging up and balancing the paper's pendulum: I2NAC with the implicit
#: TD(lambda) critic, beta = alpha, and a policy step that grows — alpha_theta ramps linearly from 2e-5 at the
#: start to 4x that (8e-5) at the end of the run (``alpha_theta_growth``; through SB3 ``learning_rate=Ramp(2e-5,
#: 8e-5)`` over ``learn(total_timesteps)``); the rest of the paper's settings, 100 warm-up episodes. Chosen from
#: two ramp grids of 10 runs per set and 3000 episodes (docs/results/swingup_ramp_r10_e3000: its 3x3x3
#: neighbourhood pools 103 of 120 runs whose training reward reaches 0.8, 86 %, in the best group of 84-87 %; the
#: set itself 10 of 10, median episode 1750, no run diverged), against 73-75 % for the best neighbourhoods of the
#: constant step over three grids. Before the ramp (until 2026-12-18) it was alpha = beta = alpha_v = 2e-3,
#: alpha_theta = 2e-5 constant (benchmarks/race.py's CONSTANT_STEP). The race (docs/bench/race/) times it
#: against PPO.
RECOMMENDED: dict[str, Any] = {
    "alpha": 1e-3,
    "alpha_v": 5e-3,
    "alpha_theta": 2e-5,
    "alpha_theta_growth": 4.0,
    "beta": 1e-3,
    "critic": "implicit",
}
#: a learner counts as swinging up and balancing when its final reward per step reaches this
BALANCING = 0.8


def smooth(curve: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average that keeps every point (the first ones average what exists so far)."""
    sums = np.cumsum(np.insert(curve, 0, 0.0))
    counts = np.minimum(np.arange(1, len(curve) + 1), window)
    return (sums[1:] - sums[np.maximum(np.arange(1, len(curve) + 1) - window, 0)]) / counts


def plot_curves(rewards: np.ndarray, png: Path, warmup_episodes: int, best: int) -> None:
    """Every learner's average reward per episode (smoothed over 20 episodes), their mean and 10-90 % band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    episodes = np.arange(1, rewards.shape[1] + 1)
    curves = np.array([smooth(r, 20) for r in rewards])
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for i, curve in enumerate(curves):
        ax.plot(episodes, curve, lw=0.6, alpha=0.35, color="tab:blue" if i != best else "tab:red")
    ax.fill_between(episodes, *np.nanpercentile(curves, [10, 90], axis=0), color="tab:blue", alpha=0.15,
                    label="10-90 % of learners")  # fmt: skip
    ax.plot(episodes, np.nanmean(curves, axis=0), lw=2.2, color="navy", label=f"mean of {len(curves)} learners")
    ax.plot(episodes, curves[best], lw=1.6, color="tab:red", label="best learner (exported)")
    ax.axvline(warmup_episodes, color="gray", ls="--", lw=1, label="end of warm-up")
    ax.axhline(BALANCING, color="green", ls=":", lw=1, label=f"{BALANCING}: swing up and balance")
    ax.set_xlabel("episode")
    ax.set_ylabel("average reward per step (20-episode mean)")
    ax.set_title("I2NAC on PendulumSwingUp-v0: every learner")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def film(model: Any, gif: Path, seconds: float = 12.0, every: int = 2) -> float:
    """An episode of the deterministic policy from the hanging position, as an animated GIF; returns its average
    reward per step."""
    import gymnasium as gym
    from PIL import Image

    from envs import ENV_ID

    env = gym.make(ENV_ID, render_mode="rgb_array")
    obs, _ = env.reset(seed=0, options={"state": (np.pi, 0.0)})
    steps = int(seconds * env.metadata["render_fps"])
    frames, total = [], 0.0
    for t in range(steps):
        if t % every == 0:
            frames.append(Image.fromarray(env.render()))
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, _, _, _ = env.step(action)
        total += float(reward)
    env.close()
    duration_ms = int(1000 * every / env.metadata["render_fps"])
    frames[0].save(gif, save_all=True, append_images=frames[1:], duration=duration_ms, loop=0)
    return total / steps


def main(argv: list[str] | None = None) -> dict:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy
    from tqdm import tqdm

    from sb3_i2nac import I2NAC
    from sb3_i2nac.sweep.engine import LearnerSpec, Population

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--learners", type=int, default=32, help="learners trained at once (seeds)")
    parser.add_argument("--episodes", type=int, default=3000, help="episodes of 1000 steps per learner")
    parser.add_argument("--warmup-episodes", type=int, default=100, help="episodes before the first policy update")
    parser.add_argument("--out", type=Path, default=Path("outputs/demo"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-episodes", type=int, default=10)
    args = parser.parse_args(argv)
    if args.learners < 1 or args.episodes < 1 or args.warmup_episodes < 0 or args.eval_episodes < 1:
        parser.error("--learners, --episodes and --eval-episodes must be >= 1, --warmup-episodes >= 0")
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)

    k, rec = args.learners, RECOMMENDED
    growth = rec.get("alpha_theta_growth", 1.0)  # the ramp runs over this demo's episodes
    spec = LearnerSpec(
        warmup_episodes=args.warmup_episodes,
        alpha_theta_growth=growth,
        growth_episodes=args.episodes if growth != 1 else 0,
    )
    population = Population(
        [rec["alpha"]] * k, [rec["alpha_v"]] * k, [rec["alpha_theta"]] * k, [rec["beta"]] * k, spec,
        seed=args.seed, critic=rec["critic"],
    )  # fmt: skip
    print(f"training {k} I2NAC learners x {args.episodes} episodes ({k * args.episodes * 1000:.3g} steps): {rec}")
    rewards = np.full((k, args.episodes), np.nan)
    start = time.time()
    with tqdm(total=args.episodes, unit=" episodes", desc="population") as bar:
        for episode in range(args.episodes):
            rewards[:, episode] = population.run_episode()
            bar.update(1)
            bar.set_postfix(mean=f"{np.nanmean(rewards[:, episode]):.3f}", refresh=False)
    train_s = time.time() - start
    tail = max(1, args.episodes // 10)
    finals = np.nanmean(rewards[:, -tail:], axis=1)
    diverged = int((~population.active).sum())
    best = int(np.nanargmax(np.where(population.active, finals, -np.inf)))

    png = out / "learning_curves.png"
    plot_curves(rewards, png, spec.warmup_episodes, best)
    np.save(out / "rewards.npy", rewards)
    model_path = out / "i2nac_pendulum.zip"
    population.to_model(best).save(model_path)

    loaded = I2NAC.load(model_path)
    eval_env = make_vec_env("PendulumSwingUp-v0", n_envs=1, seed=args.seed + 1000)
    mean_return, std_return = evaluate_policy(loaded, eval_env, n_eval_episodes=args.eval_episodes, deterministic=True)
    episode_len = eval_env.get_attr("spec")[0].max_episode_steps
    gif = out / "swing_up.gif"
    filmed = film(loaded, gif)

    result = {
        "setting": rec,
        "learners": k,
        "episodes": args.episodes,
        "warmup_episodes": spec.warmup_episodes,
        "train_seconds": round(train_s, 1),
        "learner_steps_per_second": round(k * args.episodes * spec.episode_steps / train_s),
        "diverged_learners": diverged,
        "final_reward_per_step": {  # mean over the last 10 % of episodes, per learner
            "mean": float(np.nanmean(finals)),
            "min": float(np.nanmin(finals)),
            "max": float(np.nanmax(finals)),
            f"learners_at_or_above_{BALANCING}": int(np.sum(finals >= BALANCING)),
        },
        "best_learner": best,
        "best_final_reward_per_step": float(finals[best]),
        "eval_episodes": args.eval_episodes,
        "eval_avg_reward_per_step": float(mean_return) / episode_len,
        "eval_std_return": float(std_return),
        "filmed_avg_reward_per_step_from_hanging": filmed,
    }
    (out / "evaluation.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    print(f"learning curves: {png}")
    print(f"best learner:    {model_path}  (I2NAC.load; learn(..., reset_num_timesteps=False) continues it)")
    print(f"animation:       {gif}")
    print(f"evaluation:      {out / 'evaluation.json'}")
    print(f"all rewards:     {out / 'rewards.npy'}  (learners x episodes)")
    return result


if __name__ == "__main__":
    main()
