name: anchor_baseline_refined
seed: 107
num_seeds: 5
num_envs: 512
chunk_steps: 50
max_env_steps: 0
env:
  control_dt: 0.01
  substeps: 10
  tendon: elastic
  contact: hunt_crossley
  solver_iterations: 10
  ls_iterations: 10
  time_limit: 10.0
  termination_height: 0.6
  termination_roll_deg: 60.0
  drop_height:
    uniform:
    - 0.0
    - 0.1
  incline_forward_deg: 0.0
  incline_lateral_deg: 0.0
  incline_offset: true
  obs_noise: 0.0
  act_noise: 0.0
  obs_estimator: none
  rigid_body: auto
  reward:
    h0: 0.94
    foot_share: 0.65
    w_act: 1.0
    w_height: 16.0
    w_foot: 64.0
    w_contact: 128.0
    grf_bonus: 2.0
    normaliser: 273.0
    contact_threshold: 1.0
network:
  observer_sizes:
  - 64
  - 64
  - 64
  num_policies: 8
  policy_hidden: 256
  coordinator_hidden: 256
  per_muscle_coordination: false
  ptanh_k_min: 0.25
  ptanh_state_dependent: true
  critic_sizes:
  - 256
  - 256
  - 256
  normalize_obs: true
  precision: float32
ddpg:
  actor_lr: 0.0001
  critic_lr: 0.0003
  adam_b1: 0.9
  adam_b2: 0.999
  gamma: 0.99
  tau: 0.005
  batch_size: 4096
  buffer_size: 1000000
  warmup_steps: 0
  updates_per_step: 8
  noise: gaussian
  noise_sigma: 0.04
  ou_theta: 0.15
  max_grad_norm: 0.0
  flat_updates: true
  twin_critics: false
  target_noise: 0.0
  target_noise_clip: 0.25
  policy_delay: 1
  reward_scale: 1.0
  bc_weight: 0.0
  anchor_weight: 10.0
  n_step: 1
stages:
- name: critic_warmup
  episodes: 1000000000
  env_steps: 300000
  train:
  - critic
  cycle_policies: false
  cycle_every: 5000
  selection: stage1
  init_from: pretrained:clone_es
  tau: 0.05
- name: baseline
  episodes: 1000000000
  env_steps: 1250000
  train:
  - observers
  - policies
  - coordinator
  - ptanh
  - critic
  cycle_policies: false
  cycle_every: 5000
  selection: stage1
  init_from: ''
  tau: 0.0
- name: refine
  episodes: 1000000000
  env_steps: 550000
  train:
  - coordinator
  cycle_policies: false
  cycle_every: 5000
  selection: reward
  init_from: baseline_best_median10
  tau: 0.0
matmul_precision: highest
sweep: {}
