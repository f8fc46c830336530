name: plateau-check
episodes: 1000
runs: 10
seed: 0
shard_size: 40
learner: {gamma: 0.98, trace_lambda: 0.9, warmup_episodes: 100, fourier_order: 7, divergence_threshold: 1.0e+8, episode_steps: 1000,
          policy_kwargs: {net_arch: [10], activation_fn: sigmoid, sigma0: 0.01}}
algorithms:
  NTD:   {alpha: [1.0e-2], alpha_v: [1.0e-3], alpha_theta: [1.0e-4, 1.0e-5, 1.0e-6, 1.0e-7]}
  I2NAC: {alpha: [1.0e-2], alpha_v: [1.0e-3], alpha_theta: [1.0e-4, 1.0e-5, 1.0e-6, 1.0e-7], beta: [alpha]}
