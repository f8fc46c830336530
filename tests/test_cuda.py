"""The population engine on CUDA: the same numbers as on the CPU, given the same noise.

Skipped where torch sees no CUDA device (CI never has one). On a GPU machine:
``python -m pytest -q tests/test_cuda.py`` (``benchmarks/gpu_check.sh`` runs it first).

CPU and CUDA draw different random streams (different generators), so a shard computed on CUDA is not the
CPU's shard; with the same injected noise the two devices agree to rounding.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from grids import tiny

from sb3_i2nac.sweep.engine import LearnerSpec, Population
from sb3_i2nac.sweep.grid import parse_grid
from sb3_i2nac.sweep.run import load_results, run_grid, run_shard

pytestmark = pytest.mark.skipif(not th.cuda.is_available(), reason="needs a CUDA device")

STEP_SIZES = dict(  # four learners: NTD and I2NAC, one of them with a diverging NPG step
    alpha=[1e-2, 1e-2, 1.0, 1e-3], alpha_v=[1e-3, 1e-2, 1e-3, 1e-4], alpha_theta=[1e-3, 1e-4, 1e-3, 1e-5]
)


def _pair(compile_cuda: bool = False, critic: str = "td") -> tuple[Population, Population]:
    spec = LearnerSpec(warmup_episodes=0, episode_steps=60)
    beta = [0.0, 1e-2, 1.0, 1e-3]
    cpu = Population(**STEP_SIZES, beta=beta, spec=spec, seed=3, critic=critic)
    gpu = Population(**STEP_SIZES, beta=beta, spec=spec, seed=3, device="cuda", compile=compile_cuda, critic=critic)
    cpu.reset_episode()
    gpu.reset_episode()
    gpu.theta = cpu.theta.cuda()  # the same start: parameters and pendulum states from the CPU population
    gpu.set_pendulum_state(cpu.q.cuda(), cpu.qdot.cuda())
    return cpu, gpu


@pytest.mark.parametrize("critic", ["td", "implicit"])
def test_cuda_steps_equal_cpu_steps_with_the_same_noise(critic):
    cpu, gpu = _pair(critic=critic)
    noise = th.randn(60, 4, 1, dtype=th.float64, generator=th.Generator().manual_seed(0))
    for t in range(60):
        r_cpu, r_gpu = cpu.step(noise[t]), gpu.step(noise[t].cuda())
        th.testing.assert_close(r_gpu.cpu(), r_cpu, rtol=1e-9, atol=1e-12)
    for name in ("theta", "w", "v", "e", "z", "q", "qdot"):
        th.testing.assert_close(getattr(gpu, name).cpu(), getattr(cpu, name), rtol=1e-9, atol=1e-12, msg=name)
    assert th.equal(gpu.active.cpu(), cpu.active) and th.equal(gpu.diverged_quantity.cpu(), cpu.diverged_quantity)


def test_compiled_cuda_step_equals_cpu():
    cpu, gpu = _pair(compile_cuda=True)
    noise = th.randn(40, 4, 1, dtype=th.float64, generator=th.Generator().manual_seed(1))
    for t in range(40):
        cpu.step(noise[t])
        gpu.step(noise[t].cuda())
    for name in ("theta", "w", "v"):
        th.testing.assert_close(getattr(gpu, name).cpu(), getattr(cpu, name), rtol=1e-9, atol=1e-12, msg=name)


def test_cuda_shard_runs_resumes_and_is_stored(tmp_path):
    grid = parse_grid(tiny(name="cuda-tiny"), beta_rules=["alpha"])
    straight = run_shard(grid, 0, device="cuda")
    assert (straight["diverged_episode"] >= 0).any()  # NTD at alpha = 1 diverges on CUDA too
    checkpoint = tmp_path / "shard_00000.npz"

    class Stop(Exception):
        pass

    def stop(_runs):
        raise Stop

    with pytest.raises(Stop):
        run_shard(grid, 0, device="cuda", on_episode=stop, checkpoint=checkpoint, checkpoint_seconds=0)
    resumed = run_shard(grid, 0, device="cuda", checkpoint=checkpoint, checkpoint_seconds=0)
    for key in straight:
        np.testing.assert_array_equal(resumed[key], straight[key])
    run_grid(grid, tmp_path / "store", device="cuda", progress=False)
    results = load_results(tmp_path / "store")
    assert results["rewards"].shape == (grid.num_runs, 3)
    (computed_by,) = results["computed_by"]  # one code version, one device
    assert computed_by.endswith(" on cuda")
