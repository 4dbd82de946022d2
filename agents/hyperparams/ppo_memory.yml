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
  env_kwargs: {poles_base_action: [-0.9, 1.0, 0.0], gains_stiffness_margin: 32.0}
# 128 × 128 for the 88 observations (the history's 60 among them) and a narrow start (σ = 0.14, 7 N·m).
# The base law is the stable-poles law tuned on the rated benchmark's development split
# (agents/tuning_grids/rated/tuned.json: action (-0.9, 1, 0) in the box stable up to 32 K̂e, ωf 32 rad/s on the
# nominal wall, 1.83 N on the development episodes, none terminated), so that what the agent learns is measured
# against the tuned law.
# The memory recipe trains on the rated benchmark's conditions (on training seeds): the loop, the wall, the
# drift and the arm are what its history has to tell apart.
# Reward: the env's default dense reward (reward_mode "kernels").
train_py:
  conditions: rated
