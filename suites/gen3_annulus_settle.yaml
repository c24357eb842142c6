# A second stage for the committed gen3_annulus policy (issue 13): it reaches (median 0.29 cm on 200 validation
# trials) but none of its protocol trials settles under 0.02 rad/s. At the goal it commands q_dot_d of about
# 1-1.7 rad/s on joints 1 and 2 whose sign alternates every one or two control steps (50 logged trials, after
# 20 s: mean |q_dot_d| 1.23 / 1.37 rad/s on joints 1 / 2, mean |q_dot| 0.25 / 0.22 rad/s, the error 1-5 mm): a
# chattering limit cycle that the reward does not see (the precision kernel is 0.99 at 3 mm, the velocity term
# 0.005 |q_dot|^2 is about 0.0006). The stage adds reward.action_rate_weight 0.01, -0.01 |a_t - a_(t-1)|^2 with a
# the command in units of the velocity limits: the chattering costs about 0.08 per step, the exploration noise
# (std about 0.15) about 0.003. It starts from results/policies/gen3_annulus/best.pt with its Adam state, trains
# on R4 only (the curriculum is behind it), and best.pt is chosen on 200 validation trials (seed 4711).
# Measured (8 M steps in 17:28, not committed as a policy): no validation trial settled at any of the five
# validations (iterations 400-1954), and 14 / 13 / 11 / 20 / 20 of the 200 ended more than 5 cm away (the
# committed policy: 9); the training mean of the action-rate term went from -0.028 to -0.015 per step in 700
# iterations and then stayed, with the adaptive learning rate at its 1e-5 floor for most iterations, as in every
# other second stage from a converged policy (README, issue 13). The chattering stays.
name: gen3_annulus_settle
robot: gen3
seed: 0
output: runs/gen3_annulus_settle
workspace: {shape: annular_cylinder, inner_radius: 0.45, outer_radius: 0.85, height: 0.5, angle_deg: 120, center: [0, 0, 0.30]}
curriculum:
  threshold_cm: 1.0
  window_rollouts: 128
  regions:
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
  action_rate_weight: 0.01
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
  max_env_steps: 8000000
  init_from: results/policies/gen3_annulus/best.pt
  transfer_optimizer: true
  checkpoint_interval: 100
  eval_interval: 200
  progress_interval: 10
  stop_when_final_region_passes: false
  validation_trials: 200
  validation_seed: 4711
  validation_interval: 400
evaluation: {num_robots: 32, rollouts_per_robot: 2, rollout_s: 10.0, seed: 12345, final_rollouts_per_robot: 4}
# The paper's evaluation protocol (Table I): trials uniform in R4, start by IK, run until the arm
# settles (|q_dot| < 0.02 rad/s held 0.5 s) or 30 s pass.
protocol: {trials: 1000, seed: 2024, max_time_s: 30.0, settle_speed: 0.02, settle_hold_s: 0.5, batch: 50, workers: 2}
# OSC gains of the Appendix's controllers, tuned once on 50 trials of another seed (see the README).
baselines:
  osc_v: {kappa_p: 2.0, k_d: 20.0, alpha: 0.5}
  osc_a: {kappa_p: 16.0, kappa_d: 8.0, k_d: 4.0, alpha: 1.0}
