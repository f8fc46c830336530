"""Stream AC(lambda) from its public repository, for a same-machine comparison: the training loop of
``stream_ac_continuous.py`` (mohmdelsayed/streaming-drl, run at commit 407dca7) with its defaults and one change
for gymnasium 1.x (``RecordEpisodeStatistics`` gives a scalar return), timed on the process CPU clock, writing
the training episodes as one JSON in ``continuous_control.py``'s format (no deterministic evaluations).
Their code is imported from a clone, not copied here:

    git clone https://github.com/mohmdelsayed/streaming-drl /path/to/streaming-drl
    python benchmarks/stream_ac_public.py --repo /path/to/streaming-drl --env Hopper-v5 --seed 0 \
        --steps 200000 --out docs/bench/mujoco/2026-12-21_streamac/Hopper-v5/stream_ac/seed_0.json
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repo", required=True, help="a clone of mohmdelsayed/streaming-drl")
    parser.add_argument("--env", default="Hopper-v5")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=200_000)
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    sys.path.insert(0, str(Path(args.repo).resolve()))
    import gymnasium as gym
    import numpy as np
    import torch
    from normalization_wrappers import NormalizeObservation, ScaleReward
    from stream_ac_continuous import StreamAC
    from time_wrapper import AddTimeInfo

    torch.set_num_threads(1)
    # their defaults (stream_ac_continuous.py's argparse)
    lr, gamma, lamda, entropy_coeff, kappa_policy, kappa_value = 1.0, 0.99, 0.8, 0.01, 3.0, 2.0
    torch.manual_seed(args.seed)
    np.random.seed(args.seed)
    env = gym.make(args.env)
    env = gym.wrappers.FlattenObservation(env)
    env = gym.wrappers.RecordEpisodeStatistics(env)
    env = gym.wrappers.ClipAction(env)
    env = ScaleReward(env, gamma=gamma)
    env = NormalizeObservation(env)
    env = AddTimeInfo(env)
    agent = StreamAC(n_obs=env.observation_space.shape[0], n_actions=env.action_space.shape[0], lr=lr, gamma=gamma,
                     lamda=lamda, kappa_policy=kappa_policy, kappa_value=kappa_value)  # fmt: skip
    episodes: list[list[float]] = []
    cpu0 = time.process_time()
    s, _ = env.reset(seed=args.seed)
    for t in range(1, args.steps + 1):
        a = agent.sample_action(s)
        s_prime, r, terminated, truncated, info = env.step(a)
        agent.update_params(s, a, r, s_prime, terminated or truncated, entropy_coeff, False)
        s = s_prime
        if terminated or truncated:
            ret = float(np.asarray(info["episode"]["r"]).reshape(-1)[0])
            episodes.append([t, ret, int(np.asarray(info["episode"]["l"]).reshape(-1)[0])])
            s, _ = env.reset()
        if t % 50_000 == 0:
            late = [e[1] for e in episodes[-20:]]
            print(f"[stream_ac] {t} steps {time.process_time() - cpu0:.0f} cpu s, last 20 episodes "
                  f"{np.mean(late):.1f}", file=sys.stderr, flush=True)  # fmt: skip
    cpu = time.process_time() - cpu0
    result = {
        "contender": "stream_ac (streaming-drl 407dca7, stream_ac_continuous.py, its defaults)",
        "env": args.env, "seed": args.seed, "budget": args.steps, "steps_done": args.steps, "diverged": False,
        "train_cpu_s": cpu, "cpu_s_per_1m_steps": cpu / args.steps * 1e6,
        "hyperparameters": {"source": "stream_ac_continuous.py defaults", "lr": lr, "gamma": gamma, "lamda": lamda,
                            "entropy_coeff": entropy_coeff, "kappa_policy": kappa_policy, "kappa_value": kappa_value,
                            "hidden_size": 128, "sparsity": 0.9},
        "machine": {"python": platform.python_version(), "torch": torch.__version__, "gymnasium": gym.__version__},
        "evaluations": [], "episodes": episodes,
    }  # fmt: skip
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result) + "\n")


if __name__ == "__main__":
    main()
