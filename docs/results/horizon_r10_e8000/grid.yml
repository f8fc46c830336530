# How many episodes until the best sets stop improving? The five best sets of each group at 2000 episodes
# (NTD: ../ntd_r10_e2000/, I2NAC beta = alpha: ../i2nac_beta_alpha_r10_e2000/, I2NAC + implicit critic
# beta = alpha: ../torch_engine/implicit_critic_beta_alpha_r10_e2000/), run for 8000 episodes, 10 runs per set. The other
# beta rules run on the five best beta = alpha triples, NTD + implicit critic on the implicit critic's five.
# Every run has the key of the same (alpha, alpha_v, alpha_theta, repetition) in the paper grid, so its first
# 2000 episodes are the 2000-episode stores' runs.
name: horizon_e8000
episodes: 8000
runs: 10
seed: 0
shard_size: 176
learner:
  gamma: 0.98
  trace_lambda: 0.9
  warmup_episodes: 100
  fourier_order: 7
  divergence_threshold: 1.0e+8
  episode_steps: 1000
  policy_kwargs:
    net_arch: [10]
    activation_fn: sigmoid
    sigma0: 0.01
algorithms:
  NTD:
    - {alpha: [1.0e-4], alpha_v: [1.0e-3], alpha_theta: [5.0e-5]}
    - {alpha: [1.0e-4], alpha_v: [5.0e-3], alpha_theta: [1.0e-4, 5.0e-5]}
    - {alpha: [5.0e-4], alpha_v: [5.0e-3], alpha_theta: [5.0e-5]}
    - {alpha: [1.0e-4], alpha_v: [5.0e-4], alpha_theta: [5.0e-5]}
  I2NAC:
    - {alpha: [1.0e-2], alpha_v: [5.0e-4], alpha_theta: [1.0e-5], beta: [alpha, 2alpha, 10alpha, 1]}
    - {alpha: [5.0e-4], alpha_v: [1.0e-3, 5.0e-3], alpha_theta: [1.0e-4], beta: [alpha, 2alpha, 10alpha, 1]}
    - {alpha: [5.0e-3], alpha_v: [5.0e-3], alpha_theta: [5.0e-5], beta: [alpha, 2alpha, 10alpha, 1]}
    - {alpha: [1.0e-3], alpha_v: [1.0e-3], alpha_theta: [5.0e-5], beta: [alpha, 2alpha, 10alpha, 1]}
  NTD_implicit:
    - {critic: implicit, alpha: [1.0e-3], alpha_v: [1.0e-2, 1.0e-1, 5.0e-2], alpha_theta: [5.0e-5]}
    - {critic: implicit, alpha: [5.0e-3], alpha_v: [1.0e-3], alpha_theta: [5.0e-5]}
    - {critic: implicit, alpha: [5.0e-4], alpha_v: [1.0e-1], alpha_theta: [1.0e-4]}
  I2NAC_implicit:
    - {critic: implicit, alpha: [1.0e-3], alpha_v: [1.0e-2, 1.0e-1, 5.0e-2], alpha_theta: [5.0e-5], beta: [alpha]}
    - {critic: implicit, alpha: [5.0e-3], alpha_v: [1.0e-3], alpha_theta: [5.0e-5], beta: [alpha]}
    - {critic: implicit, alpha: [5.0e-4], alpha_v: [1.0e-1], alpha_theta: [1.0e-4], beta: [alpha]}
