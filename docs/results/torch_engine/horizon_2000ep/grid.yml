# How many episodes until the best sets plateau? Two alphas and two critic step sizes of the 150-episode
# slice's best region, alpha_theta = 1e-4 (the grid's largest policy step: the fastest to plateau), NTD and
# I2NAC (beta = alpha), 10 runs per set, 2000 episodes.
name: horizon
episodes: 2000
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
    alpha:       [1.0e-2, 1.0e-3]
    alpha_v:     [1.0e-3, 1.0e-4]
    alpha_theta: [1.0e-4]
  I2NAC:
    alpha:       [1.0e-2, 1.0e-3]
    alpha_v:     [1.0e-3, 1.0e-4]
    alpha_theta: [1.0e-4]
    beta:        [alpha]
