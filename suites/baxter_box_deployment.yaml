# Sim-to-sim deployment test of the Baxter (issue 6, items 4 and 5; paper Sec. III-D): suites/baxter_box.yaml
# with the robot interface the paper used on the real Baxter. The joint reference is
# q_r = q_filtered + lambda_1 * dt * q_dot_d with lambda_1 = 0.5, the measured angles pass an exponential
# filter (beta 0.5), the position gain is halved, and the measurements carry noise (0.002 rad, 0.02 rad/s) and
# one control period (10 ms) of latency: the same mismatch figures as suites/jaco_reach_deployment.yaml (ours;
# the paper gives lambda_1 only). The paper's real Baxter: 0.9 +- 0.6 cm, 0.7 cm after fine-tuning.
#   python -m bench eval suites/baxter_box_deployment.yaml --controller policy --policy results/policies/baxter_box/policy.pt
#   python -m bench finetune suites/baxter_box_deployment.yaml --from results/policies/baxter_box/best.pt --updates 300
name: baxter_box_deployment
robot: baxter
seed: 0
output: runs/baxter_box_deployment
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
env:
  {num_robots: 128, workers: 2, dt: 0.01, substeps: 1, rollout_s: 8.0, reset_distance: 0.8,
   interface: {reference: measured, lambda_1: 0.5, filter_beta: 0.5, position_gain_scale: 0.5, q_noise_std: 0.002, q_dot_noise_std: 0.02, latency_steps: 1}}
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
  policy_lag: 1  # the lagged overlap its committed policy was trained with (policy_lag 0 is the default)
# 4 M robot-steps (about 20 min here), all of them spent: a first run that stopped as soon as the full
# box passed the 1 cm rule (1.14 M steps, every region passed) left best.pt chosen from two evaluations,
# and that policy drove 9 of 32 arms from home into the s1 and e0 joint limits, where they stayed
# (30-50 cm errors for every later goal); training arms seldom stand at home. Training on lets the
# evaluation-based best.pt, whose evaluation starts every arm at home, be chosen from nine evaluations.
training:
  max_env_steps: 4000000
  checkpoint_interval: 100
  eval_interval: 100
  progress_interval: 10
  stop_when_final_region_passes: false
# Sequential goals from home without resets, as the real Baxter was tested (0.9 +- 0.6 cm).
evaluation: {num_robots: 32, rollouts_per_robot: 2, rollout_s: 10.0, seed: 12345, final_rollouts_per_robot: 8}
# The paper's Table I protocol, as for the Jaco: trials uniform in the final box, start by IK.
# The OSC baselines keep the schema's gains (tuned on the Jaco, not on the Baxter).
protocol:
  {trials: 1000, seed: 2024, max_time_s: 30.0, settle_speed: 0.02, settle_hold_s: 0.5, batch: 50, workers: 2,
   interface: {reference: measured, lambda_1: 0.5, filter_beta: 0.5, position_gain_scale: 0.5, q_noise_std: 0.002, q_dot_noise_std: 0.02, latency_steps: 1}}
