# PPO on ContactForceTorqueHybrid-v0: a correction of the tuned hybrid law (ppo_torque_hybrid).
# rl-baselines3-zoo layout, keyed by the registered id; train.py resolves default <- the id's block <- its train_py
# block <- command-line overrides.  The 600 s time budget of train.py stops a run long before n_timesteps.
# The law runs in the kernel every control period at its tuned gains (agents/tuning_grids/rated/tuned.json); the
# agent adds ±8 N·m held over its 5 ms decision, starting at a zero action (the law itself).
default: &defaults
  policy: MlpPolicy
  n_timesteps: 20000000
  # many short episodes: each ends 0.5 s after its touch (end_after_contact, training only), so that a run meets
  # about 4× the impacts of full-length episodes; 64 envs × 64 steps a rollout
  n_envs: 64
  n_steps: 64
  batch_size: 1024
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  normalize: true
  policy_kwargs: {net_arch: [64, 64], log_std_init: -1.5}
  env_kwargs: {end_after_contact: 0.5}
ContactForceTorqueHybrid-v0:
  <<: *defaults
# It trains on the rated benchmark's conditions and tilted walls (training seeds, "rated_tilted"): the rated arm, both tasks, the sensor loop, the
# randomized hardware; the training reward is the headline's squared error from the touch (the preset's
# reward_mode "headline", cap 40 N, the approach costing 0.1 of the target's per step), so the return is the score's own.
train_py:
  conditions: rated_tilted
