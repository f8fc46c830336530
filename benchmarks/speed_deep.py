"""Speed at depth: the per-step learner with deep networks on a MuJoCo task, split into its parts.

For ``--env`` (default Hopper-v5) and each width in ``--widths`` (2 hidden layers of that many units for the
policy and for the critic network, the deep setting of ``zoo_configs/i2nac.yml``), in one process:

- ``env_loop``: the env's own ceiling — SB3's ``DummyVecEnv`` + ``Monitor`` stepped with zero actions, the
  same vectorised-env calls ``I2NAC.learn`` makes, nothing learned;
- ``learner``: the learner alone — the SB3 driver's two compiled calls per step (``sb3_act``: sample and psi;
  ``sb3_update``: normalisers, critic network, traces, NPG estimate, policy step) on observations recorded
  from the env, no env in the loop: microseconds per step;
- ``i2nac``: ``I2NAC.learn`` end to end (env + SB3's loop + learner): steps per second.

Ratios are within the process (same machine state): ``i2nac / env_loop`` is the share of the env's ceiling
I2NAC keeps. Times are CPU seconds of this process (``time.process_time``). Not a test: prints JSON.

    python benchmarks/speed_deep.py [--env Hopper-v5] [--widths 64 128 256] [--steps 20000]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_i2nac import I2NAC
from sb3_i2nac import i2nac_kernels as D


def deep_model(env_id: str, width: int, seed: int = 0) -> I2NAC:
    """I2NAC with the deep options (two hidden layers of ``width`` for the policy and the critic network)."""
    return I2NAC(
        "MlpPolicy",
        env_id,
        seed=seed,
        gamma=0.99,
        warmup_episodes=0,
        critic="obgd",
        critic_learning_rate=1.0,
        scale_rewards=True,
        policy_kwargs={
            "net_arch": {"pi": [width, width], "vf": [width, width]},
            "activation_fn": "tanh",
            "normalize_input": True,
            "critic_features": "observation",
        },
    )


def time_env_loop(env_id: str, steps: int) -> float:
    """CPU seconds of ``steps`` zero-action steps of SB3's vectorised env (resets included)."""
    env = DummyVecEnv([lambda: Monitor(gym.make(env_id))])
    env.seed(0)
    env.reset()
    action = np.zeros((1, *env.action_space.shape), dtype=np.float32)
    start = time.process_time()
    for _ in range(steps):
        env.step(action)
    return time.process_time() - start


def time_learner(model: I2NAC, observations: np.ndarray) -> float:
    """CPU seconds of one ``sb3_act`` + ``sb3_update`` per recorded observation (the learner alone)."""
    buf = model._buffers(1)
    args = model._update_args(buf, float(model.learning_rate))
    starts = np.zeros(1, dtype=bool)
    rewards = np.ones(1)
    key = np.uint64(model.noise_key)
    start = time.process_time()
    for t in range(observations.shape[0] - 1):
        obs, nxt = observations[t : t + 1], observations[t + 1 : t + 2]
        D.sb3_act(buf.theta, obs, key, t, *buf.act_records)
        code = D.sb3_update(obs, nxt, nxt, rewards, buf.nonterminal, starts, buf.psi, True, *args)
        if code != -1:
            raise RuntimeError(f"the learner refused a step (code {code})")
    return time.process_time() - start


def time_learner_paths(model: I2NAC, steps: int) -> dict[str, float]:
    """Microseconds per call of the learner step alone at this model's sizes, by its two paths: the in-place
    one for a single row (``learner_step_one``, what ``learner_step`` runs whenever its bounds allow) and the
    general one (``learner_step_rows``: scratch copies, norms tested before kept), interleaved in blocks of
    ``steps // 10``, on the same inputs and random vectors (seed 0)."""
    from sb3_i2nac.kernels.learner import LearnerState, learner_step_one, learner_step_rows

    rng = np.random.default_rng(0)
    n_p, n_f = model.policy.num_params, model.policy.num_critic_params
    settings = model._update_args(model._buffers(1), float(model.learning_rate))[1]  # the LearnerSettings

    def state() -> LearnerState:
        return LearnerState(rng.normal(size=n_p) * 0.1, np.zeros(n_p), rng.normal(size=n_f) * 0.1,
                            np.zeros((1, n_p)), np.zeros((1, n_f)), np.zeros(2))  # fmt: skip

    rows = (rng.normal(size=(1, n_f)) * 0.01, np.zeros(1), np.zeros(1), rng.normal(size=(1, n_p)) * 0.01,
            np.full(1, 0.1), np.ones(1))  # fmt: skip
    scratch = (np.empty((1, n_p)), np.empty((1, n_f)), np.empty(n_p), np.empty(n_f), np.empty(n_p))
    one = state()
    general = LearnerState(*(x.copy() for x in one))
    deltas, stats = np.zeros(1), np.zeros(6)
    learner_step_one(one, settings, True, *rows, deltas, stats)  # compiled (or loaded) outside the clock
    learner_step_rows(general, settings, True, *rows, scratch, deltas, stats)
    seconds = {"in_place_one_row": 0.0, "general_rows": 0.0}
    block = max(steps // 10, 1)
    for _ in range(10):
        start = time.process_time()
        for _ in range(block):
            if learner_step_one(one, settings, True, *rows, deltas, stats) != -1:
                raise RuntimeError("the in-place path could not prove a step")
        seconds["in_place_one_row"] += time.process_time() - start
        start = time.process_time()
        for _ in range(block):
            learner_step_rows(general, settings, True, *rows, scratch, deltas, stats)
        seconds["general_rows"] += time.process_time() - start
    for name, a, b in zip(LearnerState._fields, one, general, strict=True):
        if not np.array_equal(a, b):
            raise RuntimeError(f"the two paths differ in {name}")
    return {name: 1e6 * s / (10 * block) for name, s in seconds.items()}


def record_observations(env_id: str, steps: int) -> np.ndarray:
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    rows = []
    rng = np.random.default_rng(0)
    for _ in range(steps):
        rows.append(obs)
        obs, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, env.action_space.shape))
        if terminated or truncated:
            obs, _ = env.reset()
    return np.ascontiguousarray(rows, dtype=np.float64)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="Hopper-v5")
    parser.add_argument("--widths", type=int, nargs="+", default=[64, 128, 256])
    parser.add_argument("--steps", type=int, default=20_000)
    args = parser.parse_args(argv)

    deep_model(args.env, 8).learn(200)  # compile (or load) the kernels outside the timers
    observations = record_observations(args.env, args.steps + 1)
    env_seconds = time_env_loop(args.env, args.steps)
    rows = {}
    for width in args.widths:
        model = deep_model(args.env, width)
        learner_seconds = time_learner(model, observations)
        paths = time_learner_paths(model, args.steps)
        model = deep_model(args.env, width)
        start = time.process_time()
        model.learn(args.steps)
        learn_seconds = time.process_time() - start
        rows[str(width)] = {
            "policy_params": model.policy.num_params,
            "critic_params": model.policy.num_critic_params,
            "learner_us_per_step": 1e6 * learner_seconds / args.steps,
            "learner_step_us": paths,  # the learner step alone, by its two paths (time_learner_paths)
            "i2nac_steps_per_s": model.num_timesteps / learn_seconds,
            "i2nac_over_env_loop": (model.num_timesteps / learn_seconds) / (args.steps / env_seconds),
        }
        print(f"[speed_deep] {args.env} 2x{width}: {rows[str(width)]}", file=sys.stderr, flush=True)
    out = {
        "benchmark": "speed_deep",
        "env": args.env,
        "steps": args.steps,
        "env_loop_us_per_step": 1e6 * env_seconds / args.steps,
        "env_loop_steps_per_s": args.steps / env_seconds,
        "widths": rows,
        "machine": {"processor": platform.processor(), "machine": platform.machine(), "python": sys.version.split()[0]},
    }
    print(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main()
