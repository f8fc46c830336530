# Beyond the paper: where I2NAC swings up and balances reliably (issue "sooner than PPO on the clock").
# benchmarks/spinning.py found the policy step size decisive: at alpha_theta = 1e-4 (the library's default)
# 7 of 32 runs balance after 3000 episodes, at 2e-5 28 of 32 (docs/bench/spinning/). This grid looks around the
# small policy steps with the implicit critic (the demo's setting then was alpha = beta = 1e-3,
# alpha_v = 1e-2, alpha_theta = 1e-4), beta = alpha, for 3000 episodes (the race's 3M-step budget), 10 runs.
# Run:    i2nac-sweep run grids/swingup_grid.yml --out results/swingup
# Report: i2nac-sweep report results/swingup
name: swingup
episodes: 3000
runs: 10
seed: 0
shard_size: 135             # two shards: two workers
learner:
  warmup_episodes: 100
algorithms:
  I2NAC_implicit:
    critic:      implicit
    alpha:       [5.0e-3, 1.0e-3, 5.0e-4]
    alpha_v:     [5.0e-2, 1.0e-2, 5.0e-3]
    alpha_theta: [5.0e-5, 2.0e-5, 1.0e-5]
    beta:        [alpha]
