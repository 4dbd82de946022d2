# PPO on ContactForce-v0, action_mode=torque (rl-baselines3-zoo layout; see sac_torque.yml).
default: &defaults
  policy: MlpPolicy
  n_timesteps: 200000
  n_envs: 4
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  normalize: true
  policy_kwargs: {net_arch: [64, 64], log_std_init: -1.0}
ContactForce-v0:
  <<: *defaults
  env_kwargs: {action_mode: torque, frame_skip: 5}
