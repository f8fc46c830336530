"""Which deterministic action stands for a trained Gaussian policy: its mean ``mu``, the mean of the clipped
action the env receives (``deterministic_action="expected"``), or the sampled policy itself.

Trains one model as ``continuous_control.py`` would (the env's zoo entry, ``--set`` overrides, the same seed: the
same training run), then runs 10 episodes of each on the evaluation env (seeds
``10_000 + seed + k``) and records their returns with the mean ``|mu|``, the fraction of states with ``|mu| > 0.9``
and the mean ``sigma`` (per action dimension) over the states each visits.

    python benchmarks/deterministic_action.py --env Hopper-v5 --seed 100 --steps 600000 --set ent_coef=0.003 \
        --out docs/bench/mujoco/2026-12-24_hopper_entropy/deterministic_action_600k.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import continuous_control as cc  # noqa: E402

from sb3_i2nac.policies import expected_clipped_action  # noqa: E402

EPISODES = 10


def episodes(policy, env, mode: str, seed: int) -> dict:
    rets, mus, sigmas = [], [], []
    rng = np.random.default_rng(0)
    theta = policy.theta.detach().numpy()
    for k in range(EPISODES):
        env.seed(10_000 + seed + k)
        obs = env.reset()
        done, ret = False, 0.0
        while not done:
            mu, sd, _ = policy.distribution_params(theta, obs[0])  # (the policy standardises its input)
            mus.append(np.abs(mu))
            sigmas.append(sd)
            if mode == "mean":
                a = mu
            elif mode == "expected":
                a = expected_clipped_action(mu, sd)
            else:
                a = mu + sd * rng.standard_normal(mu.shape)
            act = np.clip(policy._action_center + policy._action_half_range * a, env.action_space.low,
                          env.action_space.high)  # fmt: skip
            obs, r, d, _ = env.step(act.reshape(1, -1).astype(np.float32))
            ret += float(r[0])
            done = bool(d[0])
        rets.append(ret)
    mus, sigmas = np.array(mus), np.array(sigmas)
    return {"mode": mode, "mean_return": float(np.mean(rets)), "returns": [round(x) for x in rets],
            "mean_abs_mu": float(mus.mean()), "frac_abs_mu_gt_0.9": float((mus > 0.9).mean()),
            "mean_sigma": float(sigmas.mean()), "sigma_by_dim": sigmas.mean(0).round(3).tolist()}  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="Hopper-v5")
    parser.add_argument("--seed", type=int, default=100)
    parser.add_argument("--steps", type=int, default=600_000)
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    model, (eval_env, _), _, _ = cc.build("i2nac", args.env, args.seed, cc.parse_overrides(args.set))
    model.learn(args.steps)
    results = [episodes(model.policy, eval_env, mode, args.seed) for mode in ("mean", "expected", "sampled")]
    for r in results:
        print(json.dumps(r))
    args.out.write_text(json.dumps({"env": args.env, "seed": args.seed, "steps": args.steps, "set": args.set,
                                    "commit": cc.commit(), "results": results}, indent=1))  # fmt: skip


if __name__ == "__main__":
    main()
