name: rpf_residual_s0
algo: ppo
seed: 0
timesteps: 10000000
time_budget_s: 600.0
n_envs: 32
env_id: ContactForce-v0
env_kwargs:
  action_mode: residual
  frame_skip: 5
  residual_base: poles
  residual_scale: 10
  residual_contact_scale: 500
  gains_stiffness_margin: 8
  observe_loop: true
  decide_at_contact: true
  poles_base_action:
  - 1.0
  - 1.0
  - -0.3
conditions:
- name: regulation
  share: 0.3
  env_kwargs:
    task: regulation
    randomize:
      wall_position:
      - 1.1
      - 1.25
      wall_stiffness:
      - 50.0
      - 600.0
      force_target:
      - 10.0
      - 20.0
      force_noise_std:
      - 0.0
      - 0.05
      start_offset: 0.05
- name: tracking
  share: 0.3
  env_kwargs:
    task: tracking
    randomize:
      wall_position:
      - 1.1
      - 1.25
      wall_stiffness:
      - 50.0
      - 600.0
      force_target:
      - 10.0
      - 20.0
      force_noise_std:
      - 0.0
      - 0.05
      start_offset: 0.05
- name: torque_limited_regulation
  share: 0.1
  env_kwargs:
    task: regulation
    randomize:
      wall_position:
      - 1.1
      - 1.25
      wall_stiffness:
      - 50.0
      - 600.0
      force_target:
      - 10.0
      - 20.0
      force_noise_std:
      - 0.0
      - 0.05
      start_offset: 0.05
    torque_limit: 100.0
- name: torque_limited_tracking
  share: 0.1
  env_kwargs:
    task: tracking
    randomize:
      wall_position:
      - 1.1
      - 1.25
      wall_stiffness:
      - 50.0
      - 600.0
      force_target:
      - 10.0
      - 20.0
      force_noise_std:
      - 0.0
      - 0.05
      start_offset: 0.05
    torque_limit: 100.0
- name: sensor_regulation
  share: 0.1
  env_kwargs:
    task: regulation
    randomize:
      wall_position:
      - 1.1
      - 1.25
      wall_stiffness:
      - 50.0
      - 600.0
      force_target:
      - 10.0
      - 20.0
      force_noise_std:
      - 0.0
      - 0.1
      start_offset: 0.05
      sensor_delay:
      - 0
      - 2
      force_filter_hz:
      - 100.0
      - 1000.0
      force_bias:
      - -0.02
      - 0.02
    control_frequency: 500.0
- name: sensor_tracking
  share: 0.1
  env_kwargs:
    task: tracking
    randomize:
      wall_position:
      - 1.1
      - 1.25
      wall_stiffness:
      - 50.0
      - 600.0
      force_target:
      - 10.0
      - 20.0
      force_noise_std:
      - 0.0
      - 0.1
      start_offset: 0.05
      sensor_delay:
      - 0
      - 2
      force_filter_hz:
      - 100.0
      - 1000.0
      force_bias:
      - -0.02
      - 0.02
    control_frequency: 500.0
hyperparams:
  policy: MlpPolicy
  n_steps: 128
  batch_size: 1024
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
    log_std_init: -1.0
eval_freq: 200000
validation_episodes: 4
final_eval_episodes: 0
