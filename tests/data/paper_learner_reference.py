"""The paper's learner on its pendulum, a few episodes: the numbers tests/test_paper_unchanged.py compares.

Run at a commit to record its numbers: ``python tests/data/paper_learner_reference.py OUT.json``. Written so
that it runs both at the commit that recorded tests/data/paper_learner_reference.json and today (where the kl
step's damping exists, it is set to 0, the undamped step of that commit).
"""

from __future__ import annotations

import inspect
import json
import sys


def reference() -> dict:
    from sb3_i2nac import I2NAC
    from sb3_i2nac.sweep.engine import LearnerSpec, Population

    out = {}
    for step in ("natural", "kl"):
        spec = LearnerSpec(warmup_episodes=1, episode_steps=300, policy_step=step)
        critics = ["td", "implicit", "normalized"] * 2
        pop = Population(
            alpha=[1e-2] * 6, alpha_v=[5e-2] * 6, alpha_theta=[1e-3] * 6, beta=[0, 0, 0, 1e-2, 1e-2, 1e-2],
            spec=spec, seed=7, critic=critics,
        )  # fmt: skip
        if step == "kl":
            import sb3_i2nac.sweep.engine as engine

            if hasattr(pop, "_shared"):  # the undamped step of the recording commit; the settings as a record
                from sb3_i2nac.sweep.engine_kernels import SharedSettings

                pop._shared = tuple(SharedSettings(*pop._shared)._replace(fisher_damping=0.0))
            elif "fisher_damping" in getattr(engine, "DEFAULTS", {}):  # the settings as one positional pack
                constants = list(pop._constants)
                constants[6] = 0.0
                pop._constants = tuple(constants)
        rewards = [pop.run_episode().tolist() for _ in range(4)]
        out[f"engine_{step}"] = {
            "rewards": rewards,
            "theta": pop.theta.tolist(),
            "w": pop.w.tolist(),
            "v": pop.v.tolist(),
        }
    kwargs = {"seed": 3, "warmup_episodes": 1, "critic": "implicit", "n_steps": 500}
    if "fisher_damping" in inspect.signature(I2NAC.__init__).parameters:
        kwargs["fisher_damping"] = 0.0
    model = I2NAC("MlpPolicy", "PendulumSwingUp-v0", **kwargs)
    model.learn(3000)
    out["sb3"] = {
        "theta": model.policy.theta.numpy().tolist(),
        "w": model.npg_estimate.tolist(),
        "v": model.policy.value_weights.numpy().tolist(),
    }
    return out


if __name__ == "__main__":
    with open(sys.argv[1], "w") as f:
        json.dump(reference(), f)
