# Does the implicit critic let larger critic steps learn faster? The horizon run's best I2NAC set (alpha =
# beta = 1e-3, alpha_theta = 1e-4; docs/results/torch_engine/horizon_2000ep/) with an implicit TD(lambda) critic at
# alpha_v = 1e-3 (the TD set's), 1e-2 and 1e-1 (both divergent with the TD(lambda) critic), 10 runs, 2000 episodes.
name: implicit_critic_horizon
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
  I2NAC_implicit:
    critic: implicit
    alpha:       [1.0e-3]
    alpha_v:     [1.0e-3, 1.0e-2, 1.0e-1]
    alpha_theta: [1.0e-4]
    beta:        [alpha]
