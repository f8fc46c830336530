# The ramp grid past its corner: swingup_grid_ramp.yml's best neighbourhoods sat at its smallest alpha (1e-3),
# so this one runs alpha = beta = 5e-4 with everything else as there (same seed: the same runs as if that grid
# had an alpha = 5e-4 column; benchmarks/reach.py --union pools the two).
# Run:    i2nac-sweep run grids/swingup_grid_ramp_2.yml --out results/swingup_ramp_2
# Report: i2nac-sweep report results/swingup_ramp_2
name: swingup_ramp_2
episodes: 3000
runs: 10
seed: 0
shard_size: 90
learner:
  warmup_episodes: 100
  alpha_theta_growth: 4
  growth_episodes: 3000
algorithms:
  I2NAC_implicit:
    critic:      implicit
    alpha:       [5.0e-4]
    alpha_v:     [5.0e-3, 2.0e-3, 1.0e-3]
    alpha_theta: [2.0e-5, 1.0e-5, 5.0e-6]
    beta:        [alpha]
