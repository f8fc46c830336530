# rl-zoo3 hyperparameters for I2NAC (sb3_i2nac.I2NAC), one entry per gymnasium id:
#
#   i2nac-zoo train --algo i2nac --env CartPole-v1 -conf zoo_configs/i2nac.yml
#
# learning_rate = alpha_theta (policy step; the zoo also reads "lin_<value>" as a linear schedule, and
# i2nac-zoo "ramp_<start>_<end>" as sb3_i2nac.Ramp: start to end linearly over n_timesteps),
# npg_learning_rate = alpha, critic_learning_rate = alpha_v, beta = beta (>= alpha, Theorem 1).
# Write numbers so that YAML reads floats: 1.0e-3 or 0.001 (PyYAML reads 1e-3 as the string "1e-3").
# The library accepts numeric strings for the step sizes, but the zoo converts only learning_rate (a string
# there must be "lin_<value>" or "ramp_<start>_<end>"), and continuing training (-i model.zip) passes strings on unconverted.
# Anything below can be overridden on the command line: -params learning_rate:1.0e-3 warmup_episodes:5

# The recommended swing-up setting (sb3_i2nac.demo.RECOMMENDED, chosen from the swing-up ramp grids:
# docs/results/swingup_ramp_r10_e3000/README.md): implicit critic, a small policy step that grows 4x over the
# run (the ramp runs over n_timesteps: keep 3e6, or scale the ramp with it); the rest as the paper. It needs
# ~2M steps to balance (docs/bench/race/). The library's defaults (sb3_i2nac.DEFAULTS, the paper's
# grid) instead: -params learning_rate:1.0e-4 npg_learning_rate:1.0e-3 critic_learning_rate:1.0e-3 beta:1.0e-3 critic:"'td'"
PendulumSwingUp-v0:
  n_timesteps: !!float 3e6
  policy: 'MlpPolicy'
  critic: 'implicit'
  learning_rate: ramp_2.0e-5_8.0e-5
  npg_learning_rate: 1.0e-3
  critic_learning_rate: 5.0e-3
  beta: 1.0e-3
  gamma: 0.98
  trace_lambda: 0.9
  warmup_episodes: 100
  fourier_order: 7
  n_steps: 1000

# Tuned (-optimize, 48 trials of 50k steps, then checked on 3 seeds at 200k)
Pendulum-v1:
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  learning_rate: 1.0e-4
  npg_learning_rate: 1.3e-2
  critic_learning_rate: 1.7e-3
  beta: 1.3e-2
  gamma: 0.95
  trace_lambda: 0.95
  warmup_episodes: 10
  fourier_order: 7
  n_steps: 200

# Tuned (-optimize, 24 trials of 50k steps)
CartPole-v1:
  n_timesteps: !!float 5e4
  policy: 'MlpPolicy'
  learning_rate: 1.0e-3
  npg_learning_rate: 2.5e-3
  critic_learning_rate: 7.5e-3
  beta: 5.0e-3
  gamma: 0.9985
  trace_lambda: 0.5
  warmup_episodes: 10
  fourier_order: 3
  n_steps: 500

Acrobot-v1:
  n_timesteps: !!float 5e4
  policy: 'MlpPolicy'
  learning_rate: 1.0e-3
  npg_learning_rate: 1.0e-2
  critic_learning_rate: 1.0e-3
  beta: 1.0e-2
  gamma: 0.98
  trace_lambda: 0.9
  warmup_episodes: 10
  fourier_order: 7
  n_steps: 500

# Exploration is the problem here: with the default sigma0 = 0.01 every run settles on "do nothing"
# (return 0). sigma0 = 1 (standard deviation in [1, 2] before clipping) and lambda = 0.99 reach the goal.
MountainCarContinuous-v0:
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  learning_rate: 1.0e-4
  npg_learning_rate: 1.0e-2
  critic_learning_rate: 1.0e-3
  beta: 1.0e-2
  gamma: 0.99
  trace_lambda: 0.99
  warmup_episodes: 5
  fourier_order: 7
  n_steps: 999
  policy_kwargs: "dict(sigma0=1.0)"

# gymnasium's MuJoCo tasks (in a clone: pip install -e ".[mujoco]"): deep networks, per step. The policy and a critic
# network of two hidden layers (net_arch pi/vf), the policy fed the standardised observation and the critic too
# (critic_features), rewards divided by the running std of the discounted return, the normalised critic step.
# How these were chosen: docs/benchmarks.md (a small grid on one tuning seed per env, 300k-1M steps).
# InvertedPendulum-v5: the layer-normalised networks (layer_norm, leaky ReLU) with alpha = 1e-4, as the double pendulum
# (1000 at 50k and 100k on the tuning seed 100).
InvertedPendulum-v5:
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  learning_rate: 1.0e-3
  npg_learning_rate: 1.0e-4
  critic_learning_rate: 1.0e-2
  beta: 1.0e-4
  critic: 'normalized'
  gamma: 0.99
  trace_lambda: 0.9
  warmup_episodes: 10
  fourier_order: 3
  scale_rewards: True
  n_steps: 1000
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.LeakyReLU, layer_norm=True, normalize_input=True, critic_features='observation')"

# InvertedDoublePendulum-v5: the layer-normalised networks (layer_norm, leaky ReLU) with alpha = 1e-4 solve it on the
# tuning seed (9,333 at 100k); without layer normalisation about 370 at 200k (docs/benchmarks.md).
InvertedDoublePendulum-v5:
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  learning_rate: 1.0e-3
  npg_learning_rate: 1.0e-4
  critic_learning_rate: 1.0e-2
  beta: 1.0e-4
  critic: 'normalized'
  gamma: 0.99
  trace_lambda: 0.9
  warmup_episodes: 10
  fourier_order: 3
  scale_rewards: True
  ent_coef: 0.01
  n_steps: 1000
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.LeakyReLU, layer_norm=True, normalize_input=True, critic_features='observation')"

# Hopper-v5: the layer-normalised networks (layer_norm, leaky ReLU) with alpha = 1e-4, as the pendulums; without
# layer normalisation the policy stands (about 1000) where with it it hops (docs/benchmarks.md). Evaluated by the
# expected clipped action (deterministic_action='expected'): the mean action mu alone falls where the trained, noisy
# policy hops (docs/benchmarks.md, "The deterministic action"); training is the same either way.
Hopper-v5:
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  learning_rate: 1.0e-3
  npg_learning_rate: 1.0e-4
  critic_learning_rate: 1.0e-2
  beta: 1.0e-4
  critic: 'normalized'
  gamma: 0.99
  trace_lambda: 0.8
  warmup_episodes: 10
  fourier_order: 3
  scale_rewards: True
  ent_coef: 0.01
  n_steps: 1000
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.LeakyReLU, layer_norm=True, normalize_input=True, critic_features='observation', deterministic_action='expected')"

# Walker2d-v5, HalfCheetah-v5, Ant-v5: not tuned on these envs: Hopper-v5's entry, evaluated by the mean action
# (docs/benchmarks.md says how they did).
Walker2d-v5:
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  learning_rate: 1.0e-3
  npg_learning_rate: 1.0e-4
  critic_learning_rate: 1.0e-2
  beta: 1.0e-4
  critic: 'normalized'
  gamma: 0.99
  trace_lambda: 0.8
  warmup_episodes: 10
  fourier_order: 3
  scale_rewards: True
  ent_coef: 0.01
  n_steps: 1000
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.LeakyReLU, layer_norm=True, normalize_input=True, critic_features='observation')"

HalfCheetah-v5:
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  learning_rate: 1.0e-3
  npg_learning_rate: 1.0e-4
  critic_learning_rate: 1.0e-2
  beta: 1.0e-4
  critic: 'normalized'
  gamma: 0.99
  trace_lambda: 0.8
  warmup_episodes: 10
  fourier_order: 3
  scale_rewards: True
  ent_coef: 0.01
  n_steps: 1000
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.LeakyReLU, layer_norm=True, normalize_input=True, critic_features='observation')"

Ant-v5:
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  learning_rate: 1.0e-3
  npg_learning_rate: 1.0e-4
  critic_learning_rate: 1.0e-2
  beta: 1.0e-4
  critic: 'normalized'
  gamma: 0.99
  trace_lambda: 0.8
  warmup_episodes: 10
  fourier_order: 3
  scale_rewards: True
  ent_coef: 0.01
  n_steps: 1000
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.LeakyReLU, layer_norm=True, normalize_input=True, critic_features='observation')"
