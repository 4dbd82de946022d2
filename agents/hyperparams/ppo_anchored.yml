# PPO on ContactForceAnchored-v0: the anchored recipe (ppo_anchored).
# rl-baselines3-zoo layout, keyed by the registered id.  The agent corrects an analytic law, the
# adaptive anchor (rcforce_gym.agents.adaptive.AdaptivePoles: the wall identified, the poles placed on it, the
# sensor tared), which train.py runs around the env (train_py: base_policy, base_scale) and the
# loaded agent runs in itself; rl_zoo3, which knows no base law, would train a plain gains agent.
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
  policy_kwargs: {net_arch: [128, 128], log_std_init: -1.0}
ContactForceAnchored-v0:
  <<: *defaults
# The action a in [−1, 1]³ moves the anchor's raw gains action by 0.15 a: each gain by up to a factor
# of about 1.4 around the identified law (whose box has a factor of 2 of stiffness to spare).  It
# trains on every evaluation condition and on the randomized hardware (on training seeds).
train_py:
  conditions: hardware
  base_policy: adaptive_poles
  base_scale: 0.15
