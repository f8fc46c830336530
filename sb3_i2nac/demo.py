"""``make demo``: many I2NAC learners at once, the best one as an SB3 model, and a picture of it balancing.

Run as ``python -m sb3_i2nac.demo [--learners 32] [--episodes 3000] [--out DIR] [--seed S]`` (the defaults):

1. the population engine trains ``--learners`` I2NAC learners on the paper's pendulum with the recommended
   setting (:data:`RECOMMENDED`) for ``--episodes`` episodes (the first ``--warmup-episodes``, 100, without
   policy updates: fewer episodes than that warn that the policy is never updated), one compiled kernel call
   per episode, with a progress bar; the first episode runs before the bar, since on a machine whose cache has
   no compiled engine yet it compiles the kernels first (about 40 s, said before it starts; benchmarks/README.md);
2. ``learning_curves.png``: every learner's curve, their mean and spread (runs are bimodal: some learn to
   swing up and balance, others settle into spinning, and the figure shows both);
3. the best learner (highest mean reward over the last 10 % of episodes) becomes an ordinary SB3 model
   (:func:`sb3_i2nac.convert.to_model`), saved as ``i2nac_pendulum.zip``: ``I2NAC.load``,
   ``predict`` and ``learn(..., reset_num_timesteps=False)`` take it;
4. the loaded model is evaluated (10 deterministic episodes, ``evaluation.json``) and filmed from the hanging
   position (``swing_up.gif``, from ``render_mode="rgb_array"``), each frame captioned with the setting, the
   learners and episodes it was chosen from, the time and the reward of that step.
"""

from __future__ import annotations

import argparse
import json
import sys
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
#: what the demo prints before the engine's first episode when numba's cache has no compiled engine kernel
COMPILING = "compiling the kernels (once per machine and version of the code, about 40 s) ..."
#: the GIF's caption: a white band of this many pixels under each frame, one line of text per 13 pixels
CAPTION_LINE_PX = 13


def kernels_cached() -> bool:
    """Whether numba's on-disk cache holds the engine's kernel for this version of the code (its first call then
    loads it in a fraction of a second instead of compiling for about 40 s); False when it cannot tell."""
    try:
        from sb3_i2nac.sweep.engine_kernels import population_run

        return bool(population_run._cache._cache_file._load_index())  # {} unless saved from these very sources
    except Exception:  # numba's cache internals: unknown layout, unreadable index
        return False


def warmup_warning(episodes: int, warmup_episodes: int) -> str | None:
    """The warning for a run too short to update the policy (``None`` if it updates it at least once)."""
    if episodes > warmup_episodes:
        return None
    return (
        f"warning: --episodes {episodes} is not more than --warmup-episodes {warmup_episodes}: the policy is "
        "never updated (warm-up episodes only estimate w and the critic), so every learner keeps its initial policy"
    )


def caption_lines(header: list[str], step: int, fps: int, reward: float) -> list[str]:
    """A GIF frame's caption: the header lines, then the time of ``step`` and the reward of that step."""
    return [*header, f"t = {step / fps:4.1f} s   reward {reward:+.2f} (1 = upright, still)"]


def captioned(frame: np.ndarray, lines: list[str]) -> Any:
    """``frame`` (an RGB array) with ``lines`` of black text on a white band under it, as a PIL image."""
    from PIL import Image, ImageDraw, ImageFont

    height, width = frame.shape[:2]
    image = Image.new("RGB", (width, height + CAPTION_LINE_PX * len(lines) + 4), "white")
    image.paste(Image.fromarray(frame), (0, 0))
    draw, font = ImageDraw.Draw(image), ImageFont.load_default()
    for i, line in enumerate(lines):
        draw.text((3, height + 2 + CAPTION_LINE_PX * i), line, fill="black", font=font)
    return image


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


def film(model: Any, gif: Path, seconds: float = 12.0, every: int = 2, header: list[str] | None = None) -> float:
    """An episode of the deterministic policy from the hanging position, as an animated GIF whose frames are
    captioned (:func:`caption_lines`: ``header``, then time and reward); returns its average reward per step."""
    import gymnasium as gym

    from envs import ENV_ID

    env = gym.make(ENV_ID, render_mode="rgb_array")
    obs, _ = env.reset(seed=0, options={"state": (np.pi, 0.0)})
    fps = env.metadata["render_fps"]
    steps = int(seconds * fps)
    frames, total = [], 0.0
    for t in range(steps):
        image = env.render()
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, _, _, _ = env.step(action)
        total += float(reward)
        if t % every == 0:  # the frame of the state at t, with the reward of the step taken from it
            frames.append(captioned(image, caption_lines(header or [], t, fps, float(reward))))
    env.close()
    duration_ms = int(1000 * every / fps)
    frames[0].save(gif, save_all=True, append_images=frames[1:], duration=duration_ms, loop=0)
    return total / steps


def build_parser() -> argparse.ArgumentParser:
    """The demo's command line (its defaults are the ones the module docstring names)."""
    from sb3_i2nac import DEFAULTS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--learners", type=int, default=32, help="learners trained at once (seeds)")
    parser.add_argument("--episodes", type=int, default=3000, help="episodes of 1000 steps per learner")
    warmup = DEFAULTS["warmup_episodes"]
    parser.add_argument("--warmup-episodes", type=int, default=warmup, help="episodes before the first policy update")
    parser.add_argument("--out", type=Path, default=Path("outputs/demo"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-episodes", type=int, default=10)
    return parser


def main(argv: list[str] | None = None) -> dict:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy
    from tqdm import tqdm

    from sb3_i2nac import I2NAC
    from sb3_i2nac.convert import to_model
    from sb3_i2nac.sweep.engine import Population
    from sb3_i2nac.sweep.spec import LearnerSpec

    parser = build_parser()
    args = parser.parse_args(argv)
    if args.learners < 1 or args.episodes < 1 or args.warmup_episodes < 0 or args.eval_episodes < 1:
        parser.error("--learners, --episodes and --eval-episodes must be >= 1, --warmup-episodes >= 0")
    warning = warmup_warning(args.episodes, args.warmup_episodes)
    if warning:
        print(warning, file=sys.stderr)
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
    if not kernels_cached():
        print(COMPILING, flush=True)
    start = time.time()
    rewards[:, 0] = population.run_episode()  # (compiles the engine on a machine that has not yet)
    first_s = time.time() - start
    with tqdm(total=args.episodes, initial=1, unit=" episodes", desc="population") as bar:
        for episode in range(1, args.episodes):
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
    to_model(population, best).save(model_path)

    episodes = f"{args.eval_episodes} deterministic episode{'s' if args.eval_episodes != 1 else ''}"
    print(f"evaluating the best learner ({episodes}) and filming it ...", flush=True)
    loaded = I2NAC.load(model_path)
    eval_env = make_vec_env("PendulumSwingUp-v0", n_envs=1, seed=args.seed + 1000)
    mean_return, std_return = evaluate_policy(loaded, eval_env, n_eval_episodes=args.eval_episodes, deterministic=True)
    episode_len = eval_env.get_attr("spec")[0].max_episode_steps
    gif = out / "swing_up.gif"
    header = ["I2NAC, recommended setting", f"best of {k} learners, {args.episodes} episodes"]
    filmed = film(loaded, gif, header=header)

    result = {
        "setting": rec,
        "learners": k,
        "episodes": args.episodes,
        "warmup_episodes": spec.warmup_episodes,
        "train_seconds": round(train_s, 1),  # the first episode's compilation included, if it compiled
        "first_episode_seconds": round(first_s, 1),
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
