# The paper's grid (grids/paper_grid.yml, same settings) plus the same two algorithms with an implicit
# critic: NTD_implicit = NTD + implicit TD(lambda) critic, I2NAC_implicit = I2NAC + implicit
# TD(lambda) critic (sb3_i2nac.updates.implicit_td_lambda_update); the report shows them as
# "NTD+implicit critic" and "I2NAC+implicit critic". (343 + 1372) x 2 sets, 10 runs per set: 34,300 runs.
# NTD and I2NAC come first with the paper grid's settings and seed, so shards 0-15 (runs 0-16,383) hold the
# same runs, seeds and results as paper_grid.yml's (the store's fingerprint differs: they are rerun).
# Run:    i2nac-sweep run grids/paper_grid_implicit_critic.yml --out results/implicit_critic
# Report: i2nac-sweep report results/implicit_critic
name: paper_implicit_critic
episodes: 8000                  # as paper_grid.yml: see docs/results/horizon_r10_e8000/
runs: 10
seed: 0
shard_size: 1024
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
    alpha:       [1.0e-1, 5.0e-2, 1.0e-2, 5.0e-3, 1.0e-3, 5.0e-4, 1.0e-4]
    alpha_v:     [1.0e-1, 5.0e-2, 1.0e-2, 5.0e-3, 1.0e-3, 5.0e-4, 1.0e-4]
    alpha_theta: [1.0e-4, 5.0e-5, 1.0e-5, 5.0e-6, 1.0e-6, 5.0e-7, 1.0e-7]
  I2NAC:
    alpha:       [1.0e-1, 5.0e-2, 1.0e-2, 5.0e-3, 1.0e-3, 5.0e-4, 1.0e-4]
    alpha_v:     [1.0e-1, 5.0e-2, 1.0e-2, 5.0e-3, 1.0e-3, 5.0e-4, 1.0e-4]
    alpha_theta: [1.0e-4, 5.0e-5, 1.0e-5, 5.0e-6, 1.0e-6, 5.0e-7, 1.0e-7]
    beta:        [alpha, 2alpha, 10alpha, 1]
  NTD_implicit:
    critic:      implicit
    alpha:       [1.0e-1, 5.0e-2, 1.0e-2, 5.0e-3, 1.0e-3, 5.0e-4, 1.0e-4]
    alpha_v:     [1.0e-1, 5.0e-2, 1.0e-2, 5.0e-3, 1.0e-3, 5.0e-4, 1.0e-4]
    alpha_theta: [1.0e-4, 5.0e-5, 1.0e-5, 5.0e-6, 1.0e-6, 5.0e-7, 1.0e-7]
  I2NAC_implicit:
    critic:      implicit
    alpha:       [1.0e-1, 5.0e-2, 1.0e-2, 5.0e-3, 1.0e-3, 5.0e-4, 1.0e-4]
    alpha_v:     [1.0e-1, 5.0e-2, 1.0e-2, 5.0e-3, 1.0e-3, 5.0e-4, 1.0e-4]
    alpha_theta: [1.0e-4, 5.0e-5, 1.0e-5, 5.0e-6, 1.0e-6, 5.0e-7, 1.0e-7]
    beta:        [alpha, 2alpha, 10alpha, 1]
