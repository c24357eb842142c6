# Sim-to-sim deployment test (issue 6, items 4 and 5; paper Sec. III-D): the Jaco reaching suite with the
# robot interface the paper used on the real Baxter. The policy's q_dot_d is not integrated; the joint
# reference is q_r = q_filtered + lambda_1 * dt * q_dot_d with lambda_1 = 0.5, the measured angles pass an
# exponential filter (beta 0.5), the position gain is halved, and the measurements carry noise
# (0.002 rad, 0.02 rad/s) and one control period (10 ms) of latency. These mismatch figures are ours: the
# paper gives lambda_1 and says "lower" gain and "exponential filter" without values.
# Evaluate the committed reaching policy under it:
#   python -m bench eval suites/jaco_reach_deployment.yaml --controller policy --policy results/policies/jaco_reach/policy.pt
# Fine-tune it in this setting (lambda_eff halved, sequential goals, R4 only):
#   python -m bench finetune suites/jaco_reach_deployment.yaml --from results/policies/jaco_reach/best.pt --updates 200
name: jaco_reach_deployment
robot: jaco
seed: 0
output: runs/jaco_reach_deployment
workspace: {shape: partial_torus, major_radius: 0.45, minor_radius: 0.30, angle_deg: 180, center: [0, 0, 0.2755]}
curriculum:
  threshold_cm: 1.0
  window_rollouts: 128
  regions:
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.15, angle_deg: 90, center: [0, 0, 0.2755]}
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.20, angle_deg: 120, center: [0, 0, 0.2755]}
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.30, angle_deg: 120, center: [0, 0, 0.2755]}
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.30, angle_deg: 180, center: [0, 0, 0.2755]}
env:
  {num_robots: 128, workers: 2, dt: 0.01, substeps: 1, rollout_s: 8.0, reset_distance: 0.8,
   interface: {reference: measured, lambda_1: 0.5, filter_beta: 0.5, position_gain_scale: 0.5, q_noise_std: 0.002, q_dot_noise_std: 0.02, latency_steps: 1}}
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
  max_env_steps: 30000000
  checkpoint_interval: 100
  eval_interval: 200
  progress_interval: 10
  stop_when_final_region_passes: true
evaluation: {num_robots: 32, rollouts_per_robot: 2, rollout_s: 10.0, seed: 12345, final_rollouts_per_robot: 4}
# The paper's evaluation protocol (Table I): trials uniform in R4, start by IK, run until the arm
# settles (|q_dot| < 0.02 rad/s held 0.5 s) or 30 s pass.
protocol:
  {trials: 1000, seed: 2024, max_time_s: 30.0, settle_speed: 0.02, settle_hold_s: 0.5, batch: 50, workers: 2,
   interface: {reference: measured, lambda_1: 0.5, filter_beta: 0.5, position_gain_scale: 0.5, q_noise_std: 0.002, q_dot_noise_std: 0.02, latency_steps: 1}}
# OSC gains of the Appendix's controllers, tuned once on 50 trials of another seed (see the README).
baselines:
  osc_v: {kappa_p: 2.0, k_d: 20.0, alpha: 0.5}
  osc_a: {kappa_p: 16.0, kappa_d: 8.0, k_d: 4.0, alpha: 1.0}
