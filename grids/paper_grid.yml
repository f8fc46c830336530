# The paper's experiment (section 5, Table 1, Figs 1-5): NTD on every (alpha, alpha_v, alpha_theta),
# I2NAC on every (alpha, alpha_v, alpha_theta, beta); 10 runs per set; 343 + 1372 sets, 17,150 runs.
# Run:    i2nac-sweep run grids/paper_grid.yml --out results/paper [--episodes E] [--runs N]
# Report: i2nac-sweep report results/paper
name: paper
# Episodes per run: the paper does not say. 8000 (8M steps per run): run for 8000 episodes, the five best sets
# of every group at 2000 episodes stop improving (the report's plateau criterion) by episode 3201-6401
# (docs/results/horizon_r10_e8000/); at 2000 the best I2NAC sets are still climbing.
episodes: 8000
runs: 10
seed: 0
shard_size: 1024
learner:
  gamma: 0.98
  trace_lambda: 0.9
  warmup_episodes: 100          # no policy update in the first 100 episodes
  fourier_order: 7              # 64 Fourier features over (q, qdot)
  divergence_threshold: 1.0e+8  # ||w||, ||theta|| or ||v|| above this (or non-finite) = diverged
  episode_steps: 1000
  policy_kwargs:                # the paper's network: (cos q, sin q, qdot) -> 10 sigmoid -> tanh mean, sigmoid+0.01 std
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
