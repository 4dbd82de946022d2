name: ppo_residual_rand_s0
algo: ppo
seed: 0
timesteps: 200000
n_envs: 4
env_id: ContactForce-v0
env_kwargs:
  action_mode: residual
  frame_skip: 5
  task: regulation
  randomize: true
hyperparams:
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
  policy_kwargs:
    net_arch:
    - 64
    - 64
    log_std_init: -2.0
eval_freq: 5000
eval_episodes: 5
checkpoint_freq: 25000
final_eval_episodes: 0
