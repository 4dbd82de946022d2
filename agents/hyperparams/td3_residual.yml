# TD3 on ContactForce-v0, action_mode=residual (rl-baselines3-zoo layout; see sac_residual.yml).
default: &defaults
  policy: MlpPolicy
  n_timesteps: 100000
  learning_rate: 0.001
  buffer_size: 300000
  batch_size: 256
  gamma: 0.98
  learning_starts: 2000
  train_freq: 1
  gradient_steps: 1
  noise_type: normal
  noise_std: 0.1
  normalize: true
  n_envs: 1
  policy_kwargs: {net_arch: [64, 64]}
ContactForce-v0:
  <<: *defaults
  env_kwargs: {action_mode: residual, frame_skip: 5}
