env:
  num_envs: 8192
  device: cuda:0
  seed: 0
  world_offset: 0
  asset: ''
  task:
    name: walk1
    penalised_legs:
    - LF
    - RF
    - RH
    target_height: 0.7
    target_speed: 0.05
    posture_axis: x
    max_tilt: 0.0
    episode_seconds: 20.0
    gap_decay: 0.999
    reward_weights:
      gap: 1.0
      angle: 0.25
      contact_penalty: -1.0
      fall: 0.0
    min_base_height: 0.25
    contact_height: 0.01
    end_on_penalised_contact: false
    penalised_contact_grace_s: 0.0
    end_on_thigh_contact: false
    failure_mode: none
    failure_window:
    - 3.0
    - 15.0
    failure_legs: null
    failure_count: 1
    failure_observed: false
    limp_damping: 1.0
  sim:
    dt: 0.005
    decimation: 4
    stiffness: 85.0
    damping: 2.0
    action_scale: 0.5
    effort_limit: 80.0
    clip_actions: 100.0
    self_collisions: true
    njmax: 512
    nconmax: 160
    solver_iterations: 4
    ls_iterations: 6
    solver_tolerance: 1.0e-06
    ls_tolerance: 0.01
    cone: elliptic
    impratio: 100.0
    cuda_graph: true
    max_joint_velocity: 1000.0
  randomization:
    enabled: true
    init_position: true
    init_position_range: 0.6
    init_yaw: true
    init_yaw_range:
    - 0.0
    - 6.283185307179586
    joint_bias: true
    joint_static_error: 0.08
    joint_dynamic_error: 0.05
    friction: true
    friction_error: 0.05
    gains: true
    gain_scale_range:
    - 0.5
    - 1.5
    mass: true
    mass_error: 0.015
    com_height: true
    com_height_error: 0.005
  action:
    mode: ours
    rmp_composition: select
    rmp_scale: 1.0
    rmp_clip: 0.5
    resolve_lambda: 0.001
    choice: learned
learner:
  num_steps_per_env: 24
  num_learning_epochs: 5
  num_mini_batches: 4
  learning_rate: 0.001
  schedule: adaptive
  desired_kl: 0.01
  min_learning_rate: 1.0e-05
  max_learning_rate: 0.01
  gamma: 0.99
  lam: 0.95
  clip_param: 0.2
  value_loss_coef: 1.0
  use_clipped_value_loss: true
  entropy_coef_continuous: 0.0
  entropy_decay_samples: 0.0
  entropy_coef_discrete: 0.01
  max_grad_norm: 1.0
  normalize_advantages: true
  actor_hidden_dims:
  - 512
  - 256
  - 128
  critic_hidden_dims:
  - 512
  - 256
  - 128
  activation: elu
  distribution: tanh
  action_bound: 2.0
  init_noise_std: 1.0
  std_mode: free
  min_std: 0.05
  max_std: 1.2
  precision: tf32
  graph_update: true
  graph_act: false
  share_actor_parameters: true
  agent_id_input: auto
  normalize_observations: true
  observation_clip: 10.0
  normalize_values: true
  value_norm_beta: 0.99
  reward_mode: team
  num_choices: 2
  save_interval: 15
run:
  method: ours
  max_samples: 100000000
  run_dir: runs/gpu_session/solver/walk1_ours_solver4-6_seed0
  progress: false
  episode_window: 100
  torch_threads: 1
