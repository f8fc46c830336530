# Beyond the paper, second look (issue "sooner than PPO on the clock"): the best set of swingup_grid.yml
# (alpha = beta = 5e-3, alpha_v = 5e-3, alpha_theta = 1e-5: 10 of 10 runs reach 0.8, docs/results/
# swingup_r10_e3000/reach.md) sat at that grid's corner (largest alpha, smallest alpha_v, smallest
# alpha_theta), so its optimum was not bracketed. This grid extends past the corner in alpha and alpha_v and
# brackets alpha_theta, with everything else as there: implicit critic, beta = alpha, 3000 episodes (the
# race's 3M-step budget), 10 runs per set, 100 warm-up episodes. The sets it shares with swingup_grid.yml are
# the same runs (the same seed and the same (alpha, alpha_v, alpha_theta) give the same random numbers).
# Run:    i2nac-sweep run grids/swingup_grid_2.yml --out results/swingup_2
# Report: i2nac-sweep report results/swingup_2
name: swingup_2
episodes: 3000
runs: 10
seed: 0
shard_size: 320             # two shards: two workers
learner:
  warmup_episodes: 100
algorithms:
  I2NAC_implicit:
    critic:      implicit
    alpha:       [2.0e-2, 1.0e-2, 5.0e-3, 2.0e-3]
    alpha_v:     [1.0e-2, 5.0e-3, 2.0e-3, 1.0e-3]
    alpha_theta: [5.0e-5, 3.0e-5, 2.0e-5, 1.0e-5]
    beta:        [alpha]
