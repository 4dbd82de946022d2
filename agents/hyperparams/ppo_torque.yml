# PPO on ContactForceTorque-v0: the from-scratch torque correction (ppo_torque).
# rl-baselines3-zoo layout, keyed by the registered id (the preset sets every env argument, so
# `python -m rl_zoo3.train --algo ppo --env ContactForceTorque-v0 --gym-packages rcforce_gym --conf-file
# <this file>` trains and evaluates in the same interface).  train.py resolves default <- ContactForceTorque-v0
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
ContactForceTorque-v0:
  <<: *defaults
# From scratch: joint torques added to the servo's position control, no force law.  It trains on the rated
# benchmark's conditions (on training seeds).
# v1 (the shipped agents, retrained on the v1 interface): the preset's own arguments (rated_authority, the rated box and base) and the
# rated conditions with tilted walls (train_py's conditions), so that the checkpoints, picked on every development
# scenario with none terminated, have met the walls whose normal no law is told
ContactForceTorque-v1:
  <<: *defaults
# Reward: the env's default dense reward (reward_mode "kernels").
train_py:
  conditions: rated_tilted
