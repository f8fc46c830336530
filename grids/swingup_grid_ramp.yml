# Beyond the paper (issue "sooner than PPO on the clock"): a policy step that starts small and grows.
# Runs that settle into spinning do so early (docs/bench/spinning): large policy steps lock it in, small ones
# leave it but slowly. Here alpha_theta ramps linearly from its set value (episode 0) to 4x that value at
# episode 3000 (learner.alpha_theta_growth, growth_episodes: LearnerSpec.alpha_theta_at; through SB3:
# I2NAC(learning_rate=Ramp(alpha_theta, 4 * alpha_theta)).learn(3_000_000)). Everything else as in
# swingup_grid_2.yml: implicit critic, beta = alpha, 3000 episodes (the race's 3M-step budget), 10 runs per set,
# 100 warm-up episodes, seed 0 — so the 12 sets shared with it (alpha 5e-3, 2e-3; alpha_theta 2e-5, 1e-5 as
# start values) start from the same theta0 and see the same noise: a paired ramp-vs-constant comparison.
# Run:    i2nac-sweep run grids/swingup_grid_ramp.yml --out results/swingup_ramp
# Report: i2nac-sweep report results/swingup_ramp
name: swingup_ramp
episodes: 3000
runs: 10
seed: 0
shard_size: 270
learner:
  warmup_episodes: 100
  alpha_theta_growth: 4
  growth_episodes: 3000
algorithms:
  I2NAC_implicit:
    critic:      implicit
    alpha:       [5.0e-3, 2.0e-3, 1.0e-3]
    alpha_v:     [5.0e-3, 2.0e-3, 1.0e-3]
    alpha_theta: [2.0e-5, 1.0e-5, 5.0e-6]
    beta:        [alpha]
