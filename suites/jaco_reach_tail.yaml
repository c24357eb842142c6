# A second stage for the committed jaco_reach policy (issue 13): the tail of gross failures in Table I comes from
# the protocol's rare starts. Its starts are solved by damped least squares IK seeded at home and, where that fails,
# from random angles; 23 of the 1000 Table I starts then lie on branches the policy hardly ever saw (joint 3 beyond
# 5 rad or joint 2 below 2 rad), and 11 of those 23 trials end more than 5 cm away: 11 of the 15 gross failures
# (2 of the other 4 start within 0.2 m of the base axis). env.start_branch_share restarts a share of the rollouts
# at IK solutions found from random angles, 58 % of which lie on those branches (home-seeded: 1.5 %).
# The stage starts from results/policies/jaco_reach/best.pt with its Adam state (training.transfer_optimizer) and
# trains on R4 only (the curriculum is behind it); best.pt is chosen on 500 validation trials (seed 4711).
# Measured (results/policies/jaco_reach_tail/, 10 M steps in 34:48): validation 2-9 trials above 5 cm of 500 over
# the run (the committed jaco_reach policy: 5), best.pt at iteration 400; Table I (row policy_branch_starts) 98.6 %,
# 0.80 cm, 14 trials above 5 cm, 14 of the same 15 as the jaco_reach policy: the tail did not move. The training
# rollouts from branch starts still ended 8-11 cm from their goals on average at the end of the budget. With seed: 1
# (6 M steps in 23:01, best.pt at iteration 800): Table I's trials 98.4 %, 1.23 cm, 16 trials above 5 cm.
name: jaco_reach_tail
robot: jaco
seed: 0
output: runs/jaco_reach_tail
workspace: {shape: partial_torus, major_radius: 0.45, minor_radius: 0.30, angle_deg: 180, center: [0, 0, 0.2755]}
curriculum:
  threshold_cm: 1.0
  window_rollouts: 128
  regions:
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.30, angle_deg: 180, center: [0, 0, 0.2755]}
# Rollouts chain as in the paper, except that 10 % start back at home, 30 % at rest at an IK solution
# (home-seeded, the protocol's starts) and 30 % at an IK solution of any branch (start_branch_share).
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
# 10 M steps of the stage; best.pt is the checkpoint that does best on 500 protocol trials of a
# validation seed of their own (never Table I's).
training:
  max_env_steps: 10000000
  init_from: results/policies/jaco_reach/best.pt
  transfer_optimizer: true
  checkpoint_interval: 100
  eval_interval: 200
  progress_interval: 10
  stop_when_final_region_passes: false
  validation_trials: 500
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
