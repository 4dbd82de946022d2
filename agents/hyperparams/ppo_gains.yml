# PPO on ContactForceGains-v0: the shipped gains recipe (ppo_gains).
# rl-baselines3-zoo layout, keyed by the registered id (the preset sets every env argument, so
# `python -m rl_zoo3.train --algo ppo --env ContactForceGains-v0 --gym-packages rcforce_gym --conf-file
# <this file>` trains and evaluates in the same interface).  train.py resolves default <- ContactForceGains-v0
# <- its train_py block <- command-line overrides.
# 32 envs on the batched core; the 600 s time budget of train.py stops a run long before n_timesteps.
default: &defaults
  policy: MlpPolicy
  n_timesteps: 10000000
  n_envs: 32
  n_steps: 128
  batch_size: 1024
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  normalize: true
  policy_kwargs: {net_arch: [64, 64], log_std_init: -1.0}
ContactForceGains-v0:
  <<: *defaults
# PPO starts at the constant law (0.7, 1.0, -0.3) (ζ 1.2, ωf at 0.85 of the box's log range), the
# best of five constant laws on the training's validation episodes (0.76 N against 0.92 N for the
# box's centre); the quadratic force error of the preset's reward is off under the sensor loop,
# where the fast laws it rewards never reach the wall.
train_py:
  initial_action: [0.7, 1.0, -0.3]
  condition_env_kwargs:
    sensor_regulation: {reward_force_error: 0.0}
    sensor_tracking: {reward_force_error: 0.0}
