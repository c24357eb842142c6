# Kinova Jaco (6 DoF), position and orientation: a second PPO stage on the final region from the committed
# jaco_pose policy (results/policies/jaco_pose/best.pt), whose median orientation error stays at 7 degrees
# (issue 13). What changes, and why:
# - pose.point_offset_m 0.30 instead of 0.10: the three points of the pose distance (jailer/pose.py) sit 30 cm
#   along the frame axes, so a turn of the hand moves them three times as far. With 10 cm the 1 cm threshold and
#   the precision kernel exp(-1000 |dx|^2) treated a hand turned by 5 degrees about a frame axis as a point
#   0.58 cm off (mean of the three), about as good as the position error of a good reach, and the policy's
#   evaluations stayed at a median 4-5 degrees through every run at that offset (sharper kernel included,
#   README). With 30 cm that turn counts 1.74 cm; the position error counts as before. The policy's inputs
#   (delta_p, the three point errors) grow with it; the observation normaliser adapts.
# - one region, the final one (R4 of suites/jaco_pose.yaml): the stage refines a policy that passed the
#   curriculum already, and with 30 cm the 1 cm rule (a mean over stochastic rollouts, gross misses included)
#   is not passed in 12 M steps, so it would hold the run in R1. best.pt is chosen by the periodic evaluation
#   on that region (success@1cm of the mean point distance at 30 cm, then the mean).
# - the training starts and the joint-limit term of suites/jaco_reach.yaml (a tenth of the rollouts start at
#   home, three tenths at rest at an IK solution of the region; 0.2 within 0.2 rad of a limit), the overlapped
#   runner, and the whole budget: 24 M steps (a scratch copy with 12 M, the same run to its last iteration, as
#   training is deterministic, was still improving at its end).
# Validation (bench sequential suites/jaco_pose_fine.yaml --seed 4711: 32 arms x 8 chained goals from home; the
# robots table reports seed 4242): see the README, Orientation.
name: jaco_pose_fine
robot: jaco
seed: 0
output: runs/jaco_pose_fine
pose: {point_offset_m: 0.30, max_angle_deg: 20.0}
workspace: {shape: partial_torus, major_radius: 0.45, minor_radius: 0.30, angle_deg: 180, center: [0, 0, 0.2755]}
curriculum:
  threshold_cm: 1.0
  window_rollouts: 128
  regions:
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.30, angle_deg: 180, center: [0, 0, 0.2755]}
env: {num_robots: 128, workers: 2, dt: 0.01, substeps: 1, rollout_s: 8.0, reset_distance: 0.8,
      start_home_share: 0.1, start_random_share: 0.3}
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
  hidden_dims: [128, 128, 128]
  activations: [tanh, tanh, elu]
  overlap: true
  policy_lag: 1
training:
  max_env_steps: 24000000
  checkpoint_interval: 100
  eval_interval: 200
  progress_interval: 10
  stop_when_final_region_passes: false
  init_from: results/policies/jaco_pose/best.pt
  transfer_std: 0.25
evaluation: {num_robots: 32, rollouts_per_robot: 2, rollout_s: 10.0, seed: 12345, final_rollouts_per_robot: 4}
protocol: {trials: 1000, seed: 2024, max_time_s: 30.0, settle_speed: 0.02, settle_hold_s: 0.5, batch: 50, workers: 2}
baselines:
  osc_v: {kappa_p: 2.0, k_d: 20.0, alpha: 0.5}
  osc_a: {kappa_p: 16.0, kappa_d: 8.0, k_d: 4.0, alpha: 1.0}
