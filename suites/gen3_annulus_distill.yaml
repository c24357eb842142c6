# A second stage for the committed gen3_annulus policy (issue 13): it reaches (median 0.32 cm on 200
# validation trials, seed 4711) but none of its protocol trials settles under 0.02 rad/s: at the goal it
# commands q_dot_d of 1.2-1.4 rad/s on joints 1 and 2 whose sign flips on 57-82 % of the control steps
# (suites/gen3_annulus_settle.yaml: an action-rate term did not stop it), and 9 of the 200 end more than
# 5 cm away. This stage distils (DAgger, training.distill) from the resolved-rate controller
# (baselines.avoid, here without obstacles: kappa 4/s, null-space pull to home, clamped at the joint
# limits; alone on the 200 validation trials: 100 %, 0.01 cm, all settled):
# - goal_margin 0.05: within 5 cm of the goal the label is the controller's alone (blended out to 10 cm),
#   which comes to rest;
# - far_margin 0.05: beyond 10 cm from the goal the label is the controller's alone too (blended out to
#   5 cm), where the start policy's gross failures begin;
# - limit_margin 0.3: near a joint limit the label is the controller's too.
# With both margins every label is at least half the controller's: this is close to cloning it outright.
# 2 M robot-steps in 4 rounds from results/policies/gen3_annulus/best.pt, no PPO after (max_env_steps 0);
# best.pt is the distilled policy, validated on 200 protocol trials (seed 4711).
# Measured on those validation trials (the committed run, 10:05): success@1cm 100 %, mean 0.12 cm, all
# settled. Before (goal_margin and limit_margin only, the unclamped controller, 14:12): settled 95.0 %
# (the start policy 0 %), success@1cm 95.0 % (95.5 %), median 0.21 cm (0.32), mean 3.32 cm (2.73), 10
# trials above 5 cm (the start policy 9, seven of them the same trials), far from the goal, where the
# labels were the start policy's. With the share 1 - d/margin near the goal (the start policy's label
# leaking in at a few per cent): settled 5 %, the command still flipping sign on 85-90 % of steps.
# Reward, PPO and protocol as in suites/jaco_reach.yaml.
name: gen3_annulus_distill
robot: gen3
seed: 0
output: runs/gen3_annulus_distill
workspace: {shape: annular_cylinder, inner_radius: 0.45, outer_radius: 0.85, height: 0.5, angle_deg: 120, center: [0, 0, 0.30]}
curriculum:
  threshold_cm: 1.0
  window_rollouts: 128
  regions:
    - {shape: annular_cylinder, inner_radius: 0.45, outer_radius: 0.65, height: 0.2, angle_deg: 40, center: [0, 0, 0.40]}
    - {shape: annular_cylinder, inner_radius: 0.45, outer_radius: 0.75, height: 0.3, angle_deg: 80, center: [0, 0, 0.35]}
    - {shape: annular_cylinder, inner_radius: 0.45, outer_radius: 0.85, height: 0.5, angle_deg: 80, center: [0, 0, 0.30]}
    - {shape: annular_cylinder, inner_radius: 0.45, outer_radius: 0.85, height: 0.5, angle_deg: 120, center: [0, 0, 0.30]}
# As for the Baxter (issue 13): 20 % home and 30 % IK starts, a joint-limit term, and a small L1 pull
# to the home posture, so that the seventh joint's null space does not drift and the arm comes to
# rest (the first run's protocol trials never settled under 0.02 rad/s).
env: {num_robots: 128, workers: 2, dt: 0.01, substeps: 1, rollout_s: 8.0, reset_distance: 0.8,
      start_home_share: 0.2, start_random_share: 0.3}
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
  policy_lag: 1  # the lagged overlap its committed policy was trained with (policy_lag 0 is the default)
training:
  max_env_steps: 0
  distill: {env_steps: 2000000, rounds: 4, batch_size: 2048, epochs: 8, fit_threads: 2, goal_margin: 0.05, limit_margin: 0.3, far_margin: 0.05}
  init_from: results/policies/gen3_annulus/best.pt
  checkpoint_interval: 100
  eval_interval: 200
  progress_interval: 10
  stop_when_final_region_passes: false
  validation_trials: 200
  validation_seed: 4711
  validation_interval: 600
evaluation: {num_robots: 32, rollouts_per_robot: 2, rollout_s: 10.0, seed: 12345, final_rollouts_per_robot: 4}
# The paper's evaluation protocol (Table I): trials uniform in R4, start by IK, run until the arm
# settles (|q_dot| < 0.02 rad/s held 0.5 s) or 30 s pass.
protocol: {trials: 1000, seed: 2024, max_time_s: 30.0, settle_speed: 0.02, settle_hold_s: 0.5, batch: 50, workers: 2}
# OSC gains of the Appendix's controllers, tuned once on 50 trials of another seed (see the README).
baselines:
  osc_v: {kappa_p: 2.0, k_d: 20.0, alpha: 0.5}
  osc_a: {kappa_p: 16.0, kappa_d: 8.0, k_d: 4.0, alpha: 1.0}
  avoid: {limit_clamp: 0.02}
