# Kinova Gen3 (7 DoF, the URDF written from the vendor's figures, jailer/robots/urdf) reaching in 120 degrees
# of an annular cylinder, radii 0.45-0.85 m, height 0.5 m (issue 6; the paper reports 0.5 cm on the real
# Gen3 without giving its workspace's placement). The cylinder is centred on the base axis at z = 0.30 m
# (z from 0.05 to 0.55 m): on 60 seeded points the IK of the evaluation protocol reached every goal at
# that height, but missed one at full reach and z = -0.03 m with the centre at 0.20 m. The home pose's end
# effector (0.457, 0.001, 0.434) lies inside R1.
# Curriculum (our choice, the paper gives none for the Gen3): grow the reach outwards, the height and the
# azimuth in four nested steps, all sectors centred on +x:
#   R1 rho 0.45-0.65 m, z 0.30-0.50 m,  40 deg
#   R2 rho 0.45-0.75 m, z 0.20-0.50 m,  80 deg
#   R3 rho 0.45-0.85 m, z 0.05-0.55 m,  80 deg
#   R4 rho 0.45-0.85 m, z 0.05-0.55 m, 120 deg (the workspace)
# Reward, PPO and protocol as in suites/jaco_reach.yaml.
name: gen3_annulus
robot: gen3
seed: 0
output: runs/gen3_annulus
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
  policy_lag: 1
training:
  max_env_steps: 20000000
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
