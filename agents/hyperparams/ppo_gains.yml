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
# The shipped gains agents' recipe: the agent observes its loop (control period, sensor delay,
# filter), the integral term is bumpless (its kfi can change without a jump in v), the pole box is
# stable on the episode's own loop on walls up to 8 K̂e (twice training's stiffest wall, 600 N/m),
# the reward adds the quadratic force error after contact (w 2, cap 20 N) on the clean-loop
# conditions only, and the step that first senses contact ends there, so that the agent decides at
# the impact, not up to 4 ms after it (README, agents/trained/README).  PPO starts at the constant
# law (0.7, 1.0, -0.3) (ζ 1.2, ωf at 0.85 of the box's log range), the best of five constant laws
# on the training's validation episodes (0.76 N against 0.92 N for the box's centre).
ContactForce-v0:
  <<: *defaults
  env_kwargs: {action_mode: gains, frame_skip: 5, observe_loop: true, gains_integral: bumpless,
               gains_stiffness_margin: 8.0, reward_force_error: 2.0, reward_force_error_cap: 20.0,
               decide_at_contact: true}
train_py:
  initial_action: [0.7, 1.0, -0.3]
  condition_env_kwargs:
    sensor_regulation: {reward_force_error: 0.0}
    sensor_tracking: {reward_force_error: 0.0}
