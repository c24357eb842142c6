# Kinova Jaco (6 DoF) reaching a position and an orientation (issue 6, item 3; paper Sec. II-B): the
# reward's delta_x is the sum of the distances of three points 10 cm along the goal frame's x, y and z
# axes to the same points of the hand frame (jailer/pose.py). The paper reports no orientation
# experiment ("all experiments ... without regard for orientation"), so there is no target figure.
# Our choices, written down in jailer/pose.py: the policy sees the position error and the three point
# errors (27 inputs); the curriculum threshold (1 cm) applies to the mean point distance; goal
# orientations are the home hand orientation turned to face the goal's azimuth, then turned at random
# by up to 20 degrees (farther turns leave the Jaco's 6 joints without a solution at the torus' edges).
# Training starts from the committed reaching policy, its first layer widened with zero weights for the
# nine new inputs (it starts as the reaching policy), through the same four regions.
# The final evaluation reports the position error (cm) and orientation error (degrees).
name: jaco_pose
robot: jaco
seed: 0
output: runs/jaco_pose
pose: {point_offset_m: 0.10, max_angle_deg: 20.0}
workspace: {shape: partial_torus, major_radius: 0.45, minor_radius: 0.30, angle_deg: 180, center: [0, 0, 0.2755]}
curriculum:
  threshold_cm: 1.0
  window_rollouts: 128
  regions:
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.15, angle_deg: 90, center: [0, 0, 0.2755]}
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.20, angle_deg: 120, center: [0, 0, 0.2755]}
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.30, angle_deg: 120, center: [0, 0, 0.2755]}
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.30, angle_deg: 180, center: [0, 0, 0.2755]}
env: {num_robots: 128, workers: 2, dt: 0.01, substeps: 1, rollout_s: 8.0, reset_distance: 0.8}
# The paper's eq. 2 (lambda_err = 20) plus named extras: exp(-20 |dx|^2) is nearly flat inside 5 cm,
# so a sharp precision kernel exp(-1000 |dx|^2) is added; lambda_eff is lowered from 0.005 to 0.0005
# (at 0.005 runs collapsed to joints parked at their limits); a small L2 distance term gives a gradient
# far from the goal, and a small joint-speed penalty asks the arm to come to rest at the goal.
reward:
  lambda_err: 20.0
  lambda_eff: 0.0005
  precision_weight: 1.0
  lambda_precision: 1000.0
  distance_weight: 0.2
  velocity_weight: 0.005
  action_excess_weight: 0.0
ppo:
  overlap: false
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
  hidden_dims: [128, 128, 128]
  activations: [tanh, tanh, elu]
training:
  max_env_steps: 10000000
  checkpoint_interval: 100
  eval_interval: 200
  progress_interval: 10
  stop_when_final_region_passes: true
  init_from: results/policies/jaco_reach/best.pt
  transfer_std: 0.25
evaluation: {num_robots: 32, rollouts_per_robot: 2, rollout_s: 10.0, seed: 12345, final_rollouts_per_robot: 4}
# The protocol of Table I (IK start, settle or 30 s) is for position goals; `bench eval` refuses pose
# suites, whose figures are the final sequential evaluation's (32 arms x 4 goals, no resets).
protocol: {trials: 1000, seed: 2024, max_time_s: 30.0, settle_speed: 0.02, settle_hold_s: 0.5, batch: 50, workers: 2}
# OSC gains of the Appendix's controllers, tuned once on 50 trials of another seed (see the README).
baselines:
  osc_v: {kappa_p: 2.0, k_d: 20.0, alpha: 0.5}
  osc_a: {kappa_p: 16.0, kappa_d: 8.0, k_d: 4.0, alpha: 1.0}
