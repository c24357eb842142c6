# The paper's own obstacle setting (Sec. III-C, Table II), kept beside suites/jaco_obstacles.yaml (ours):
# suites/jaco_obstacles.yaml as it was before issue 14. The committed policy results/policies/jaco_obstacles_paper/
# was trained with these settings (from the first committed reaching policy). Table II's main rows use the
# same trials for both suites.
# Obstacle-aware Jaco reaching: the reaching policy of
# suites/jaco_reach.yaml (committed under results/policies/jaco_reach/) is widened for the link-obstacle
# vectors d_1..d_6 (new first-layer weights zero, so it starts as the reaching policy) and trained on the
# same curriculum with 1-3 virtual spheres of 8 cm per robot, redrawn at every rollout at least 5 cm from
# the start point, the goal and the arm's link spheres, uniform in the workspace.
# Reward: the reaching suite's plus the paper's obstacle term -lambda_obs * sum_i max(0, 1 - g_i / 5 cm)
# with the paper's lambda_obs = 0.1. A run with 1.0 lost precision fast (training success@1cm 90 % -> 50 %
# within 1.2 M steps, R4 evaluation 89 % -> 75 %) without entering obstacles any less.
name: jaco_obstacles_paper
robot: jaco
seed: 0
output: runs/jaco_obstacles_paper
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
# Unlike the reaching suite the run does not stop when R4 passes (the transferred policy passes the
# regions quickly); it trains for the whole budget and keeps the checkpoint whose R4 evaluation has the
# highest success@1cm minus the fraction of rollouts in which a link sphere entered an obstacle.
# The exploration noise is raised back to 0.25 (the reaching policy ended near 0.14).
training:
  max_env_steps: 8000000
  checkpoint_interval: 50
  eval_interval: 100
  progress_interval: 10
  stop_when_final_region_passes: false
  init_from: results/policies/jaco_reach/best.pt
  transfer_std: 0.25
evaluation: {num_robots: 32, rollouts_per_robot: 2, rollout_s: 10.0, seed: 12345, final_rollouts_per_robot: 4}
# The paper's evaluation protocol (Table I): trials uniform in R4, start by IK, run until the arm
# settles (|q_dot| < 0.02 rad/s held 0.5 s) or 30 s pass.
protocol: {trials: 1000, seed: 2024, max_time_s: 30.0, settle_speed: 0.02, settle_hold_s: 0.5, batch: 50, workers: 2}
# OSC gains of the Appendix's controllers, tuned once on 50 trials of another seed (see the README).
baselines:
  osc_v: {kappa_p: 2.0, k_d: 20.0, alpha: 0.5}
  osc_a: {kappa_p: 16.0, kappa_d: 8.0, k_d: 4.0, alpha: 1.0}
obstacles:
  count_min: 1
  count_max: 3
  radius: 0.08
  clearance: 0.05
  lambda_obs: 0.1
  d_max: 0.05
  observe_clip: 0.3
  friction: 1.0
