# A few seconds of obstacle-aware training from the committed reaching policy, then a tiny Table II:
# for tests and quick checks of the obstacle pipeline (suites/jaco_obstacles.yaml is the real one).
name: smoke_obstacles
robot: jaco
seed: 7
output: runs/smoke_obstacles
workspace: {shape: partial_torus, major_radius: 0.45, minor_radius: 0.30, angle_deg: 180, center: [0, 0, 0.2755]}
curriculum:
  threshold_cm: 1.0
  window_rollouts: 8
  regions:
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.10, angle_deg: 60, center: [0, 0, 0.2755]}
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.30, angle_deg: 180, center: [0, 0, 0.2755]}
env: {num_robots: 8, workers: 0, dt: 0.01, substeps: 1, rollout_s: 0.5, reset_distance: 0.8}
reward: {lambda_err: 20.0, lambda_eff: 0.0005, precision_weight: 1.0, distance_weight: 0.2, velocity_weight: 0.005}
ppo: {num_steps_per_env: 16, num_mini_batches: 2, num_learning_epochs: 2, overlap: false}
training:
  max_env_steps: 640
  checkpoint_interval: 5
  eval_interval: 5
  progress_interval: 2
  init_from: results/policies/jaco_reach/best.pt
evaluation: {num_robots: 4, rollouts_per_robot: 1, rollout_s: 0.5, seed: 3, final_rollouts_per_robot: 1}
protocol: {trials: 4, max_time_s: 2.0, batch: 4, workers: 0, obstacle_trials: 4, obstacle_counts: [1, 3]}
obstacles: {count_min: 1, count_max: 3, radius: 0.08, clearance: 0.05}
