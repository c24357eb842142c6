# Obstacle-aware Jaco reaching, our setting (Table II; the paper's own, Sec. III-C, is
# suites/jaco_obstacles_paper.yaml). As there, the reaching policy of suites/jaco_reach.yaml (committed under
# results/policies/jaco_reach/) is widened for the obstacle inputs (new first-layer weights zero, so it
# starts as the reaching policy) and trained on the same curriculum with 1-3 virtual spheres of 8 cm per
# robot, redrawn at every rollout at least 5 cm from the start point, the goal and the arm's link spheres,
# with the paper's obstacle term -lambda_obs * sum_i max(0, 1 - g_i / 5 cm), lambda_obs = 0.1.
# What the paper's setting did not teach (shared/notes/obstacle-facts.md, issue 14): its policy entered
# obstacles as often after 8 M steps as at the start, and Table II put it no safer than the plain reaching
# policy. Three changes, each a named option of obstacles: below:
# - blocking_share 0.5: half the obstacles are placed across the straight start-goal segment (uniform
#   obstacles rarely block the way), half stay uniform as in the paper's placement (Table II's main rows);
#   with 1-3 obstacles a rollout has a blocking one with probability 1/2, 3/4, 7/8 (a short segment falls
#   back to uniform placement).
# - end_rollout_on_penetration with penetration_penalty 5: a link sphere entering an obstacle ends the
#   rollout as a termination, as in the RMP2 peer. The per-step reward is positive (about 0.5-2), so the
#   lost continuation, of order 1 / (1 - gamma) steps, is the main price; the one-off 5 makes the step of
#   entry negative whatever the reaching terms. lambda_obs stays 0.1: 1.0 cost precision (see the paper suite).
# - observe_centers: each link also sees its nearest obstacle's centre (relative to the link sphere) and
#   radius, as the peer's policy does: 60 inputs instead of 36.
# None of the three, nor thirteen PPO variants (below), made the obstacle inputs matter: PPO's exploration never
# samples the 9-13 cm detour a blocking obstacle needs. So the policy is now distilled (training.distill, DAgger)
# from the analytic avoidance controller (baselines.avoid, jailer/controllers/avoid.py: resolved-rate reaching with
# link-sphere repulsion, the same spheres and obstacles that d_i describes), blended with the reaching policy away
# from obstacles (teacher avoid_near_obstacles), and no PPO follows (max_env_steps 0). Beyond 10 cm of the goal the
# label away from obstacles is the distilled reaching stage's (training.distill.far_policy, far_margin 0.05;
# results/policies/jaco_reach_distill/), which reaches from the folded starts where the PPO reaching policy is
# trapped at a joint limit; within 5 cm it stays the PPO policy's, the more precise at the goal (measured below).
# Two such students with other label settings (training.distill.members) make the policy: the mean of their
# actions (results/policies/jaco_obstacles/members/<i>; the ensemble, measured at the end of the notes below).
name: jaco_obstacles
robot: jaco
seed: 0
output: runs/jaco_obstacles
workspace: {shape: partial_torus, major_radius: 0.45, minor_radius: 0.30, angle_deg: 180, center: [0, 0, 0.2755]}
curriculum:
  threshold_cm: 1.0
  window_rollouts: 128
  regions:
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.15, angle_deg: 90, center: [0, 0, 0.2755]}
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.20, angle_deg: 120, center: [0, 0, 0.2755]}
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.30, angle_deg: 120, center: [0, 0, 0.2755]}
    - {shape: partial_torus, major_radius: 0.45, minor_radius: 0.30, angle_deg: 180, center: [0, 0, 0.2755]}
# Starts and reward as in suites/jaco_reach.yaml, whose committed policy this run starts from: a tenth of
# the rollouts start at home and three tenths at rest at an IK solution in the region (the others chain),
# and the joint-limit term is kept (the transferred policy was trained with it). One simulation process
# (workers 1): two ensemble members distil at once, one core each (training.distill below).
env: {num_robots: 128, workers: 1, dt: 0.01, substeps: 1, rollout_s: 8.0, reset_distance: 0.8,
      start_home_share: 0.1, start_random_share: 0.3}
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
  hidden_dims: [256, 256, 256]
  activations: [tanh, tanh, elu]
  overlap: true
  policy_lag: 1
# Unlike the reaching suite the run does not stop when R4 passes (the transferred policy passes the
# regions quickly); it trains for the whole budget and keeps the checkpoint whose R4 evaluation has the
# highest success@1cm minus the fraction of rollouts in which a link sphere entered an obstacle.
# The exploration noise is raised back to 0.25 (the reaching policy ended near 0.14).
# The PPO run committed before the distillation (results/policies/jaco_obstacles/ up to commit 0d68abf) was stopped
# at 5.5 M steps: its link spheres still
# entered obstacles in 41-45 % of the R4 evaluation rollouts, as at the start, and in 42-47 % of the
# training rollouts; best.pt is iteration 800. Three variants, each stopped when its entry rate had not
# moved (README, Table II): no entropy bonus with desired_kl 0.02 (std 0.21 -> 0.09, 44 % at 2.5 M steps);
# then entropy 0.001 with a 15 cm obstacle zone (d_max) and lambda_obs 0.2 (44 % at 2.9 M); then
# desired_kl 0.08 (learning rate up to 2e-3, R4 success@1cm 100 % -> 47 %, entries 39-43 % at 2.5 M).
# In each the actor's first-layer weights on the obstacle inputs stayed near 4 % of those on the
# reaching inputs.
# What the entries are (tools: 3 rollouts of 128 arms of this training environment with best.pt): 82 % are into a
# blocking obstacle, 69 % are the hand's sphere into one, at a median 0.42 s after the rollout's start; going
# around needs the hand 9-13 cm off its straight path; in 0.42 s the exploration noise (std 0.25) moves it a median
# 0.38 cm (90th percentile 0.72 cm) off the deterministic policy's path.
# Six more variants, each stopped after 0.8-4.5 M steps with its entries unchanged (README, Table II):
# - obstacles.observation: proximity with training.transfer_trainable: new_inputs (only the weights on inputs that
#   are zero when nothing is within 15 cm train): R4 error 0.13 -> 4.1 cm in 400 iterations, entries 41 -> 38 %;
# - blocking obstacles beside the path instead of across it (centres 6-15 cm from the segment, needing 0-7 cm of
#   deviation): entries 34-42 % of the training rollouts over 500 iterations;
# - ppo.noise_correlation: 0.95 (AR(1) exploration noise: the hand's wander in 0.42 s grows to a median 1.0 cm, p90 2.2 cm):
#   R4 error 0.13 -> 6.7 cm and entries 41 -> 50 % in 400 iterations;
# - this suite with the synchronous trainer (overlap: false): entries 33-47 %, learning rate at its 1e-5 floor
#   after 150 iterations as in the overlapped runs, so the overlap is not what stops the learning;
# - no transfer (trained from scratch with obstacles, std 0.5): R1-R3 passed in 1.46 M steps, then on R4 44 % of
#   the training rollouts and 36-42 % of the evaluation rollouts entered an obstacle up to 4.5 M steps (16 min);
# - ppo.clipped_value_loss: false (the critic's values, about 160, may move more than 0.2 per update): entries
#   44-48 % of the training rollouts over 300 iterations.
# Two more, each stopped with its entries unchanged: no termination (end_rollout_on_penetration: false, the penalty
# of 5 kept): R4 entries 41 -> 39 % over 4.1 M steps; training.transfer_optimizer: true (Adam carried over from the
# reaching run, whose first step then moved the policy by a median KL of 0.008 instead of 3.9): R4 success 100 % and
# error 0.13 -> 0.35 cm at iteration 400, training entries 38 / 42 / 45 % in iterations 0-99 / 100-199 / 200-299.
# And a fixed learning rate of 1e-4, ten times the adaptive floor (ppo.schedule: fixed): 4.9 M steps, R4 success 100 %
# and error 0.13 -> 0.46 cm, training entries 37 % in iterations 0-99 and 43-48 % in every later block of 100.
# Distillation (bench/distill.py): 4 M robot-steps in 4 DAgger rounds on R4 (the teacher drives every rollout in
# round 1, then half, a quarter, an eighth), 8 passes of Adam (batch 2048, on 2 threads while the simulation waits)
# over the growing data set after each round; 15 min here. Measured on 200 validation trials per count (seed
# 4711 + count, never Table II's), collision-free / success@1cm, 1 and 3 obstacles, in the order tried:
# - 128 units, one sphere per link, rho 10 cm: 95.5 / 92.5 % and 79.0 / 74.0 % (reaching policy 89.5 / 97.5 and
#   68.5 / 82.0, the controller 98.0 / 93.5 and 94.5 / 87.5). A switch from the reaching policy to the controller
#   at rho instead of the blend: 95.5 / 85.0 % and 76.5 / 65.0 %. The controller's labels everywhere (teacher:
#   avoid, 2 M steps, 5 passes): 16 % of the R4 evaluation rollouts into obstacles but 4.95 cm mean error.
# - a learning rate annealed along a half cosine in each round: 3 obstacles 76.5 / 73.5 % (fit 0.053, was 0.056);
# - 256 units (ppo.hidden_dims, the reaching policy's layers widened without changing what it computes): the
#   fit's loss halved (0.029), the policy no safer: 93.5 / 93.0 % and 77.0 / 74.5 %. What limited it was not
#   the fit: its meshes touched obstacles while every link sphere was still 2-9 cm away (the spheres did not
#   cover the arm; see jailer/robots/jaco.py);
# - spheres covering the arm, 256 units, rho 10 cm: 97.0 / 86.5 % and 87.5 / 66.0 % (too wide a margin: the
#   controller itself 100 / 91.5 % and 99.0 / 79.0 %);
# - the same with rho 5 cm (committed): 97.5 / 95.0 % and 82.5 / 80.5 %; over the collision-free trials 96.4 %
#   and 90.9 % success, 0.75 and 1.20 cm average error. In training its rollouts ended by a penetration
#   51.7 -> 30.8 -> 29.9 % over rounds 2-4, the teacher's 15-18 %: the student imitates the controller less
#   well near obstacles than the blend away from them.
# - The blended teacher itself, run as a controller on the same trials (3 obstacles), hovers or chatters 3-4 cm from
#   obstacles, where the reaching policy's pull and the repulsion cancel: collision-free 97.5 %, success over those
#   84.6 %, their mean error 2.21 cm; with the blend outside rho (teacher_blend [1, 2] 97.5 / 95.4 % / 1.12 cm,
#   [1.5, 3] 98.5 / 95.9 % / 0.91 cm) it does not. Students of those teachers were no better: teacher_blend
#   [1.5, 3] 86.5 / 67.0 % at 3 obstacles (over the collision-free trials 75.1 %, 1.04 cm) and 97.0 / 89.5 % at 1;
#   [1.0, 1.5] 84.5 / 71.5 % (79.9 %, 1.96 cm) and 96.0 / 92.0 %; [1.0, 2.0] with 16 passes (epochs: 16, 25 min)
#   86.0 / 69.5 % (76.2 %, 1.64 cm) and 98.0 / 90.0 %. Their fits end at 0.059, 0.056 and 0.043 instead of
#   0.030: more states carry the controller's labels, which the network fits less well, and precision goes.
# Two more, 2026-12-20, on another machine (AMD EPYC; the committed policy re-measured there on the same validation
# trials: collision-free 97.0 / 89.5 / 82.5 % for 1 / 2 / 3 obstacles, over those success@1cm 95.9 / 96.1 / 90.9 %
# and mean error 1.26 / 0.86 / 1.21 cm):
# - obstacles.observation: proximity, proximity_range 0.10 (inputs exactly zero unless an obstacle is within 10 cm,
#   1 at contact, where the teacher's label departs from the reaching policy's): the student's rollouts ended by a
#   penetration in 45.5 -> 26.0 -> 19.8 % over rounds 2-4 (committed 51.7 -> 30.8 -> 29.9 %); collision-free
#   96.5 / 96.0 / 87.5 %, but over those 94.8 / 90.6 / 85.1 % success and 0.87 / 1.61 / 1.49 cm: safer, less
#   precise (15 of its 175 collision-free 3-obstacle trials end 1-3 cm from the goal, the committed 9 of 165).
# - training.distill.near_weight 4 (pairs labelled by the controller weigh four times those labelled by the
#   reaching policy in the fit): collision-free 95.0 / 88.0 / 82.5 %, over those 93.7 / 91.5 / 83.0 % success and
#   1.11 / 1.02 / 1.37 cm, no better anywhere; its rollouts ended by a penetration in 52.6 -> 33.3 -> 28.1 % over
#   rounds 2-4 (fit 0.036, committed 0.030).
# - training.distill.limit_margin 0.3 (near a joint limit the label is the controller's too; 2 M steps in 4 rounds,
#   half the committed budget, 37:57 on this slower machine): collision-free 95.5 / 88.0 / 80.5 %, over those
#   96.9 / 94.3 / 87.0 % success and 0.37 / 0.44 / 0.84 cm, the first variant under 1 cm at every count (1, 2 and
#   3 of its collision-free trials above 5 cm); its rollouts ended by a penetration in 54.1 -> 41.5 -> 36.7 % over
#   rounds 2-4. Not committed: 87 % success at 3 obstacles and no safer. With the full 4 M steps (58:23):
#   collision-free 96.5 / 91.0 / 86.5 %, over those 94.8 / 92.9 / 87.3 % success and 1.48 / 0.60 / 1.33 cm
#   (3 / 2 / 10 of its collision-free trials above 5 cm); rollouts ended by a penetration 54.7 -> 35.5 -> 24.2 %
#   over rounds 2-4. Safer at 3 obstacles (+4 points, inside the intervals of 200 trials), less precise: not
#   committed either.
# - the same 4 M steps with training.distill.goal_margin 0.05 as well (within 5 cm of the goal the label is the
#   controller's alone, as for the Gen3; 2:06:52 beside other runs): collision-free 95.5 / 92.0 / 84.5 %, but over
#   those 78.5 / 77.2 / 65.1 % success@1cm and 1.26 / 1.02 / 1.48 cm: near the goal the fitted controller is less
#   precise than the reaching policy's labels it replaced (R4 evaluation median 0.99 cm, committed 0.28 cm); its
#   rollouts ended by a penetration 54.9 -> 41.0 -> 28.5 % over rounds 2-4. Not committed.
# - limit_margin 0.3 and far_margin 0.05 (beyond 10 cm of the goal the label is the controller's alone, blended out
#   to 5 cm) with the clamped teacher (baselines.avoid.limit_clamp 0.02), 2 M steps (22:24, 2026-12-21): collision-free
#   96.0 / 93.5 / 85.5 %, over those 94.8 / 92.5 / 84.8 % success and 0.76 / 0.63 / 2.11 cm; fit 0.054 (committed 0.030),
#   rollouts ended by a penetration 47.6 -> 44.7 -> 40.7 % over rounds 2-4. Not committed.
# - limit_margin 0.3 with the proximity inputs (observation: proximity, proximity_range 0.10; the unclamped teacher),
#   2 M steps (1:12:38 beside other runs, 2026-12-21): collision-free 98.0 / 91.0 / 87.0 %, over those 93.9 / 90.1 /
#   83.9 % success and 2.03 / 1.47 / 2.09 cm (6 / 9 / 12 of them above 5 cm); rollouts ended by a penetration
#   49.5 -> 32.0 -> 22.6 % over rounds 2-4, fit 0.036. Safer at every count, less precise: not committed.
# - training.init_from: results/policies/jaco_reach_distill/best.pt (the distilled reaching stage of 2 M steps in 4 rounds, committed
#   until 2026-12-21 afternoon, so the labels away
#   from obstacles are the cloned resolved-rate controller's, which gets there from any start), 4 M steps (38:40,
#   2026-12-21): collision-free 97.0 / 91.5 / 91.0 %, but over those 90.2 / 87.4 / 73.1 % success and 1.02 / 1.07 /
#   1.72 cm (median 0.69 cm at 3 obstacles against the committed 0.21): 28 of its 49 collision-free 3-obstacle misses
#   rest 1-2 cm off, 23 of them settled at goals over 15 cm from any obstacle. A clone of a clone is coarse at the goal
#   (that start policy's own Table I median was 0.24 cm, the PPO policy's 0.13). Fit 0.023, rollouts ended by a
#   penetration 49.0 -> 35.4 -> 27.9 % over rounds 2-4. Safest at 3 obstacles, least precise: not committed.
#   The committed policy's gross misses on the same trials (4 of its 165 collision-free 3-obstacle trials, 9-67 cm
#   off, goals 9-31 cm from any obstacle) end with a link sphere 1.4-4 cm from an obstacle, inside the blend, where
#   the start policy's pull and the repulsion cancel; the controller alone reaches three of them (0.05-0.16 cm).
# - training.distill.rounds 8 (the same 4 M steps in 8 DAgger rounds, what halved the reaching stage's median and mean in
#   suites/jaco_reach_distill.yaml; 55:14, 2026-12-21): collision-free 96.5 / 90.0 / 86.0 %, over those 96.4 / 94.4 / 86.0 %
#   success and 0.70 / 1.36 / 1.21 cm (median 0.35 cm at 3 obstacles against 0.21; 20 of its 172 collision-free 3-obstacle
#   trials 1-5 cm off against 11 of 165, 4 above 5 cm at every count as the committed policy); fit 0.0305 (committed
#   0.030), rollouts ended by a penetration 47.7 -> 40.2 -> 25.0 -> 28.3 -> 24.3 -> 25.3 -> 28.3 % over rounds 2-8: the
#   later rounds did not lower it. Safer at 3 obstacles (+3.5 points, inside the intervals), less precise: not committed.
# A PPO stage after the distillation (2026-12-21 night; a scratch suite: this one with no distill, max_env_steps 4 M,
# training.init_from: results/policies/jaco_obstacles/best.pt, transfer_std 0.15; about 18 min each). Validation on
# 600 trials per count (seed 4711 + count, 200, and seed 4811 + count, 400), collision-free / success@1cm over those /
# their mean error / their median / above 5 cm, 1 / 2 / 3 obstacles; the committed policy on the same trials:
# 96.5 / 91.0 / 85.8 %, 96.4 / 94.5 / 90.9 %, 0.70 / 0.81 / 1.37 cm, median 0.16 / 0.19 / 0.21 cm, 7 / 13 / 19.
# - ppo.learning_rate 1e-3 (this suite's): the first updates wrecked the clone (R4 evaluation success 69 -> 20 %,
#   entries 25 -> 38 % in 200 iterations); stopped. The critic is the reaching run's (the distillation fits only
#   the actor), a fresh Adam moves every weight by the rate.
# - learning_rate 1e-5 (the adaptive floor; it stayed there, the KL above 0.02): best.pt at iteration 800;
#   94.5 / 88.5 / 84.7 %, 95.8 / 94.2 / 90.0 %, 0.53 / 0.96 / 0.88 cm, median 0.49 / 0.46 / 0.49 cm, 0 / 5 / 10:
#   fewer gross misses, coarser at the goal, less safe; its training rollouts ended by a penetration 36 -> 19-29 %.
# - the same with desired_kl 0.02: entries in training 27 -> 63 % within 300 iterations; stopped.
# - learning_rate 1e-5 after training.critic_warmup {iterations: 100, learning_rate: 1e-3} (the critic alone first):
#   best.pt at iteration 200; 97.0 / 90.3 / 86.7 %, 96.2 / 94.5 / 90.8 %, 0.77 / 0.72 / 1.04 cm, median 0.22 / 0.24 /
#   0.27 cm, 7 / 8 / 12; its training rollouts ended by a penetration 20-34 % in every block of 50 iterations, no
#   trend. Equal to the committed policy within the intervals; its later checkpoints (iterations 400 / 600 / 977,
#   200 trials with 3 obstacles) 81.5 / 83.5 / 80.5 % collision-free against best.pt's 85.5 %: PPO degrades the clone
#   as it goes on. No PPO stage is committed: PPO lowers neither the
#   entries nor, without coarsening the goal, the misses.
# And a teacher that can not cancel was measured as a controller first (the reaching policy's q_dot_d through
# jailer.controllers.avoid.avoidance_filter, the smallest change that meets the repulsion rows, rho 5 cm; 200
# validation trials): collision-free 99.5 / 96.5 % at 1 / 3 obstacles, success over those 91.5 / 79.8 %, mean
# error over those 1.06 / 5.24 cm, below the blended teacher (97.5 / 84.6 % / 2.21 cm at 3); it only changes the
# policy's command along the links' away directions, so it does not steer the hand around (not traced per trial);
# not distilled.
# A wider margin in the labels only (training.distill.teacher_influence 0.07: the teacher's rho and the unit of its
# blend, Table II's avoid row keeping 5 cm; 46 min, 2026-12-21 evening), on the same 600 validation trials per count:
# rollouts ended by a penetration 54.2 -> 26.5 -> 24.0 % over rounds 2-4 (the teacher's 12-13 %); collision-free
# 97.5 / 93.7 / 89.7 %, over those 94.0 / 89.7 / 86.1 % success, 0.82 / 1.57 / 1.99 cm, median 0.25 / 0.29 / 0.31 cm,
# 13 / 25 / 28 above 5 cm: safer by 1-4 points, less precise. Not committed.
# Then PPO from it (the scratch suite of the PPO stages above, init_from its best.pt): with critic_warmup {100, 1e-3}
# then 1e-5 (22:59; best.pt at iteration 200): 98.5 / 93.7 / 88.5 %, 94.4 / 91.1 / 86.6 %, 0.85 / 1.16 / 1.17 cm,
# median 0.32 / 0.36 / 0.41 cm, 11 / 23 / 17 above 5 cm; with 1e-5 alone (18:43; 200 trials per count) 97.5 / 90.0 /
# 83.5 %, 92.8 / 91.1 / 87.4 %, 0.98 cm at 3: the safety lost again. Neither committed (success over the
# collision-free trials under 90 % at 2 and 3 obstacles, mean error above 1 cm).
# The far labels of a policy that reaches from every start (training.distill.far_policy: results/policies/
# jaco_reach_distill/best.pt, far_margin 0.05: beyond 10 cm of the goal the label away from obstacles is that
# policy's, blended to the PPO reaching policy's at 5 cm; 32:20, 2026-12-21 night, committed). Why: the committed
# student's gross misses on the 200 1-obstacle validation trials of seed 4711 (6 of its 7 trials above 5 cm, 25-99 cm
# off) held joint 2 or 3 at a limit for a while, two of them from starts with the obstacle 30 cm away, the trap of
# the PPO reaching policy it imitates there (README, Table I); 10 % of all its trials touched a limit. The fit of a network's labels
# stays near the committed one (0.0345 against 0.030; the clamped controller's far labels left it at 0.054), its
# rollouts ended by a penetration 49.1 -> 47.0 -> 30.1 % over rounds 2-4. On the same 600 validation trials per
# count: collision-free 95.8 / 91.7 / 87.7 %, over those 95.3 / 94.4 / 92.4 % success, 0.53 / 0.59 / 1.28 cm, median
# 0.21 / 0.24 / 0.27 cm, 9 / 11 / 17 above 5 cm (the policy it replaces: 96.5 / 91.0 / 85.8 %, 96.4 / 94.5 / 90.9 %,
# 0.70 / 0.81 / 1.37 cm, 0.16 / 0.19 / 0.21 cm, 7 / 13 / 19): safer and more precise at 2 and 3 obstacles, the
# mean error lower at every count, a little coarser at the goal; the differences are inside the intervals of
# 600 trials. Two of the 1-obstacle misses are still folded starts (17 and 30 cm off, one resting with joint 2 at
# its lower limit).
# - the same with training.distill.teacher_influence 0.06 (40:11 beside other work, 2026-12-22): fit 0.038, student
#   rollouts ended by a penetration 50.8 -> 42.6 -> 28.4 % over rounds 2-4 (teacher 13-16 %); collision-free 96.3 /
#   93.0 / 89.0 %, over those 95.7 / 91.0 / 89.3 % success, 0.43 / 1.06 / 1.17 cm, median 0.19 / 0.23 / 0.27 cm, 9 / 17 /
#   25 above 5 cm: safer by 0.5-1.3 points, success over the collision-free trials 3 points lower at 2 and 3
#   obstacles (under 90 % at 3), as every wider margin before it. Not committed.
# - the same with teacher_influence 0.055 (1:21:47 beside another run, 2026-12-22): fit 0.0367, student rollouts ended
#   by a penetration 44.8 -> 41.1 -> 29.3 % over rounds 2-4 (teacher 17-20 %); collision-free 97.0 / 90.8 / 89.2 %, over
#   those 96.0 / 91.9 / 89.9 % success, 0.66 / 1.02 / 1.15 cm, median 0.22 / 0.25 / 0.30 cm, 12 / 18 / 19 above 5 cm:
#   between the two, safer at 1 and 3 obstacles, less precise at 2 and 3. Not committed.
# - the same with obstacles.observe_spheres (every one of the 15 link spheres sees its nearest obstacle, 123 inputs;
#   32:01 alone, 2026-12-22): fit 0.0327, student rollouts ended by a penetration 51.3 -> 44.5 -> 32.8 % over rounds 2-4;
#   collision-free 95.7 / 92.3 / 87.0 %, over those 97.2 / 94.2 / 90.4 % success, 0.47 / 1.03 / 1.05 cm, median 0.18 /
#   0.26 / 0.30 cm, 6 / 16 / 13 above 5 cm: equal to this suite's policy within the intervals. Not committed.
# - far labels from the reaching stage distilled in 12 s rollouts (not committed, suites/jaco_reach_distill.yaml; 31:07
#   alone, 2026-12-22): fit 0.0351, student rollouts ended by a penetration 52.7 -> 43.9 -> 29.1 % over rounds 2-4;
#   collision-free 95.0 / 91.8 / 88.0 %, over those 96.3 / 92.6 / 87.5 % success, 0.74 / 1.08 / 1.12 cm, median 0.21 /
#   0.24 / 0.30 cm, 9 / 16 / 18 above 5 cm: no safer, less precise at 2 and 3 obstacles. Not committed.
# - training.distill.teacher_share_decay 0.25 (the student drives three quarters of the rollouts from round 2, the
#   teacher's share 1 / 0.25 / 0.06 / 0.02; 29:53 alone, 2026-12-22): fit 0.0414, student rollouts ended by a penetration
#   51.4 -> 40.5 -> 26.3 % over rounds 2-4; collision-free 97.0 / 93.0 / 89.3 %, over those 96.6 / 93.2 / 88.1 % success,
#   0.43 / 0.97 / 1.04 cm, median 0.18 / 0.23 / 0.26 cm, 5 / 19 / 19 above 5 cm: safer by 1.2-1.6 points at every count
#   (inside the intervals of 600 trials), success over the collision-free trials 1.2 and 4.3 points lower at 2 and 3
#   obstacles (under 90 % at 3), the trade of every safer variant above. Not committed.
# - training.distill.teacher_repulsion: damper, teacher_safety_gap 0.025, with teacher_share_decay 0.25 (the labels'
#   links approach at most at 0.2 m/s (g - g_s) / (rho - g_s) and may rest beyond g_s, where the push holds them about
#   rho - g off: 15 of the 26 misses of 1-5 cm above rested with a link sphere 3.5-4.8 cm from an obstacle; 30:19
#   alone, 2026-12-22): fit 0.0367, student rollouts ended by a penetration 58.2 -> 48.3 -> 39.1 % over rounds 2-4
#   (the damper teacher's 31-38 %); collision-free 94.0 / 91.0 / 87.3 %, over those 98.6 / 96.9 / 92.2 % success,
#   0.34 / 0.40 / 1.17 cm, median 0.22 / 0.23 / 0.28 cm, 2 / 5 / 19 above 5 cm: the most precise at 1 and 2 obstacles,
#   less safe at every count. Not committed.
# - training.distill.teacher_repulsion: damper, teacher_safety_gap 0.035, teacher_share_decay 0.25 (32:05 alone,
#   2026-12-22): student rollouts ended by a penetration 53.9 -> 48.3 -> 34.0 % over rounds 2-4 (its teacher's 19-30 %);
#   collision-free 95.8 / 92.5 / 88.0 %, over those 96.2 / 94.4 / 91.1 % success, 0.39 / 0.86 / 1.28 cm, median 0.19 /
#   0.24 / 0.25 cm, 6 / 12 / 19 above 5 cm: between the push and the 2.5 cm damper, on the same line as every variant.
# Every variant above traded safety for precision along one line. Their students err in different places, so the
# policy is now the ensemble of four of them (training.distill.members: each distilled in a run of its own,
# results/policies/jaco_obstacles/members/<i>; the export is the mean of their four actions, jailer.policy.
# PolicyEnsemble): the committed student (members/0, push, share decay 0.5), push with decay 0.25 (members/1), the
# damper with g_s 3.5 cm (members/2) and 2.5 cm (members/3), each with decay 0.25. On the same 600 validation trials
# per count: collision-free 96.8 / 93.2 / 89.8 %, over those 96.9 / 95.3 / 93.1 % success, 0.35 / 0.40 / 0.88 cm,
# median 0.14 / 0.16 / 0.18 cm, 6 / 6 / 12 above 5 cm: safer than any member at 2 and 3 obstacles, more precise than
# any at 3 and below 1 cm at every count (the committed student alone: 95.8 / 91.7 / 87.7 %, 95.3 / 94.4 / 92.4 %,
# 0.53 / 0.59 / 1.28 cm). Four distillations of about 32 min each: 2:06 of training.
# Since 2026-12-23 the four students are distilled two at a time (training.distill.concurrent_members 2, each member in
# a process of its own with one simulation process and one fit thread: one core each, bench/members.py) and for half
# the steps each (2 M instead of 4 M; a single 2 M-step student of the first setting had been 0.5-1.2 points less safe
# than its 4 M-step self: 95.3 / 91.2 / 86.5 % collision-free). The pairs took 46:46 + 46:02 and 47:26 + 47:07 side by
# side, 49:50 of wall time per pair with the final evaluations: about 1:40 for the ensemble on this machine, which
# ran the 4 M-step students' rounds 2.3 times slower than the machine that trained them (there about 45 min). On the
# same 600 validation trials per count: collision-free 96.3 / 93.7 / 88.8 %, over those 98.3 / 96.1 / 94.4 % success,
# 0.25 / 0.51 / 0.57 cm, median 0.16 / 0.18 / 0.21 cm, 1 / 7 / 6 above 5 cm (the 4 x 4 M ensemble it replaces:
# 96.8 / 93.2 / 89.8 %, 96.9 / 95.3 / 93.1 %, 0.35 / 0.40 / 0.88 cm, 0.14 / 0.16 / 0.18 cm, 6 / 6 / 12): as safe
# within the intervals of 600 trials, more precise at 1 and 3 obstacles. One simulation process and one fit thread
# change a student's numbers (one world instead of two, another summation order in the fit), so the settings and
# the students changed together.
# Since 2026-12-23 night the policy is the mean of two of those four students, so that the run trains in one pair
# (about 50 min here, the issue's 60 min aim; the four took about 1:40): push with share decay 0.25 (members/0, the
# four's members/1) and the damper with g_s 3.5 cm (members/1, the four's members/2). Chosen on the same 600
# validation trials per count among all six pairs, by a rule fixed before looking: collision-free at least the
# paper's at every count and mean error over those under 1 cm at every count, then the highest mean collision-free
# rate. Collision-free / success@1cm over those / their mean error / median / above 5 cm, 1 / 2 / 3 obstacles:
# - push 0.5 + push 0.25: 96.5 / 93.3 / 88.0 %, 96.9 / 93.4 / 91.1 %, 0.38 / 1.00 / 1.09 cm, 0.21 / 0.25 / 0.27, 4 / 15 / 15
# - push 0.5 + damper 3.5: 96.5 / 93.3 / 87.7 %, 97.1 / 95.2 / 92.0 %, 0.51 / 0.71 / 1.05 cm, 0.19 / 0.23 / 0.26, 7 / 11 / 13
# - push 0.5 + damper 2.5: 95.0 / 91.3 / 88.0 %, 98.2 / 97.3 / 94.7 %, 0.41 / 0.58 / 0.59 cm, 0.18 / 0.21 / 0.22, 5 / 8 / 9
# - push 0.25 + damper 3.5 (committed): 96.3 / 92.5 / 89.5 %, 97.6 / 95.9 / 91.2 %, 0.32 / 0.58 / 0.84 cm, 0.21 / 0.24 /
#   0.28, 3 / 7 / 12
# - push 0.25 + damper 2.5: 96.0 / 92.2 / 86.2 %, 98.3 / 96.2 / 94.6 %, 0.31 / 0.79 / 0.67 cm, 0.18 / 0.22 / 0.25, 2 / 9 / 6
# - damper 3.5 + damper 2.5: 96.3 / 91.7 / 86.5 %, 99.0 / 96.7 / 94.8 %, 0.33 / 0.58 / 0.66 cm, 0.19 / 0.23 / 0.25, 2 / 8 / 8
# - all four (committed before): 96.3 / 93.7 / 88.8 %, 98.3 / 96.1 / 94.4 %, 0.25 / 0.51 / 0.57 cm, 0.16 / 0.18 / 0.21, 1 / 7 / 6
# The pair is as safe as the four within the intervals of 600 trials and less precise at 3 obstacles (91.2 against
# 94.4 % success over the collision-free trials). The four again: teacher_share_decay 0.5 here and members
# [{teacher_share_decay: 0.25}, {teacher_share_decay: 0.25, teacher_repulsion: damper, teacher_safety_gap: 0.035},
# {teacher_share_decay: 0.25, teacher_repulsion: damper, teacher_safety_gap: 0.025}].
# The PPO settings above stay the suite's for a PPO stage after the distillation (max_env_steps > 0).
training:
  max_env_steps: 0
  distill: {env_steps: 2000000, rounds: 4, batch_size: 2048, epochs: 8, fit_threads: 1, concurrent_members: 2, teacher_blend: [0.5, 1.0],
            teacher_share_decay: 0.25, far_margin: 0.05, far_policy: results/policies/jaco_reach_distill/best.pt,
            members: [{teacher_share_decay: 0.25, teacher_repulsion: damper, teacher_safety_gap: 0.035}]}
  checkpoint_interval: 100
  eval_interval: 200
  progress_interval: 10
  stop_when_final_region_passes: false
  init_from: results/policies/jaco_reach/best.pt
  transfer_std: 0.25
evaluation: {num_robots: 32, rollouts_per_robot: 2, rollout_s: 10.0, seed: 12345, final_rollouts_per_robot: 4}
# The paper's evaluation protocol (Table I): trials uniform in R4, start by IK, run until the arm
# settles (|q_dot| < 0.02 rad/s held 0.5 s) or 30 s pass. Table II's main rows are the paper's uniform
# obstacles (the same trials as suites/jaco_obstacles_paper.yaml); blocking_trials adds 200 trials per
# obstacle count whose first obstacle crosses the straight start-goal segment (uniform obstacles do in
# under 5 % of the trials), enough to tell a large difference between the controllers (95 % intervals
# of about +-6 points).
protocol: {trials: 1000, seed: 2024, max_time_s: 30.0, settle_speed: 0.02, settle_hold_s: 0.5, batch: 50, workers: 2,
           blocking_trials: 200}
# OSC gains of the Appendix's controllers, tuned once on 50 trials of another seed (see the README).
# The avoidance controller (jailer/controllers/avoid.py, the distillation's teacher and Table II's avoid row) with
# its influence distance rho lowered from 10 to 5 cm, chosen on 200 validation trials with 3 obstacles (seed 4711 + 3,
# never Table II's), now that the link spheres cover the arm's meshes: collision-free / success@1cm 99.0 / 79.0 % at
# rho 10 cm, 99.0 / 91.5 % at 7 cm, 100 / 94.0 % at 5 cm (5 cm with repulsion_speed 0.3: 98.0 / 94.5 %); at 5 cm
# 100 / 95.0 % with 1 obstacle, 98.0 / 96.5 % with 2. The wider margin kept the hand off goals near obstacles.
baselines:
  osc_v: {kappa_p: 2.0, k_d: 20.0, alpha: 0.5}
  osc_a: {kappa_p: 16.0, kappa_d: 8.0, k_d: 4.0, alpha: 1.0}
  avoid: {influence: 0.05}
obstacles:
  count_min: 1
  count_max: 3
  radius: 0.08
  clearance: 0.05
  lambda_obs: 0.1
  d_max: 0.05
  observe_clip: 0.3
  friction: 1.0
  blocking_share: 0.5
  penetration_penalty: 5.0
  end_rollout_on_penetration: true
  observe_centers: true
