# Baxter, right arm (7 DoF; left arm, head and fingers held), reaching in the paper's 30 x 40 x 30 cm
# box (Sec. III-C, Fig. 2b) with a nested-box curriculum ("a similar strategy" to the Jaco's).
# Coordinates are the URDF's base frame (x forward, y left, z up; the right shoulder's s0 axis is at
# x = 0.064, y = -0.259, its s1 axis 0.40 m up). The box, x 0.45..0.75, y -0.45..-0.05, z -0.10..0.20,
# is centred on the home pose's gripper point (0.60, -0.25, 0.05), in front of the right shoulder and
# 20-50 cm below it: damped-least-squares IK from home reaches 300 of 300 uniform samples within
# 1 mm, and holding any of those solutions takes at most 78 % of the s1 effort against gravity
# (the URDF has no gravity springs; farther out the 50 N.m of s1 no longer carry the arm).
name: baxter_box
robot: baxter
seed: 0
output: runs/baxter_box
workspace: {shape: box, center: [0.60, -0.25, 0.05], size: [0.30, 0.40, 0.30]}
# Four boxes about the same centre, each containing the one before: edges 1/2, then 2/3 to 3/4, then
# 5/6 to 7/8 of the final box's, then the whole box, as the Jaco's tori grow to the full workspace.
curriculum:
  threshold_cm: 1.0
  window_rollouts: 128
  regions:
    - {shape: box, center: [0.60, -0.25, 0.05], size: [0.15, 0.20, 0.15]}
    - {shape: box, center: [0.60, -0.25, 0.05], size: [0.20, 0.30, 0.20]}
    - {shape: box, center: [0.60, -0.25, 0.05], size: [0.25, 0.35, 0.25]}
    - {shape: box, center: [0.60, -0.25, 0.05], size: [0.30, 0.40, 0.30]}
# The paper's rollouts: 8 s at 0.01 s. Two boxed points are at most 0.58 m apart, so the 0.8 m reset
# only fires when the arm runs away from its goal.
# Every evaluation starts at home, which chained rollouts never revisit: the first run's arms drove
# s1 and e0 into their limits from there. So 20 % of the rollouts start at home and 30 % at the
# protocol's IK starts, a joint-limit term keeps the joints off their stops, and a small L1 pull to
# the home posture keeps the 7-joint null space from drifting (issue 13).
env: {num_robots: 128, workers: 2, dt: 0.01, substeps: 1, rollout_s: 8.0, reset_distance: 0.8,
      start_home_share: 0.2, start_random_share: 0.3}
# The reward of jaco_reach (eq. 2 with lambda_err = 20, lambda_eff lowered to 0.0005, plus the sharp
# precision kernel, a small L2 distance term and a joint-speed penalty); see that suite for why.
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
  posture_weight: 0.02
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
# 4 M robot-steps (about 20 min here), all of them spent: a first run that stopped as soon as the full
# box passed the 1 cm rule (1.14 M steps, every region passed) left best.pt chosen from two evaluations,
# and that policy drove 9 of 32 arms from home into the s1 and e0 joint limits, where they stayed
# (30-50 cm errors for every later goal); training arms seldom stand at home. Training on lets the
# evaluation-based best.pt, whose evaluation starts every arm at home, be chosen from nine evaluations.
training:
  max_env_steps: 6000000
  checkpoint_interval: 100
  eval_interval: 100
  progress_interval: 10
  stop_when_final_region_passes: false
# Sequential goals from home without resets, as the real Baxter was tested (0.9 +- 0.6 cm).
evaluation: {num_robots: 32, rollouts_per_robot: 2, rollout_s: 10.0, seed: 12345, final_rollouts_per_robot: 8}
# The paper's Table I protocol, as for the Jaco: trials uniform in the final box, start by IK.
# The OSC baselines keep the schema's gains (tuned on the Jaco, not on the Baxter).
protocol: {trials: 1000, seed: 2024, max_time_s: 30.0, settle_speed: 0.02, settle_hold_s: 0.5, batch: 50, workers: 2}
