# The constant policy step at the ramp grids' best corner: swingup_grid_ramp.yml / _ramp_2.yml found their
# best neighbourhoods at alpha = 1e-3 and 5e-4, where the earlier constant-step grids (swingup_grid.yml,
# swingup_grid_2.yml) have few or no sets. This grid runs those sets with alpha_theta constant, everything
# else as there (implicit critic, beta = alpha, 3000 episodes, 10 runs per set, 100 warm-up episodes, seed 0):
# the same theta0 and noise as the ramp grids' runs of the same (alpha, alpha_v, alpha_theta) — a paired
# ramp-vs-constant comparison on 18 sets (benchmarks/reach.py --pairs).
# Run:    i2nac-sweep run grids/swingup_grid_3.yml --out results/swingup_3
# Report: i2nac-sweep report results/swingup_3
name: swingup_3
episodes: 3000
runs: 10
seed: 0
shard_size: 180
learner:
  warmup_episodes: 100
algorithms:
  I2NAC_implicit:
    critic:      implicit
    alpha:       [1.0e-3, 5.0e-4]
    alpha_v:     [5.0e-3, 2.0e-3, 1.0e-3]
    alpha_theta: [2.0e-5, 1.0e-5, 5.0e-6]
    beta:        [alpha]
