name: jaco_obstacles
robot: jaco
seed: 0
output: runs/ens2mc
workspace:
  shape: partial_torus
  major_radius: 0.45
  minor_radius: 0.3
  angle_deg: 180
  center:
  - 0
  - 0
  - 0.2755
curriculum:
  threshold_cm: 1.0
  window_rollouts: 128
  regions:
  - shape: partial_torus
    major_radius: 0.45
    minor_radius: 0.15
    angle_deg: 90
    center:
    - 0
    - 0
    - 0.2755
  - shape: partial_torus
    major_radius: 0.45
    minor_radius: 0.2
    angle_deg: 120
    center:
    - 0
    - 0
    - 0.2755
  - shape: partial_torus
    major_radius: 0.45
    minor_radius: 0.3
    angle_deg: 120
    center:
    - 0
    - 0
    - 0.2755
  - shape: partial_torus
    major_radius: 0.45
    minor_radius: 0.3
    angle_deg: 180
    center:
    - 0
    - 0
    - 0.2755
env:
  num_robots: 128
  workers: 1
  dt: 0.01
  substeps: 1
  rollout_s: 8.0
  reset_distance: 0.8
  start_home_share: 0.1
  start_random_share: 0.3
reward:
  lambda_err: 20.0
  lambda_eff: 0.0005
  precision_weight: 1.0
  lambda_precision: 1000.0
  distance_weight: 0.2
  velocity_weight: 0.005
  action_excess_weight: 0.0
  joint_limit_weight: 0.2
  joint_limit_margin: 0.2
ppo:
  num_steps_per_env: 32
  learning_rate: 0.001
  schedule: adaptive
  desired_kl: 0.01
  gamma: 0.99
  lam: 0.95
  entropy_coef: 0.005
  num_learning_epochs: 5
  num_mini_batches: 4
  init_std: 0.5
  hidden_dims:
  - 256
  - 256
  - 256
  activations:
  - tanh
  - tanh
  - elu
  overlap: true
  policy_lag: 1
training:
  max_env_steps: 0
  distill:
    env_steps: 2000000
    rounds: 4
    batch_size: 2048
    epochs: 8
    fit_threads: 1
    teacher_blend:
    - 0.5
    - 1.0
    far_margin: 0.05
    far_policy: results/policies/jaco_reach_distill/best.pt
    members:
    - teacher_share_decay: 0.25
    - teacher_share_decay: 0.25
      teacher_repulsion: damper
      teacher_safety_gap: 0.035
    - teacher_share_decay: 0.25
      teacher_repulsion: damper
      teacher_safety_gap: 0.025
    concurrent_members: 2
  checkpoint_interval: 100
  eval_interval: 200
  progress_interval: 10
  stop_when_final_region_passes: false
  init_from: results/policies/jaco_reach/best.pt
  transfer_std: 0.25
evaluation:
  num_robots: 32
  rollouts_per_robot: 2
  rollout_s: 10.0
  seed: 12345
  final_rollouts_per_robot: 4
protocol:
  trials: 1000
  seed: 2024
  max_time_s: 30.0
  settle_speed: 0.02
  settle_hold_s: 0.5
  batch: 50
  workers: 2
  blocking_trials: 200
baselines:
  osc_v:
    kappa_p: 2.0
    k_d: 20.0
    alpha: 0.5
  osc_a:
    kappa_p: 16.0
    kappa_d: 8.0
    k_d: 4.0
    alpha: 1.0
  avoid:
    influence: 0.05
obstacles:
  count_min: 1
  count_max: 3
  radius: 0.08
  clearance: 0.05
  lambda_obs: 0.1
  d_max: 0.05
  observe_clip: 0.3
  friction: 1.0
  blocking_share: 0.5
  penetration_penalty: 5.0
  end_rollout_on_penetration: true
  observe_centers: true
