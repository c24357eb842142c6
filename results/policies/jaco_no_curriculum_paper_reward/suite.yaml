# The no-curriculum twin of suites/jaco_reach_paper_reward.yaml (issue 13): the paper's reward exactly as
# written (eq. 2: lambda_err = 20, lambda_eff = 0.005, no extra terms), trained on R4 only with the same
# 3 M-step budget and settings; only the three smaller regions are gone. The pair tests whether the
# paper's ordering (no curriculum far behind the curriculum) comes from its reward.
# Torus: centred on the base axis at the shoulder height z = 0.2755 m (the paper says "centred at the
# base"; the shoulder height puts the home pose's end effector on the centre circle), major radius
# 45 cm; its one region is R4, of minor radius 30 cm over 180 degrees of azimuth around +x.
name: jaco_no_curriculum_paper_reward
robot: jaco
seed: 0
output: runs/jaco_no_curriculum_paper_reward
workspace: {shape: partial_torus, major_radius: 0.45, minor_radius: 0.30, angle_deg: 180, center: [0, 0, 0.2755]}
curriculum:
  threshold_cm: 1.0
  window_rollouts: 128
  regions:
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.30, angle_deg: 180, center: [0, 0, 0.2755]}
env: {num_robots: 128, workers: 2, dt: 0.01, substeps: 1, rollout_s: 8.0, reset_distance: 0.8}
reward: {lambda_err: 20.0, lambda_eff: 0.005}
ppo:
  overlap: false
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
  max_env_steps: 3000000
  checkpoint_interval: 100
  eval_interval: 200
  progress_interval: 10
  stop_when_final_region_passes: false
evaluation: {num_robots: 32, rollouts_per_robot: 2, rollout_s: 10.0, seed: 12345, final_rollouts_per_robot: 4}
# The paper's evaluation protocol (Table I): trials uniform in R4, start by IK, run until the arm
# settles (|q_dot| < 0.02 rad/s held 0.5 s) or 30 s pass.
protocol: {trials: 1000, seed: 2024, max_time_s: 30.0, settle_speed: 0.02, settle_hold_s: 0.5, batch: 50, workers: 2}
# OSC gains of the Appendix's controllers, tuned once on 50 trials of another seed (see the README).
baselines:
  osc_v: {kappa_p: 2.0, k_d: 20.0, alpha: 0.5}
  osc_a: {kappa_p: 16.0, kappa_d: 8.0, k_d: 4.0, alpha: 1.0}
