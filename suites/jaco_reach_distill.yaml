# A second stage for the committed jaco_reach policy (issue 13, Table I row "policy_distilled"): its
# median is 0.13 cm, but 15 of Table I's 1000 trials end 21-97 cm away and set the mean (0.84 cm). Those
# arms start folded or far across the torus and wind joint 1 or press joint 3 into a limit. The
# resolved-rate controller (baselines.avoid, no obstacles: kappa 4/s, null-space pull to home), clamped
# at the joint limits (limit_clamp 0.02 rad: without it it stalls against joint 3's lower limit near the
# base axis), reaches 99.8 % of 500 validation trials (seed 4711), 0.01 cm on average. This stage distils
# it (DAgger, training.distill) nearly everywhere, as for the Gen3 (suites/gen3_annulus_distill.yaml):
# - goal_margin 0.05: within 5 cm of the goal the label is the controller's alone (blended out to 10 cm);
# - far_margin 0.05: beyond 10 cm from the goal the label is the controller's alone (blended out to 5 cm);
#   with both margins every label is at least half the controller's;
# - limit_margin 0.3: near a joint limit the label is the controller's too;
# - 30 % of the rollouts start at IK solutions found from random angles (start_branch_share), the
#   folded branches of Table I's misses.
# 4 M robot-steps in 16 rounds from results/policies/jaco_reach/best.pt, no PPO after (max_env_steps 0).
# Chosen on 1000 validation trials (seed 4711, `bench eval` with the protocol; never Table I's), success@1cm /
# mean / p99 / trials above 5 cm, in the order tried (each 2 M steps, the clamped teacher, limit_margin 0.3):
# - limit_margin only: 500 trials 99.0 %, 0.82 cm, 4 above 5 cm, the start policy's misses but one;
# - far_margin 0.05 (the labels within 5 cm the start policy's own; committed until 2026-12-21): 98.4 %,
#   0.28 cm, p99 7.3 cm, 12 above 5 cm, 9 of them 5-10 cm off: in the blend a start policy that drives the
#   hand away and the controller that drives it back cancel, and the student rests there (its Table I:
#   97.5 %, 0.41 cm, 18 above 5 cm, most 7-9 cm off);
# - far_margin 0.05 with training.distill.far_retreat (the controller's label alone beyond 5 cm wherever the
#   start policy moves the hand away): 96.9 %, 0.32 cm, 12 above 5 cm;
# - far_margin 0.02 (blend 2-4 cm): 98.4 %, 0.26 cm, p99 2.13 cm, 4 above 5 cm; the misses moved into the
#   narrower blend (12 trials rest 1-5 cm off);
# - goal_margin 0.05 and far_margin 0.05 (this suite; 11:31): 97.9 %, 0.33 cm, p99 1.79 cm, 2 above 5 cm
#   (median 0.24 cm, against 0.17 with far_margin 0.02: the cloned controller is a little less precise at the
#   goal than the start policy, but it has no blend to rest in); on 1000 more validation trials (seed 4713)
#   98.6 %, 0.32 cm, median 0.24 cm, p99 1.43 cm, 3 above 5 cm;
# - the same with 256-unit layers (ppo.hidden_dims, widened from the start policy; 16:59, fit 0.010 against 0.022):
#   97.4 %, 0.32 cm, median 0.14 cm, p99 3.20 cm, 8 above 5 cm: finer at the goal, a longer tail;
# - the same with 4 M steps in 8 rounds (committed until 2026-12-21 evening, 29:34; rounds 1-4 repeat the 2 M run's to the last digit, the
#   student's rollouts ended by a reset 0.5 / 0.5 / 0.8 / 0.0 % in rounds 4-7): 98.1 %, 0.21 cm, median 0.12 cm,
#   p99 2.01 cm, 4 above 5 cm; seed 4713: 98.7 %, 0.20 cm, median 0.12 cm, p99 1.55 cm, 3 above 5 cm. Over the 2000
#   validation trials 98.4 % against 98.25 %, 0.21 against 0.33 cm, 7 above 5 cm against 5 (a difference that 2000
#   trials do not resolve): committed then for the halved median and the mean.
# - the same 4 M steps in 16 rounds (this suite, 46:33, 2026-12-21): fit 0.0150 against 0.0198 after the last round, the
#   student's rollouts ended by a reset 0.0-1.4 % in rounds 7-16; 97.9 %, 0.20 cm, median 0.14 cm, p99 2.17 cm, 1 above
#   5 cm (9.9 cm); seed 4713: 98.7 %, 0.20 cm, median 0.14 cm, p99 1.36 cm, 4 above 5 cm. Over the 2000 validation trials
#   98.3 % against 98.4 %, 0.20 against 0.21 cm, 5 above 5 cm against 7: committed for the tail, the one aim of Table I
#   left open, though 2000 trials do not resolve 5 from 7 either (median 0.14 against 0.12 cm). The tail it aims at:
#   the 8-round student's six validation trials above 3 cm (seed 4711) are all reached by the clamped controller
#   alone (0.00 cm); the student follows it for a second, then takes another branch (on the 24 cm trial the
#   controller turns joint 1 by 2.55 rad, the student does not) and stalls: states the data set barely holds.
#   Table I after the choice: 98.2 %, 0.26 cm, median 0.14 cm, p99 2.93 cm, 4 above 5 cm (the 8-round stage's: 98.2 %,
#   0.18 cm, p99 1.29 cm, 3): kept, as chosen on validation; the two miss different trials.
# - the same with env.start_replay_share 0.15 (15 % of the rollouts restart from the start posture and goal of a
#   rollout that ended over 5 cm off; 45:24, 2026-12-22): 8-20 % of the student's 8 s rollouts ended over 5 cm off in
#   rounds 4-16 (mostly unfinished, not stalled), fit 0.023; first 500 trials of seed 4711 97.8 %, 0.29 cm, 3 above
#   5 cm (this suite's 98.8 %, 0.20 cm, 1); seeds 4713 / 4715: 98.8 / 98.7 %, 0.23 / 0.27 cm, median 0.17 cm, p99
#   1.09 / 1.08 cm, 2 / 5 above 5 cm (this suite 4 / 2, p99 1.36 / 1.77 cm, median 0.14 cm). Not committed.
# - this suite with env.rollout_s 12 instead of 8 (50:36, the first two rounds beside another run, about 41 min alone,
#   2026-12-22): the student's rollouts that ended over 5 cm off fell to 3-6 % in rounds 11-16 (the 8 s replay run's
#   8-20 %), fit 0.0104 (this suite 0.0150). On all five validation sets (seeds 4711 / 4713 / 4715 / 4717 / 4719, 1000
#   trials each): 98.5 / 99.1 / 98.9 / 98.8 / 99.0 %, mean 0.27 / 0.19 / 0.19 / 0.20 / 0.21 cm, above 5 cm 3 / 1 / 2 / 1 /
#   3; over the 5000 98.9 %, 0.21 cm, median 0.12 cm, p99 1.10 cm, 10 above 5 cm (2.0 in 1000), six of them 30-55 cm
#   off (this suite: 98.7 %, 0.20 cm, median 0.14 cm, p99 1.57 cm, 7 above 5 cm). More precise at the goal, a heavier
#   gross tail, the aim still open: not committed. (Its far labels for the obstacle stage, 31:07: collision-free 95.0 /
#   91.8 / 88.0 %, success over those 96.3 / 92.6 / 87.5 %, 0.74 / 1.08 / 1.12 cm: no better; suites/jaco_obstacles.yaml.)
# Where the 12 s stage's gross misses are (each re-simulated with the student and the clamped teacher, 2026-12-22): 7
#   of its 10 are reaches across the torus (start and goal azimuths 130-180 deg apart, about 8 % of uniform trials); six
#   end 30-55 cm off with joints 2 and 3 both at their lower limits, joint 1 turned 0.1-0.9 rad where the teacher turns
#   it 2.0-3.0 rad and reaches every one. From the trapped posture the teacher gets out (0.00 cm, five settled in 11-17 s), the student drives
#   joints 2 and 3 further in: the data set holds no such states. Two tries at putting them in, each not committed:
# - the 12 s stage with env.start_replay_share 0.1 and replay_error 0.10 m (only rollouts that ended 10 cm off are
#   replayed; 33:45): seeds 4711 / 4713 / 4715 98.6 / 98.8 / 99.0 %, 0.32 / 0.26 / 0.23 cm, median 0.19 cm, 4 / 5 / 4
#   above 5 cm (13 in 3000, 11 of them across the torus, now at goals near the base axis with joint 3 at its limit);
# - the 12 s stage with env.goal_far_share 0.3 (three tenths of the goals the farthest of 4 uniform ones from the hand;
#   38:17): over the five validation sets 98.7 %, 0.31 cm, median 0.16 cm, p99 1.33 cm, 19 above 5 cm (7 / 6 / 4 / 0 / 2),
#   seven of them 44-72 cm off from starts at full reach with joint 2 at its lower limit and joint 5 at its upper one.
#   Each change of the start or goal distribution moved the trap to other postures rather than removing it.
name: jaco_reach_distill
robot: jaco
seed: 0
output: runs/jaco_reach_distill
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
  distill: {env_steps: 4000000, rounds: 16, batch_size: 2048, epochs: 8, fit_threads: 2, limit_margin: 0.3, goal_margin: 0.05, far_margin: 0.05}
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
