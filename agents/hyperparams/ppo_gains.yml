# PPO on ContactForce-v0, action_mode=gains.  rl-baselines3-zoo layout: keyed by env id, with a
# default: block for any other env; usable as rl_zoo3.train --conf-file.  train.py resolves
# default <- ContactForce-v0 <- command-line overrides.  32 envs on the batched core; the 600 s
# time budget of train.py stops a run long before n_timesteps.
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
ContactForce-v0:
  <<: *defaults
  env_kwargs: {action_mode: gains, frame_skip: 5, observe_loop: true}
# train.py's own options (rl_zoo3 reads only the env id's block): PPO starts at the gains action
# of a fast clean-loop law, poles (ωf 434 rad/s, ζ 1.0, p 1.5 1/s), which beats RC on the 1 kHz
# scenarios as a fixed law; the agent learns where to leave it (the 500 Hz sensor loop, where that
# law never touches the wall).  From the box's centre PPO settled on slower laws.
train_py:
  initial_action: [0.9, 0.59, -0.3]
