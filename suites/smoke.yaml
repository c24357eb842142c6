# A few seconds of training on a tiny two-region curriculum, for tests and quick checks.
name: smoke
robot: jaco
seed: 7
output: runs/smoke
workspace: {shape: partial_torus, major_radius: 0.45, minor_radius: 0.10, angle_deg: 60, center: [0, 0, 0.2755]}
curriculum:
  threshold_cm: 1.0
  window_rollouts: 8
  regions:
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.05, angle_deg: 30, center: [0, 0, 0.2755]}
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.10, angle_deg: 60, center: [0, 0, 0.2755]}
env: {num_robots: 8, workers: 0, dt: 0.01, substeps: 1, rollout_s: 0.5, reset_distance: 0.8}
reward: {lambda_err: 20.0, lambda_eff: 0.0005, precision_weight: 1.0, distance_weight: 0.2, velocity_weight: 0.005}
ppo: {num_steps_per_env: 16, num_mini_batches: 2, num_learning_epochs: 2, overlap: false}
training:
  max_env_steps: 1280
  checkpoint_interval: 5
  eval_interval: 5
  progress_interval: 2
evaluation: {num_robots: 4, rollouts_per_robot: 1, rollout_s: 0.5, seed: 3, final_rollouts_per_robot: 1}
