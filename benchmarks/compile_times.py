"""Compile and cache-load times of the kernels, each in a fresh process (prints JSON).

1. cold: an empty cache folder (``SB3_I2NAC_CACHE_DIR`` pointed at a new temporary folder): importing the
   package compiles the numpy-facing (g)ufuncs, the first SB3 ``learn`` compiles the SB3 driver's two entry
   points, the first engine episode compiles ``population_run``;
2. warm: the same three in a new process with that folder filled: everything loads from the cache.

    python benchmarks/compile_times.py
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile

PROBE = r"""
import json, time
t0 = time.perf_counter()
import sb3_i2nac
from sb3_i2nac import I2NAC, kernels
t1 = time.perf_counter()
model = I2NAC("MlpPolicy", "PendulumSwingUp-v0", seed=0, n_steps=10)
model.learn(10)
t2 = time.perf_counter()
from sb3_i2nac.sweep.engine import LearnerSpec, Population
pop = Population([1e-3] * 4, [1e-3] * 4, [1e-4] * 4, [1e-3] * 4, LearnerSpec(episode_steps=5))
pop.run_episode()
t3 = time.perf_counter()
import numba
print(json.dumps({"import_s": t1 - t0, "sb3_first_learn_s": t2 - t1, "engine_first_episode_s": t3 - t2,
                  "threading_layer": numba.threading_layer(), "cache_dir": kernels.CACHE_DIR}))
"""


def run(cache: str) -> dict:
    env = {**os.environ, "SB3_I2NAC_CACHE_DIR": cache}
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    with tempfile.TemporaryDirectory() as cache:
        cold = run(cache)
        warm = run(cache)
    rounded = {name: {k: round(v, 2) if isinstance(v, float) else v for k, v in r.items()} for name, r in
               (("cold", cold), ("warm", warm))}  # fmt: skip
    print(json.dumps({"benchmark": "compile_times", **rounded}, indent=2))


if __name__ == "__main__":
    main()
