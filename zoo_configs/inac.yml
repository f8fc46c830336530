# rl-zoo3 hyperparameters for INAC (sb3_i2nac.INAC: the explicit NTD update, I2NAC with beta = 0),
# one entry per gymnasium id:
#
#   i2nac-zoo train --algo inac --env CartPole-v1 -conf zoo_configs/inac.yml
#
# learning_rate = alpha_theta (policy step; the zoo also reads "lin_<value>" as a linear schedule),
# npg_learning_rate = alpha, critic_learning_rate = alpha_v. INAC takes no beta.
# Write numbers so that YAML reads floats: 1.0e-3 or 0.001 (PyYAML reads 1e-3 as the string "1e-3").
# The library accepts numeric strings for the step sizes, but the zoo converts only learning_rate (a string
# there must be "lin_<value>"), and continuing training (-i model.zip) passes strings on unconverted.
#
# Every entry is zoo_configs/i2nac.yml's without beta (tuned for I2NAC, not for INAC), so that the two
# files compare the explicit and the implicit update at equal step sizes, as the paper does.

# sb3_i2nac.DEFAULTS: step sizes of the paper's grid (section 5), chosen from our 2000-episode runs of it
# (README, "How the defaults were chosen").
PendulumSwingUp-v0:
  n_timesteps: !!float 5e5
  policy: 'MlpPolicy'
  learning_rate: 1.0e-4
  npg_learning_rate: 1.0e-3
  critic_learning_rate: 1.0e-3
  gamma: 0.98
  trace_lambda: 0.9
  warmup_episodes: 100
  fourier_order: 7
  n_steps: 1000

Pendulum-v1:
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  learning_rate: 1.0e-4
  npg_learning_rate: 1.3e-2
  critic_learning_rate: 1.7e-3
  gamma: 0.95
  trace_lambda: 0.95
  warmup_episodes: 10
  fourier_order: 7
  n_steps: 200

CartPole-v1:
  n_timesteps: !!float 5e4
  policy: 'MlpPolicy'
  learning_rate: 1.0e-3
  npg_learning_rate: 2.5e-3
  critic_learning_rate: 7.5e-3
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
  gamma: 0.98
  trace_lambda: 0.9
  warmup_episodes: 10
  fourier_order: 7
  n_steps: 500

MountainCarContinuous-v0:
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  learning_rate: 1.0e-4
  npg_learning_rate: 1.0e-2
  critic_learning_rate: 1.0e-3
  gamma: 0.99
  trace_lambda: 0.99
  warmup_episodes: 5
  fourier_order: 7
  n_steps: 999
  policy_kwargs: "dict(sigma0=1.0)"

# gymnasium's MuJoCo tasks: I2NAC's settings (zoo_configs/i2nac.yml) with the explicit update (beta = 0), the
# paper's comparison at scale. The policy and a critic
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
  critic: 'normalized'
  gamma: 0.99
  trace_lambda: 0.8
  warmup_episodes: 10
  fourier_order: 3
  scale_rewards: True
  ent_coef: 0.01
  n_steps: 1000
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), activation_fn=nn.LeakyReLU, layer_norm=True, normalize_input=True, critic_features='observation')"
