# PPO on ContactForceTorquePoles-v0: the shipped torque correction (ppo_torque_poles).
# rl-baselines3-zoo layout, keyed by the registered id (the preset sets every env argument, so
# `python -m rl_zoo3.train --algo ppo --env ContactForceTorquePoles-v0 --gym-packages rcforce_gym --conf-file
# <this file>` trains and evaluates in the same interface).  train.py resolves default <- ContactForceTorquePoles-v0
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
ContactForceTorquePoles-v0:
  <<: *defaults
  env_kwargs: {poles_base_action: [-0.9, 1.0, 0.0], gains_stiffness_margin: 32.0}
# The base law is the stable-poles law tuned on the rated benchmark's development split
# (agents/tuning_grids/rated/tuned.json: action (-0.9, 1, 0) in the box stable up to 32 K̂e, ωf 32 rad/s on the
# nominal wall, 1.83 N on the development episodes, none terminated), so that what the agent learns is measured
# against the tuned law.
# It trains on the rated benchmark's conditions (on training seeds): the rated arm, both tasks, the sensor
# loop, the randomized hardware.
# v1 (the shipped agents, retrained on the v1 interface): the preset's own arguments (rated_authority, the rated box and base) and the
# rated conditions with tilted walls (train_py's conditions), so that the checkpoints, picked on every development
# scenario with none terminated, have met the walls whose normal no law is told
ContactForceTorquePoles-v1:
  <<: *defaults
# Reward: the env's default dense reward (reward_mode "kernels": the saturating force kernels, no quadratic term);
# the headline's squared error (reward_mode "headline") matched it on the development split, not better
# (docs/training.md, "Learning against the tuned laws": D2 1.902 against A 1.877 N).
train_py:
  conditions: rated_tilted
