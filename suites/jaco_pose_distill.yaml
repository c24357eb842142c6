# A second stage for the committed jaco_pose policy (issue 13): it ends a median 0.81 cm and 16.7 +- 31.9 deg
# off on the robots table (aim: 0.5 cm and 3 deg). This stage distils (DAgger, training.distill) from the
# resolved-rate controller with pose rows (baselines.avoid without obstacles; jailer/controllers/avoid.py
# pose_task: J_k q_dot = kappa dp_k for the three points of jailer/pose.py) where it does better than the
# policy, and keeps the policy's labels elsewhere:
# - goal_margin 0.05: within 5 cm (mean point distance) of the goal pose the label is the controller's alone,
#   blended out to 10 cm; the controller alone in this environment (64 chained 8 s rollouts) ends a median
#   0.00 cm and 0.00 deg off, but 9 of the 64 miss by 1-12 cm: turns of 59-148 deg between chained goals and
#   the Jaco's wrist singularity (joints 4 and 6 aligned), so it is no label far from the goal;
# - limit_margin 0.3: near a joint limit the label is the controller's too.
# The training starts of suites/jaco_reach.yaml (a tenth at home, three tenths at rest at an IK solution) are
# added, so the distillation visits home, where the robots table starts.
# 2 M robot-steps in 4 rounds from results/policies/jaco_pose/best.pt, no PPO after (max_env_steps 0).
# Measured (2026-12-21, a copy of this suite with absolute paths, 1:02:38 beside another run; policy-driven
# rollouts ended by the 0.8 m reset in 8.3 / 4.4 / 3.2 % of rounds 2-4, fit loss 0.027 at the end), on the
# robots table's protocol with a validation seed (32 arms from home x 8 chained goals, seed 4711, not the
# table's 4242), against the committed jaco_pose policy: median position error 0.55 cm (0.71), median
# orientation error 1.7 deg (7.2), goals within 1 cm and 5 deg 64 % (33 %), but mean position error 12.4 cm
# (4.6) and mean orientation error 26.6 deg (12.7): fewer misses, grosser ones. The misses follow the turn a
# chained goal needs: 20 / 22 / 38 / 74 % of the goals needing 0-30 / 30-60 / 60-90 / over 90 deg (the
# committed policy 57 / 68 / 68 / 81 %, with smaller errors), and 34 of the 94 end with joint 2 or 3 (or 5)
# within 0.05 rad of a limit. Not committed as a policy: the robots table's pose row stays jaco_pose.
# With far_margin 0.05 as well (beyond 10 cm the controller's label alone: every label at least half the controller's)
# and the clamped controller (baselines.avoid.limit_clamp 0.02, which lifts the controller alone in this environment
# from 85.9 to 93.8 % of 96 chained rollouts within 1 cm), 2 M steps (51:44 beside another run, 2026-12-21): median
# position error 0.88 cm, median orientation error 3.6 deg, means 4.20 cm and 13.6 deg, 55 % of the goals within
# 1 cm (same validation protocol); its fit ended at 0.056 (0.027 without far_margin): the pose law's labels far
# from the goal are what the network fits worst. Not committed either.
# The first stage (suites/jaco_pose.yaml):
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
name: jaco_pose_distill
robot: jaco
seed: 0
output: runs/jaco_pose_distill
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
env: {num_robots: 128, workers: 2, dt: 0.01, substeps: 1, rollout_s: 8.0, reset_distance: 0.8, start_home_share: 0.1, start_random_share: 0.3}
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
  overlap: false  # collect then update, as its committed runs did (the default is the overlapped loop)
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
  max_env_steps: 0
  distill: {env_steps: 2000000, rounds: 4, batch_size: 2048, epochs: 8, fit_threads: 2, limit_margin: 0.3, goal_margin: 0.05}
  stop_when_final_region_passes: false
  checkpoint_interval: 100
  eval_interval: 200
  progress_interval: 10
  init_from: results/policies/jaco_pose/best.pt
  transfer_std: 0.25
evaluation: {num_robots: 32, rollouts_per_robot: 2, rollout_s: 10.0, seed: 12345, final_rollouts_per_robot: 4}
# The protocol of Table I (IK start, settle or 30 s) is for position goals; `bench eval` refuses pose
# suites, whose figures are the final sequential evaluation's (32 arms x 4 goals, no resets).
protocol: {trials: 1000, seed: 2024, max_time_s: 30.0, settle_speed: 0.02, settle_hold_s: 0.5, batch: 50, workers: 2}
# OSC gains of the Appendix's controllers, tuned once on 50 trials of another seed (see the README).
baselines:
  osc_v: {kappa_p: 2.0, k_d: 20.0, alpha: 0.5}
  osc_a: {kappa_p: 16.0, kappa_d: 8.0, k_d: 4.0, alpha: 1.0}
