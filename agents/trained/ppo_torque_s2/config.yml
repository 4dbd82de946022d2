name: ppo_torque_s2
algo: ppo
seed: 2
timesteps: 10000000
time_budget_s: 600.0
n_envs: 32
env_id: ContactForceTorque-v1
env_kwargs:
  action_mode: torque
  frame_skip: 10
  rated_authority: true
conditions:
- name: rated_regulation
  share: 0.15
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
    actuator: franka_research_3
    tool_mass: 0.1
    force_noise_rating: 0.05
    tare_force: true
- name: rated_tracking
  share: 0.15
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
    actuator: franka_research_3
    tool_mass: 0.1
    force_noise_rating: 0.05
    tare_force: true
- name: rated_sensor_regulation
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
      force_drift:
      - -0.02
      - 0.02
    control_frequency: 500.0
    actuator: franka_research_3
    tool_mass: 0.1
    force_noise_rating: 0.05
    tare_force: true
- name: rated_sensor_tracking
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
      force_drift:
      - -0.02
      - 0.02
    control_frequency: 500.0
    actuator: franka_research_3
    tool_mass: 0.1
    force_noise_rating: 0.05
    tare_force: true
- name: rated_hardware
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
      start_offset: 0.05
      sensor_delay:
      - 0
      - 2
      force_filter_hz:
      - 100.0
      - 1000.0
      force_bias:
      - -0.05
      - 0.05
      force_noise_std:
      - 0.0
      - 0.05
      force_drift:
      - -0.02
      - 0.02
      payload:
      - 0.0
      - 0.5
      link_mass_scale:
      - 0.9
      - 1.1
      friction_scale:
      - 0.5
      - 2.0
      viscous_friction:
      - 0.0
      - 0.1
      torque_constant_scale:
      - 0.9
      - 1.1
    actuator: franka_research_3
    tool_mass: 0.1
    force_noise_rating: 0.05
    tare_force: true
- name: rated_tilted_regulation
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
      wall_normal_angle:
      - -0.45
      - 0.45
    actuator: franka_research_3
    tool_mass: 0.1
    force_noise_rating: 0.05
    tare_force: true
- name: rated_tilted_tracking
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
      wall_normal_angle:
      - -0.45
      - 0.45
    actuator: franka_research_3
    tool_mass: 0.1
    force_noise_rating: 0.05
    tare_force: true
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
eval_freq: null
eval_seconds: 60.0
validation: development
validation_episodes: 102
final_eval_episodes: 0
