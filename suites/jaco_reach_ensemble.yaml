# Table I's "policy_ensemble" row (issue 13): the mean action of two students of suites/jaco_reach_distill.yaml
# (jailer.policy.PolicyEnsemble, training.distill.members): that suite's own 4 M-step, 16-round distillation
# (members/0, the "policy_distilled" row's student) and the same distillation in 8 rounds (members/1, the
# student committed as that row until 2026-12-21 evening). Every setting below is jaco_reach_distill's; the
# header of that suite records how its distillation was chosen.
# Why (2026-12-23): the two students miss different trials (their Table I misses above 5 cm: 16 rounds trials 257,
# 266, 320, 963; 8 rounds 572, 732, 978), so where one takes a wrong branch the other pulls the mean back. Validation,
# 1000 protocol trials each of seeds 4711 / 4713 / 4715 / 4717 / 4719 (`bench eval` on copies of this suite with
# protocol.seed S; never Table I's 2024), success@1cm / mean / median / p99 / trials above 5 cm over the 5000:
# - the ensemble: 98.98 % / 0.13 cm / 0.10 cm / 1.02 cm / 3 (5.3, 5.6, 6.6 cm; per seed 98.5 / 99.1 / 99.0 / 99.3 /
#   99.0 %, 0 / 1 / 0 / 1 / 1 above 5 cm);
# - members/0 alone (the policy_distilled row): 98.7 % / 0.20 / 0.14 / 1.57 / 7 (seed 4711 rerun here to the digit);
# - members/1 alone: 98.52 % / 0.21 / 0.12 / 1.55 / 15 (up to 24 cm);
# - the 8-round student with the 2 M-step, 4-round one (the row's student until 2026-12-21 afternoon; 11:31, so the
#   pair would train in 41 min): 99.00 % / 0.19 / 0.15 / 0.96 / 7 (one 59.6 cm). Its rounds are the 8-round run's
#   first four to the last digit, so the two students err alike. Rule fixed before it was run: prefer it for its
#   training time with at most 3 above 5 cm and a mean within 0.02 cm of this pair's; it has neither.
# Rerun check (2026-12-24, after Table I): the 8-round student trained again on an AVX2 machine (25:59; another
# student of the recipe: round 2's loss before the fit 0.2182 against 0.2129) scores 98.66 % / 0.22 / 0.15 / 1.35 / 6
# alone (up to 59 cm) and 98.98 % / 0.14 / 0.11 / 1.00 / 2 (5.7, 8.1 cm) with members/0: the gain is not one lucky
# pair.
# Committed as better than members/0 on every one of these figures over the 5000 (decided on validation alone, before
# Table I was run). Training: the members one after the other, each with two simulation workers and two fit
# threads as it was trained (46:33 and 29:34 on the machine that trained them; two at a time with those settings ran
# slower than one after the other, suites/jaco_obstacles.yaml). The committed members are those two runs of
# suites/jaco_reach_distill.yaml (their summary.json keep that suite's hash); their suite.yaml is this file, as an
# ensemble run writes it, and today's code gives their first DAgger rounds to the last digit (README, Table I).
name: jaco_reach_ensemble
robot: jaco
seed: 0
output: runs/jaco_reach_ensemble
workspace: {shape: partial_torus, major_radius: 0.45, minor_radius: 0.30, angle_deg: 180, center: [0, 0, 0.2755]}
curriculum:
  threshold_cm: 1.0
  window_rollouts: 128
  regions:
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.15, angle_deg: 90, center: [0, 0, 0.2755]}
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.20, angle_deg: 120, center: [0, 0, 0.2755]}
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.30, angle_deg: 120, center: [0, 0, 0.2755]}
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.30, angle_deg: 180, center: [0, 0, 0.2755]}
# Rollouts chain as in the paper, except that 10 % start back at home and 30 % at rest at an IK
# solution for a point of the current region (the protocol's starts): the policy then sees the
# postures it is evaluated from, not only those it leaves behind (issue 13).
env: {num_robots: 128, workers: 2, dt: 0.01, substeps: 1, rollout_s: 8.0, reset_distance: 0.8,
      start_home_share: 0.1, start_random_share: 0.3, start_branch_share: 0.3}
# The paper's eq. 2 (lambda_err = 20) plus named extras: exp(-20 |dx|^2) is nearly flat inside 5 cm,
# so a sharp precision kernel exp(-1000 |dx|^2) is added; lambda_eff is lowered from 0.005 to 0.0005
# (at 0.005 runs collapsed to joints parked at their limits); a small L2 distance term gives a gradient
# far from the goal, and a small joint-speed penalty asks the arm to come to rest at the goal.
# A joint-limit term (0.2 per bounded joint at its limit, fading to 0 at 0.2 rad from it) keeps
# joints 3 and 5 out of the limits where the first policy's gross failures were trapped.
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
  policy_lag: 1  # the lagged overlap its committed policy was trained with (policy_lag 0 is the default)
# No PPO after the distillation; best.pt is the distilled policy, validated on 500 protocol trials of
# the validation seed (never Table I's).
training:
  max_env_steps: 0
  distill: {env_steps: 4000000, rounds: 16, batch_size: 2048, epochs: 8, fit_threads: 2, limit_margin: 0.3, goal_margin: 0.05, far_margin: 0.05,
            members: [{rounds: 8}]}
  init_from: results/policies/jaco_reach/best.pt
  checkpoint_interval: 100
  eval_interval: 200
  progress_interval: 10
  stop_when_final_region_passes: false
  validation_trials: 500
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
