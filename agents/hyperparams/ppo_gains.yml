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
  env_kwargs: {gains_stiffness_margin: 32.0}
# PPO starts at the stable-poles law tuned on the rated benchmark's development split ((-0.9, 1, 0) in the box
# stable up to 32 K̂e: agents/tuning_grids/rated/tuned.json) and trains on the rated benchmark's conditions
# (on training seeds); the preset's quadratic force-error term stays on every condition.
# v1 (the shipped agents, retrained on the v1 interface): the preset's own arguments (rated_authority, the rated box and base) and the
# rated conditions with tilted walls (train_py's conditions), so that the checkpoints, picked on every development
# scenario with none terminated, have met the walls whose normal no law is told
ContactForceGains-v1:
  <<: *defaults
# Reward: the preset's (reward_mode "kernels" with the quadratic force-error term, w 2, cap 20 N).
train_py:
  initial_action: [-0.9, 1.0, 0.0]
  conditions: rated_tilted
