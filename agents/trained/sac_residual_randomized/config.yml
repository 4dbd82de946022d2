name: sac_residual_regulation_rand_s0
algo: sac
seed: 0
timesteps: 100000
n_envs: 1
env_id: ContactForce-v0
env_kwargs:
  action_mode: residual
  frame_skip: 5
  task: regulation
  randomize: true
hyperparams:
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
  policy_kwargs:
    net_arch:
    - 64
    - 64
eval_freq: 5000
eval_episodes: 5
checkpoint_freq: 25000
final_eval_episodes: 0
