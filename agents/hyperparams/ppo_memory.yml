# PPO on ContactForceMemory-v0: the memory recipe (ppo_memory).
# rl-baselines3-zoo layout, keyed by the registered id (the preset sets every env argument, so
# `python -m rl_zoo3.train --algo ppo --env ContactForceMemory-v0 --gym-packages rcforce_gym --conf-file
# <this file>` trains and evaluates in the same interface).  train.py resolves default <- ContactForceMemory-v0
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
  policy_kwargs: {net_arch: [128, 128], log_std_init: -2.0}
ContactForceMemory-v0:
  <<: *defaults
# 128 × 128 for the 88 observations (the history's 60 among them) and a narrow start (σ = 0.14, 7 N·m):
# of pilots of 200 s on seeds 0 and 1, the best validation score, 0.79–0.80 N with the box up to 6 K̂e,
# against 0.82–0.87 N up to 8 K̂e, and 0.85–0.89 N with 64 × 64 or σ = 0.37 (docs/training.md).
# The memory recipe trains on every evaluation condition and on the randomized hardware (on training
# seeds): the loop, the wall and the actuator are what its history has to tell apart.
train_py:
  conditions: hardware
