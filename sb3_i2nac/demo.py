"""``make demo``: train I2NAC on the paper's pendulum, save, evaluate and plot the learning curve.

Run as ``python -m sb3_i2nac.demo [--timesteps N] [--out DIR] [--seed S]``. Writes, under ``--out``:
the model (``i2nac_pendulum.zip``), the Monitor episode log (``monitor.csv``), the learning curve
(``learning_curve.png``), the evaluation (``evaluation.json``) and TensorBoard logs (``tensorboard/``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

#: training budget of the demo, in env steps (1000-step episodes; the first 100 are warm-up)
DEMO_TIMESTEPS = 500_000


def plot_learning_curve(monitor_csv: Path, png: Path, warmup_episodes: int, window: int = 20) -> None:
    """Average reward per step of each training episode, with a moving average, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from stable_baselines3.common.monitor import load_results

    df = load_results(str(monitor_csv.parent))
    per_step = (df["r"] / df["l"]).to_numpy()
    episodes = np.arange(1, len(per_step) + 1)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(episodes, per_step, lw=0.6, alpha=0.4, label="episode")
    if len(per_step) >= window:
        smooth = np.convolve(per_step, np.ones(window) / window, mode="valid")
        ax.plot(episodes[window - 1 :], smooth, lw=2, label=f"moving average ({window})")
    ax.axvline(warmup_episodes, color="gray", ls="--", lw=1, label="end of warm-up")
    ax.set_xlabel("episode")
    ax.set_ylabel("average reward per step")
    ax.set_title("I2NAC on PendulumSwingUp-v0")
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> dict:
    import torch as th
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy

    from sb3_i2nac import I2NAC

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=DEMO_TIMESTEPS)
    parser.add_argument("--out", type=Path, default=Path("outputs/demo"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-episodes", type=int, default=10)
    args = parser.parse_args(argv)
    th.set_num_threads(1)

    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    env = make_vec_env("PendulumSwingUp-v0", n_envs=1, seed=args.seed, monitor_dir=str(out))
    model = I2NAC("MlpPolicy", env, tensorboard_log=str(out / "tensorboard"), verbose=1, seed=args.seed)
    start = time.time()
    model.learn(args.timesteps, progress_bar=True, log_interval=10)  # a log table every 10 episodes
    train_s = time.time() - start
    model_path = out / "i2nac_pendulum.zip"
    model.save(model_path)

    loaded = I2NAC.load(model_path)
    eval_env = make_vec_env("PendulumSwingUp-v0", n_envs=1, seed=args.seed + 1000)
    mean_return, std_return = evaluate_policy(loaded, eval_env, n_eval_episodes=args.eval_episodes, deterministic=True)
    episode_len = eval_env.get_attr("spec")[0].max_episode_steps
    png = out / "learning_curve.png"
    plot_learning_curve(out / "monitor.csv", png, model.warmup_episodes)

    result = {
        "timesteps": model.num_timesteps,
        "episodes": model.episodes_completed,
        "train_seconds": round(train_s, 1),
        "steps_per_second": round(model.num_timesteps / train_s),
        "eval_episodes": args.eval_episodes,
        "eval_mean_return": float(mean_return),
        "eval_std_return": float(std_return),
        "eval_avg_reward_per_step": float(mean_return) / episode_len,
    }
    (out / "evaluation.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    print(f"model:           {model_path}")
    print(f"learning curve:  {png}")
    print(f"evaluation:      {out / 'evaluation.json'}")
    print(f"episode log:     {out / 'monitor.csv'}")
    print(f"TensorBoard:     tensorboard --logdir {out / 'tensorboard'}")
    return result


if __name__ == "__main__":
    main()
