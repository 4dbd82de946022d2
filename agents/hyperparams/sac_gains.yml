# SAC on ContactForce-v0, action_mode=gains.  rl-baselines3-zoo layout: keyed by env id, with a
# default: block for any other env; usable as rl_zoo3.train --conf-file.  train.py resolves
# default <- ContactForce-v0 <- command-line overrides.
default: &defaults
  policy: MlpPolicy
  n_timesteps: 100000
  learning_rate: 0.0003
  buffer_size: 300000
  batch_size: 256
  gamma: 0.98
  tau: 0.02
  learning_starts: 2000
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  normalize: true
  n_envs: 1
  policy_kwargs: {net_arch: [64, 64]}
ContactForce-v0:
  <<: *defaults
  env_kwargs: {action_mode: gains, frame_skip: 10}
