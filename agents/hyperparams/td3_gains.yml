# TD3 on ContactForceGains-v0: the gains preset, off-policy (not shipped).
# rl-baselines3-zoo layout, keyed by the registered id (the preset sets every env argument, so
# `python -m rl_zoo3.train --algo td3 --env ContactForceGains-v0 --gym-packages rcforce_gym --conf-file
# <this file>` trains and evaluates in the same interface).  train.py resolves default <- ContactForceGains-v0
# <- its train_py block <- command-line overrides.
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
ContactForceGains-v0:
  <<: *defaults
