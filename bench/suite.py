"""Suite files: the declarative, validated description of one benchmark run.

A suite is YAML whose only reader is :func:`load_suite`; the result is a frozen :class:`Suite`.
Any problem (YAML syntax, a missing field, a wrong type, an unknown key, a curriculum that is not
nested) raises :class:`SuiteError` with one message naming the file, the field and what is allowed.

Every number must be finite (NaN and ±inf are refused where they are read, with the field's name)
and lie within a sane range: the upper bounds (e.g. 4096 robots, 100 physics substeps, dt ≤ 0.1 s,
rollouts ≤ 600 s, coordinates and radii ≤ 10 m) are far beyond any meaningful run and are there to
turn a typo into a message instead of hours of work or gigabytes of memory.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Annotated, ClassVar, Literal

import numpy as np
import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    SerializationInfo,
    ValidationError,
    model_serializer,
    model_validator,
)

from jailer.controllers import AvoidanceGains, OSCGains
from jailer.env import EnvConfig, RewardConfig
from jailer.obstacles import ObstacleConfig, ObstaclePlacementError, place_obstacles
from jailer.pose import PoseConfig
from jailer.robots import ROBOTS
from jailer.sim import InterfaceConfig
from jailer.workspaces import Region, check_nested


class SuiteError(Exception):
    """A suite file that cannot be used, with a message meant for the person who wrote it."""


MAX_SEED = 2**32 - 1
MAX_WIDTH = 4096
"""Largest hidden layer, robot count of an environment and trial batch."""
MAX_TRIALS = 100_000
MIN_ROLLOUT_STEPS = 10
"""A rollout (training or evaluation) must span at least this many control periods."""


HASH_DUMP = "parsed_suite_hash"
"""The serialisation context key of :func:`canonical_suite_json`'s dump."""


class FieldProblem(ValueError):
    """A model validator's complaint about one field (``field``, relative to the validated model),
    so that the message names that field rather than the model."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message)
        self.field = field
        self.message = message


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)
    later_defaults: ClassVar[dict[str, object]] = {}
    """Fields that came after committed runs, with the values those runs had (a field's default, or
    the value it takes when not given): at those values the hash's dump (:func:`canonical_suite_json`)
    leaves them out, so the parsed hash of a suite written before them (:func:`parsed_suite_hash`, the
    key of its kept table rows and of ``--resume``) stays what it was. Other dumps keep every field, so
    that a dump validates back to the same model."""

    @model_serializer(mode="wrap")
    def _without_later_defaults(self, handler, info: SerializationInfo):
        dumped = handler(self)
        if (info.context or {}).get(HASH_DUMP):
            for name, default in self.later_defaults.items():
                if getattr(self, name) == default:
                    dumped.pop(name, None)
        return dumped


class Curriculum(_Frozen):
    """Nested regions R_1 ⊂ … ⊂ R_k; move on when the mean end-of-rollout error of the last
    ``window_rollouts`` training rollouts is below ``threshold_cm`` (paper, Sec. II-C)."""

    threshold_cm: float = Field(1.0, gt=0, le=100)
    window_rollouts: int = Field(128, ge=1, le=1_000_000)
    regions: tuple[Region, ...] = Field(min_length=1)

    @model_validator(mode="after")
    def _nested(self) -> Curriculum:
        check_nested(self.regions)
        return self


class PPOConfig(_Frozen):
    """rsl-rl PPO and network settings."""

    num_steps_per_env: int = Field(32, ge=1, le=10_000)
    learning_rate: float = Field(1e-3, gt=0, le=1)
    schedule: Literal["adaptive", "fixed"] = "adaptive"
    desired_kl: float = Field(0.01, gt=0)
    gamma: float = Field(0.99, gt=0, le=1)
    lam: float = Field(0.95, gt=0, le=1)
    clip_param: float = Field(0.2, gt=0)
    entropy_coef: float = Field(0.005, ge=0)
    value_loss_coef: float = Field(1.0, ge=0)
    clipped_value_loss: bool = Field(True, description="rsl-rl's value clipping: a state's value moves at most "
                                     "clip_param per update")
    num_learning_epochs: int = Field(5, ge=1, le=1000)
    num_mini_batches: int = Field(4, ge=1, description="at most the samples of an iteration, "
                                                       "env.num_robots × num_steps_per_env")
    max_grad_norm: float = Field(1.0, gt=0)
    init_std: float = Field(0.5, gt=0, le=10,
                            description="in units of the joint velocity limits; rsl-rl caps the std at 10")
    min_std: float = Field(0.01, gt=0, le=10, description="at most init_std")
    hidden_dims: tuple[Annotated[int, Field(ge=1, le=MAX_WIDTH)], ...] = Field((128, 128, 128), min_length=1)
    activations: tuple[Literal["tanh", "elu", "relu", "selu", "identity"], ...] = ("tanh", "tanh", "elu")
    obs_normalization: bool = True
    overlap: bool = Field(True, description="collect the rollouts in worker processes beside the learner's update "
                                            "(bench.training.OverlapTrainer), without a lag unless policy_lag 1 "
                                            "says so; false: rsl-rl's loop, collect then update, in this process "
                                            "(the default until 2026-12-25: suites written before then say which "
                                            "they ran)")
    overlap_weight_clip: float = Field(2.0, gt=0, description="truncation of the importance weight "
                                                              "π_θk / π_θk−1 of overlapped updates (2: the "
                                                              "committed policies, R3 within 1.3 × the "
                                                              "synchronous steps on 1 of 6 seeds; 1: on 4 of 6, "
                                                              "and no better policy on validation: README)")
    overlap_ratio: Literal["current", "behaviour"] = Field(
        "current", description="what the clipped ratio of an overlapped update is taken against: 'current', "
        "the policy θ_k the update starts from, with the advantages weighted by π_θk / π_θk−1 (decoupled "
        "PPO); 'behaviour', the policy θ_k−1 that collected the samples, unweighted (APPO; it drove the adaptive "
        "rate to its 1e-5 floor and passed R1 about twice as late on 3 seeds: README)")
    overlap_renormalize: bool = Field(
        False, description="with overlap_ratio 'current': normalise the weighted advantages again to mean 0 and "
        "std 1, the scale rsl-rl gives the synchronous update's advantages (R3 within 1.3 × the synchronous "
        "steps on 4 of 6 seeds, but no better policy at equal steps than without: README)")
    overlap_trace: bool = Field(
        False, description="with overlap_ratio 'current': cut GAE's trace at each later action by "
        "min(1, π_θk / π_θk−1) and take the value targets V + min(1, π_θk / π_θk−1)·A (V-trace's "
        "truncated traces, Espeholt et al. 2018), so that the advantages are θ_k's and not θ_k−1's (with "
        "weight clip 1: R3 within 1.3 × the synchronous steps on 3 of 6 seeds, clip 1 alone on 4: README)")
    policy_lag: Literal[0, 1] = Field(
        0, description="with overlap: updates between the policy that collects a rollout and the policy "
        "updated on it; 0 (the default with overlap) launches rollout k+1 once the actor's part of update k is "
        "done, with θ_{k+1}'s actor, and runs the critic's part beside it: no lag, the numbers of rsl-rl's "
        "update in one piece, about 1.17 × the synchronous speed with actor_update_threads 2 and at the "
        "synchronous loop's success@1cm over seeds 0-6 to 4.9 M (README); 1 overlaps the whole update with "
        "the collection by θ_k (1.28 ×, but R3 passed later: README), as the shipped curriculum suites' "
        "committed policies were trained; without overlap it is 1 and may not be set")
    overlap_from: Literal["start", "final_region"] = Field(
        "start", description="with overlap and policy_lag 1: when the lag begins; 'final_region': rollouts are "
        "collected without lag (policy_lag 0's pipeline, at parity with the synchronous loop through the "
        "curriculum) until the curriculum reaches its final region, and overlapped from then on (seeds 0-3 "
        "to 4.9 M: 1.25 × the synchronous speed, 90/96/99/96 % on the regression trials against 98/94/99/99 %: "
        "README)")
    overlap_launch_epoch: int = Field(
        0, ge=0, description="with overlap and policy_lag 1: the epochs of update k run before rollout k+1 is "
        "launched, with the policy after them (0: at the start of the update, a lag of one whole update; "
        "e: a lag of the last num_learning_epochs − e epochs, and e epochs of the update not overlapped; 1 of 5 "
        "with weight clip 1: R3 within 1.3 × the synchronous steps on 3 of 6 seeds at 1.25 × the synchronous "
        "speed: README)")
    actor_update_threads: int = Field(
        2, ge=1, le=256, description="with overlap: torch threads for the actor's part of an update that is not "
        "lagged (policy_lag 0, or before the final region with overlap_from 'final_region'), while the collection "
        "workers wait for the new actor; the critic's part then runs on training.torch_threads beside the next "
        "rollout. 1: the numbers of rsl-rl's update in one piece, to the last bit; 2 (the default with policy_lag "
        "0; else 1) on two cores: 1.12 × faster again in one benchmark run, other last digits (README)")
    noise_correlation: float = Field(0.0, ge=0, lt=1, description="ρ per control step of the AR(1) process "
                                     "that drives the exploration noise (overlap only; 0: independent noise)")

    later_defaults: ClassVar[dict[str, object]] = {"overlap_ratio": "current", "overlap_renormalize": False,
                                                   "overlap_trace": False, "policy_lag": 1,
                                                   "overlap_launch_epoch": 0, "overlap_from": "start",
                                                   "actor_update_threads": 1}

    @model_validator(mode="wrap")
    @classmethod
    def _lag_defaults(cls, data, handler) -> PPOConfig:
        """The defaults that depend on the loop: ``policy_lag`` is 0 with overlap and 1 without (where it
        has no use), ``actor_update_threads`` 2 with overlap and policy_lag 0 and 1 otherwise."""
        if not isinstance(data, dict) or ("policy_lag" in data and "actor_update_threads" in data):
            return handler(data)
        probe = handler({"policy_lag": 1, "actor_update_threads": 1, **data})
        lag = probe.policy_lag if "policy_lag" in data else 0 if probe.overlap else 1
        threads = data.get("actor_update_threads", 2 if probe.overlap and lag == 0 else 1)
        return handler({**data, "policy_lag": lag, "actor_update_threads": threads})

    @model_validator(mode="after")
    def _layers(self) -> PPOConfig:
        if len(self.activations) != len(self.hidden_dims):
            raise ValueError("activations needs one entry per hidden layer")
        if self.noise_correlation > 0 and not self.overlap:
            raise FieldProblem("noise_correlation", "needs overlap: true (the collection workers draw the "
                                                    f"correlated noise) (got {self.noise_correlation:g})")
        if self.overlap_ratio != "current" and not self.overlap:
            raise FieldProblem("overlap_ratio", f"needs overlap: true (got {self.overlap_ratio!r})")
        if self.overlap_renormalize and (not self.overlap or self.overlap_ratio != "current"):
            raise FieldProblem("overlap_renormalize", "needs overlap: true and overlap_ratio 'current' (it "
                                                      "renormalises the importance-weighted advantages)")
        if self.overlap_trace and (not self.overlap or self.overlap_ratio != "current"):
            raise FieldProblem("overlap_trace", "needs overlap: true and overlap_ratio 'current' (it cuts "
                                                "the traces by the importance weights π_θk / π_θk−1)")
        if self.policy_lag != 1 and not self.overlap:
            raise FieldProblem("policy_lag", f"needs overlap: true (got {self.policy_lag})")
        if self.overlap_launch_epoch and (not self.overlap or self.policy_lag != 1):
            raise FieldProblem("overlap_launch_epoch", "needs overlap: true and policy_lag 1 "
                                                       f"(got {self.overlap_launch_epoch})")
        if self.actor_update_threads != 1 and not self.overlap:
            raise FieldProblem("actor_update_threads", f"needs overlap: true (got {self.actor_update_threads})")
        if self.overlap_from != "start" and (not self.overlap or self.policy_lag != 1):
            raise FieldProblem("overlap_from", f"needs overlap: true and policy_lag 1 (got {self.overlap_from!r})")
        if self.overlap_launch_epoch >= self.num_learning_epochs:
            raise FieldProblem("overlap_launch_epoch", "must be below num_learning_epochs "
                                                       f"({self.num_learning_epochs}) (got {self.overlap_launch_epoch})")
        if self.min_std > self.init_std:
            raise FieldProblem("min_std",
                               f"must not exceed init_std ({self.init_std:g}) (got {self.min_std:g})")
        return self


ShareDecay = Annotated[float, Field(ge=0, le=1)]
DaggerRounds = Annotated[int, Field(ge=1, le=100)]
TeacherDistance = Annotated[float, Field(gt=0, le=1.0)]
Repulsion = Literal["push", "damper"]
"""Bounds shared by a distillation's label settings and the members that replace them."""


class DistillMember(_Frozen):
    """One more student of an ensemble (``training.distill.members``): the suite's distillation with
    these of its label and DAgger settings replaced (unset: the suite's)."""

    rounds: DaggerRounds | None = None
    teacher_share_decay: ShareDecay | None = None
    teacher_influence: TeacherDistance | None = None
    teacher_repulsion: Repulsion | None = None
    teacher_safety_gap: TeacherDistance | None = None

    later_defaults: ClassVar[dict[str, object]] = {"rounds": None}


class DistillConfig(_Frozen):
    """Behaviour cloning of the analytic avoidance controller (``baselines.avoid``) into the policy
    before PPO (:mod:`bench.distill`; obstacle suites, or any suite with ``limit_margin`` or ``goal_margin``).
    ``teacher``: ``avoid`` everywhere, or ``avoid_near_obstacles``: the avoidance controller where an
    arm's nearest link sphere is within ``teacher_blend[0]`` · ρ of an obstacle, the policy the run
    started from (``training.init_from``) beyond ``teacher_blend[1]`` · ρ, blended linearly in between."""

    teacher: Literal["avoid", "avoid_near_obstacles"] = "avoid_near_obstacles"
    teacher_blend: tuple[float, float] = Field(
        (0.5, 1.0), description="gaps, in units of the avoidance controller's influence distance ρ, below which "
        "the label is the controller's alone and above which it is the start policy's alone")
    env_steps: int = Field(ge=1, le=10**9, description="robot-steps collected over all rounds")
    rounds: DaggerRounds = Field(4, description="DAgger rounds; the first is driven by the teacher alone")
    teacher_share_decay: ShareDecay = Field(0.5, description="share of rollouts the teacher drives in "
                                                                    "round r: this to the power r")
    epochs: int = Field(5, ge=1, le=1000, description="passes over the data set after each round")
    fit_pairs: int | None = Field(None, ge=1, le=10**10, description="pairs each round's fit draws, in "
                                  "minibatches of passes over the whole data set (each pass a new order), the "
                                  "last pass cut short; unset: epochs passes, so later rounds fit longer as the "
                                  "data set grows (rounds 1-4 of 4: 1, 2, 3, 4 times the first round's fit)")
    near_weight: float = Field(1.0, ge=1.0, le=1000.0, description="weight in the fit of a pair whose label is "
                               "the avoidance controller's, relative to one whose label is the start policy's "
                               "(linear in the blend); 4 was measured no better than 1 (suites/jaco_obstacles.yaml)")
    limit_margin: float = Field(0.0, ge=0.0, le=3.0, description="with avoid_near_obstacles, rad: within this of a "
                                "bounded joint's limit the label is the avoidance controller's too, linearly to "
                                "all of it at the limit (0: off; 0.3 on the reaching suite left its tail as it was: "
                                "README, Table I)")
    goal_margin: float = Field(0.0, ge=0.0, le=1.0, description="with avoid_near_obstacles, m: within this of the "
                               "goal the label is the avoidance controller's alone, blended linearly to none at twice it "
                               "(0: off): the controller comes to rest there, where a policy may chatter")
    far_margin: float = Field(0.0, ge=0.0, le=2.0, description="with avoid_near_obstacles, m: beyond twice this from "
                              "the goal the label is the avoidance controller's alone, blended linearly to none at it "
                              "(0: off): the controller gets there from any start, the start policy is precise at the goal")
    far_retreat: bool = Field(False, description="with far_margin: beyond the margin the label is the controller's "
                              "alone wherever the start policy's action moves the hand away from the goal (a blend of "
                              "the two opposed commands comes to rest between them)")
    far_policy: str | None = Field(None, description="with far_margin: a reaching checkpoint (a run's best.pt, "
                                   "widened like training.init_from; it ignores the obstacle inputs) whose action "
                                   "is the label beyond the margin instead of the avoidance controller's: a policy "
                                   "that reaches from every start, where the start policy is trapped at a joint "
                                   "limit, and the start policy's precision near the goal")
    teacher_influence: TeacherDistance | None = Field(None, description="m: the teacher's ρ, its influence "
                                            "distance and the unit of teacher_blend (default: baselines.avoid."
                                            "influence, which Table II's avoid row keeps): a wider margin in the labels "
                                            "only, headroom for the student's imitation error near obstacles")
    teacher_repulsion: Repulsion | None = Field(
        None, description="the teacher's repulsion law in the labels (default: baselines.avoid.repulsion, which "
        "Table II's avoid row keeps): with damper a link may rest anywhere beyond the safety gap, where the push "
        "holds it about ρ − g off, and the blend with the start policy comes to rest 1-2 cm from the goal")
    teacher_safety_gap: TeacherDistance | None = Field(None, description="m: the damper's g_s in the labels "
                                             "(default: baselines.avoid.safety_gap)")
    members: tuple[DistillMember, ...] = Field(
        (), description="more students, each distilled in a run of its own with these settings replaced; the "
        "exported policy is the mean action of this distillation's student and theirs (an ensemble: the students' "
        "imitation errors near obstacles differ, and their mean errs less, suites/jaco_obstacles.yaml)")
    batch_size: int = Field(4096, ge=1)
    learning_rate: float = Field(5e-4, gt=0, le=1)
    fit_threads: int = Field(1, ge=1, le=256, description="torch threads of the fit, while the simulation "
                                                          "workers wait")
    concurrent_members: int = Field(1, ge=1, le=64, description="with members: students distilled at once, each "
                                    "in a process of its own with the simulation workers and fit threads above "
                                    "(the same students to the bit as one at a time); with env.workers 1 and "
                                    "fit_threads 1 each member takes one core, and two run side by side on two")

    @model_validator(mode="after")
    def _blend(self) -> DistillConfig:
        inner, outer = self.teacher_blend
        if not 0 <= inner < outer:
            raise FieldProblem("teacher_blend", f"must be two gaps [inner, outer] with 0 <= inner < outer, in units "
                                                f"of ρ (got {list(self.teacher_blend)})")
        if self.far_retreat and self.far_margin == 0:
            raise FieldProblem("far_retreat", "needs far_margin > 0 (it acts beyond that margin)")
        if self.far_policy is not None and self.far_margin == 0:
            raise FieldProblem("far_policy", "needs far_margin > 0 (its label is the one beyond that margin)")
        if self.far_policy is not None and self.far_retreat:
            raise FieldProblem("far_retreat", "is the controller's label beyond far_margin; with far_policy that "
                                              "label is the policy's (use one of them)")
        for name in ("limit_margin", "goal_margin", "far_margin"):
            if getattr(self, name) > 0 and self.teacher != "avoid_near_obstacles":
                raise FieldProblem(name, "needs teacher: avoid_near_obstacles (with teacher: avoid every label is "
                                         f"the controller's already) (got {getattr(self, name):g})")
        return self

    def member_configs(self) -> tuple[DistillConfig, ...]:
        """The distillations of the ensemble: this one (without members), then one per member."""
        own = self.model_copy(update={"members": (), "concurrent_members": 1})   # each member a run of one
        return (own, *(DistillConfig.model_validate({**own.model_dump(), **member.model_dump(exclude_none=True)})
                       for member in self.members))

    def teacher_gains(self, avoid: AvoidanceGains) -> AvoidanceGains:
        """The avoidance controller that labels the pairs: ``baselines.avoid`` with its ρ, repulsion
        law and safety gap replaced by ``teacher_influence``, ``teacher_repulsion`` and
        ``teacher_safety_gap`` where those are set."""
        update = {name: value for name, value in (("influence", self.teacher_influence),
                                                  ("repulsion", self.teacher_repulsion),
                                                  ("safety_gap", self.teacher_safety_gap)) if value is not None}
        if not update:
            return avoid
        return AvoidanceGains.model_validate({**avoid.model_dump(), **update})


class CriticWarmup(_Frozen):
    """PPO's first ``iterations`` train only the critic, at a fixed ``learning_rate``; the actor (mean
    and std) is held. After a stage that fitted only the actor (``training.distill``) or a transfer
    to another reward (the penetration termination), the start critic's values are those of another
    task, and their advantages move a cloned actor before the critic has learnt its returns (the
    warm-up of BC-then-RL fine-tuning, Ramrakhya et al., PIRLNav, CVPR 2023). PPO then continues at
    ``ppo.learning_rate``."""

    iterations: int = Field(ge=1, le=100_000)
    learning_rate: float = Field(1e-3, gt=0, le=1)


class TrainingConfig(_Frozen):
    """Budget and bookkeeping of a training run."""

    max_env_steps: int = Field(ge=0, le=10**11, description="robot-steps over all robots (0: none, after "
                                                            "training.distill)")
    checkpoint_interval: int = Field(100, ge=1, description="iterations between checkpoints")
    eval_interval: int = Field(100, ge=1, description="iterations between evaluations on every region")
    progress_interval: int = Field(10, ge=1, description="iterations between progress lines")
    stop_when_final_region_passes: bool = False
    torch_threads: int = Field(1, ge=1, le=256)
    init_from: str | None = Field(None, description="checkpoint (.pt) of a trained policy to start from; with "
                                                    "obstacles, its first layer is widened (transfer learning)")
    transfer_std: float | None = Field(None, gt=0, le=10,
                                       description="action std to restart exploration at after init_from")
    transfer_trainable: Literal["all", "new_inputs"] = Field(
        "all", description="what of the actor trains after init_from widened it: everything, or only its "
        "first-layer weights on the new inputs (the transferred weights and the action std stay fixed)")
    transfer_optimizer: bool = Field(
        False, description="after init_from, continue with the checkpoint's Adam moments and learning rate "
        "(widened with zeros for new inputs) instead of a fresh Adam at ppo.learning_rate")
    validation_trials: int = Field(0, ge=0, le=100_000, description="protocol trials from validation_seed that "
                                                                    "select best.pt (position suites; 0: the "
                                                                    "sequential evaluation selects)")
    validation_seed: int = Field(4711, ge=0, description="seed of the validation trials; never the protocol's")
    validation_interval: int = Field(500, ge=1, description="iterations between validations on the final region")
    distill: DistillConfig | None = Field(None, description="before PPO, clone the analytic avoidance controller "
                                                            "into the policy (obstacle suites; without obstacles "
                                                            "near joint limits)")
    critic_warmup: CriticWarmup | None = Field(None, description="first PPO iterations that train only the critic")


class EvaluationConfig(_Frozen):
    """The evaluation used while training (Fig. 3) and at the end of a run.

    Each evaluation robot starts at home and reaches ``rollouts_per_robot`` goals in sequence, each
    for ``rollout_s`` with the deterministic policy; the error is ‖δx‖ at the end of each rollout.
    """

    num_robots: int = Field(64, ge=1, le=MAX_WIDTH)
    rollouts_per_robot: int = Field(2, ge=1, le=1000)
    rollout_s: float = Field(10.0, gt=0, le=600)
    seed: int = Field(12345, ge=0, le=MAX_SEED)
    final_rollouts_per_robot: int = Field(4, ge=1, le=1000)


class ProtocolConfig(_Frozen):
    """The paper's evaluation protocol (Table I): see :mod:`bench.evaluate`."""

    trials: int = Field(1000, ge=1, le=MAX_TRIALS)
    seed: int = Field(2024, ge=0, le=MAX_SEED)
    max_time_s: float = Field(30.0, gt=0, le=600, description="s, at least env.dt")
    settle_speed: float = Field(0.02, gt=0, description="rad/s, on the norm of q̇")
    settle_hold_s: float = Field(0.5, gt=0, description="s, at most max_time_s")
    batch: int = Field(50, ge=1, le=MAX_WIDTH, description="trials simulated together in one world")
    workers: int = Field(2, ge=0, le=256, description="processes running batches; 0 or 1: in this process")
    obstacle_trials: int = Field(350, ge=0, le=MAX_TRIALS, description="Table II: trials per obstacle count "
                                                                       "(suites with obstacles)")
    obstacle_counts: tuple[Annotated[int, Field(ge=0, le=64)], ...] = Field((1, 2, 3), min_length=1)
    blocking_trials: int = Field(0, ge=0, le=MAX_TRIALS, description="Table II: trials per obstacle count "
                                 "whose first obstacle crosses the straight start-goal segment (0: none)")
    interface: InterfaceConfig | None = Field(None, description="robot interface of the trials (reference mode, "
                                                                "filter, gains, noise, latency); default: ideal")


class Baselines(_Frozen):
    """Gains of the Appendix's operational space controllers, tuned once (see the README), and of
    the analytic avoidance controller (:mod:`jailer.controllers.avoid`; its defaults, set once and
    not tuned on any table's trials)."""

    osc_v: OSCGains = OSCGains(kappa_p=2.0, k_d=20.0, alpha=0.5)
    osc_a: OSCGains = OSCGains(kappa_p=16.0, kappa_d=8.0, k_d=4.0, alpha=1.0)
    avoid: AvoidanceGains = AvoidanceGains()


class LoggingConfig(_Frozen):
    """Dataset logging (``bench/logging``): every training step of every robot, one MCAP file per
    curriculum region, plus the final evaluation. ``transform_every``: steps between link-pose
    (``/tf``) messages; the RL step records hold every step."""

    enabled: bool = True
    transform_every: int = Field(10, ge=1)


class Suite(_Frozen):
    name: str
    robot: str
    seed: int = Field(ge=0, le=MAX_SEED)
    output: str = Field(description="run folder, relative to the working directory")
    workspace: Region
    curriculum: Curriculum
    env: EnvConfig = EnvConfig()
    reward: RewardConfig = RewardConfig()
    ppo: PPOConfig = PPOConfig()
    training: TrainingConfig
    evaluation: EvaluationConfig = EvaluationConfig()
    protocol: ProtocolConfig = ProtocolConfig()
    baselines: Baselines = Baselines()
    logging: LoggingConfig = LoggingConfig()
    obstacles: ObstacleConfig | None = None
    pose: PoseConfig | None = Field(None, description="reach a position and an orientation (jailer.pose)")

    @model_validator(mode="after")
    def _consistent(self) -> Suite:
        if self.robot not in ROBOTS:
            raise ValueError(f"robot {self.robot!r} is not registered; allowed: {sorted(ROBOTS)}")
        if not self.curriculum.regions[-1].within(self.workspace):
            raise ValueError("the last curriculum region must lie inside the workspace")
        if self.env.workers > self.env.num_robots:
            raise ValueError("env.workers must not exceed env.num_robots")
        self._check_timing()
        samples = self.env.num_robots * self.ppo.num_steps_per_env
        if self.ppo.num_mini_batches > samples:
            raise FieldProblem("ppo.num_mini_batches",
                               f"must not exceed the samples of an iteration, env.num_robots × "
                               f"ppo.num_steps_per_env = {samples} (got {self.ppo.num_mini_batches})")
        if self.training.validation_trials and self.training.validation_seed == self.protocol.seed:
            raise FieldProblem("training.validation_seed",
                               f"must differ from protocol.seed ({self.protocol.seed}): checkpoints are chosen on "
                               "trials of their own, never on the table's")
        if self.training.validation_trials and (self.obstacles is not None or self.pose is not None):
            raise FieldProblem("training.validation_trials",
                               "needs a position suite without obstacles (the Table I protocol scores positions)")
        distill = self.training.distill
        if (distill is not None and self.obstacles is None
                and distill.limit_margin == distill.goal_margin == distill.far_margin == 0):
            raise FieldProblem("training.distill", "needs obstacles (the teacher is the obstacle-avoiding controller), "
                                                   "or without them training.distill.limit_margin, goal_margin or "
                                                   "far_margin > 0 (the controller's labels near the joint limits, near "
                                                   "the goal or away from it)")
        if self.training.max_env_steps == 0 and self.training.distill is None:
            raise FieldProblem("training.max_env_steps", "must be at least 1 (0 only after training.distill)")
        if (self.training.distill is not None and self.training.distill.teacher == "avoid_near_obstacles"
                and self.training.init_from is None):
            raise FieldProblem("training.distill.teacher", "avoid_near_obstacles needs training.init_from: away "
                                                           "from obstacles the teacher is the policy the run starts from")
        if distill is not None:
            for i, member in enumerate(distill.member_configs()):
                self._check_teacher(member, "training.distill." + (f"members[{i - 1}]." if i else ""))
            if distill.members and self.training.max_env_steps > 0:
                raise FieldProblem("training.distill.members", "needs training.max_env_steps: 0 (the ensemble is of "
                                                               "the distilled students; no PPO stage after it)")
        if self.obstacles is not None:
            if self.pose is not None:
                raise ValueError("pose and obstacles cannot be combined (pose suites are obstacle-free)")
            self._check_obstacle_placement()
        return self

    def _check_teacher(self, distill: DistillConfig, prefix: str) -> None:
        try:
            teacher = distill.teacher_gains(self.baselines.avoid)
        except ValidationError:
            field = "teacher_safety_gap" if distill.teacher_safety_gap is not None else "teacher_influence"
            raise FieldProblem(f"{prefix}{field}",
                               "the teacher's ρ (teacher_influence, or baselines.avoid.influence) must exceed its "
                               "safety gap (teacher_safety_gap, or baselines.avoid.safety_gap) with the damper "
                               f"repulsion (got {distill.teacher_influence or self.baselines.avoid.influence:g} and "
                               f"{distill.teacher_safety_gap or self.baselines.avoid.safety_gap:g} m)") from None
        if distill.teacher_safety_gap is not None and teacher.repulsion != "damper":
            raise FieldProblem(f"{prefix}teacher_safety_gap", "is the damper's g_s: it needs "
                               "teacher_repulsion: damper (or baselines.avoid.repulsion: damper)")

    @property
    def has_table2(self) -> bool:
        """Whether a run of this suite fills Table II for its policy (an obstacle suite whose protocol
        has obstacle trials)."""
        return self.obstacles is not None and self.protocol.obstacle_trials > 0

    def member_suites(self) -> tuple[Suite, ...]:
        """One suite per student of ``training.distill.members`` (the first this suite's own
        distillation), each without members: what the ensemble's runs train."""
        training = self.training
        return tuple(self.model_copy(update={"training": training.model_copy(update={"distill": member})})
                     for member in training.distill.member_configs())

    def _check_timing(self) -> None:
        """Rollouts of at least :data:`MIN_ROLLOUT_STEPS` control periods, a protocol time cap of at
        least one period and a settling hold that fits in it."""
        dt = self.env.dt
        for name, seconds in (("env.rollout_s", self.env.rollout_s),
                              ("evaluation.rollout_s", self.evaluation.rollout_s)):
            if round(seconds / dt) < MIN_ROLLOUT_STEPS:
                raise FieldProblem(name, f"must be at least {MIN_ROLLOUT_STEPS} control periods "
                                         f"({MIN_ROLLOUT_STEPS} × env.dt = {MIN_ROLLOUT_STEPS * dt:g} s) "
                                         f"(got {seconds:g})")
        protocol = self.protocol
        if protocol.max_time_s < dt:
            raise FieldProblem("protocol.max_time_s",
                               f"must be at least env.dt = {dt:g} s (got {protocol.max_time_s:g})")
        if protocol.settle_hold_s > protocol.max_time_s:
            raise FieldProblem("protocol.settle_hold_s",
                               f"must not exceed protocol.max_time_s = {protocol.max_time_s:g} s, or "
                               f"no trial could settle (got {protocol.settle_hold_s:g})")

    def _check_obstacle_placement(self) -> None:
        """Place the most obstacles for 256 start/goal pairs of every region once, so a suite whose
        clearances cannot be met fails when it is loaded, not during training."""
        cfg = self.obstacles
        rng = np.random.default_rng(self.seed)
        for region in self.curriculum.regions:
            starts, goals = region.sample(rng, 256), region.sample(rng, 256)
            try:
                place_obstacles(rng, cfg, self.obstacle_region, np.full(256, cfg.count_max), starts, goals)
            except ObstaclePlacementError as exc:
                raise ValueError(f"obstacles: {exc}") from None

    @property
    def obstacle_region(self) -> Region | None:
        """Where obstacle centres are drawn: ``obstacles.placement``, else the workspace (None without
        obstacles)."""
        if self.obstacles is None:
            return None
        return self.obstacles.placement or self.workspace

    @property
    def regions(self) -> tuple[Region, ...]:
        return self.curriculum.regions


def suite_hash(text: str) -> str:
    """Short content hash of a suite's YAML text, for provenance (changes with comments and layout)."""
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def canonical_suite_json(suite: Suite) -> str:
    """The parsed suite as canonical JSON: every field with its value (defaults filled in) but the
    later fields at the values the runs before them had (``later_defaults``), keys sorted, no
    whitespace. Comments, layout, key order and spelled-out defaults do not change it."""
    return json.dumps(suite.model_dump(mode="json", context={HASH_DUMP: True}), sort_keys=True, separators=(",", ":"), allow_nan=False)


def parsed_suite_hash(suite: Suite) -> str:
    """Short hash of :func:`canonical_suite_json`: equal for two suite files exactly when they
    describe the same run, e.g. before and after a comment-only edit (compare this, not
    :func:`suite_hash`, to decide whether a checkpoint may be resumed)."""
    return hashlib.sha256(canonical_suite_json(suite).encode()).hexdigest()[:12]


def _describe(error: dict) -> str:
    parts = [str(p) for p in error["loc"]]
    problem = error.get("ctx", {}).get("error")
    if isinstance(problem, FieldProblem):
        loc = ".".join([*parts, problem.field])
        return f"field '{loc}': {problem.message}"
    loc = ".".join(parts) or "(top level)"
    kind = error["type"]
    if kind == "extra_forbidden":
        return f"field '{loc}': unknown key (check the spelling; unknown keys are not allowed)"
    if kind == "missing":
        return f"field '{loc}': required but missing"
    given = error.get("input")
    shown = "" if isinstance(given, dict) else f" (got {given!r})"
    msg = error["msg"].removeprefix("Value error, ")
    return f"field '{loc}': {msg}{shown}"


def _allowed_keys(model: type[BaseModel]) -> str:
    return ", ".join(model.model_fields)


def parse_suite(text: str, source: str = "<suite>") -> Suite:
    """Validate YAML text as a suite; ``source`` names it in error messages."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise SuiteError(f"{source}: not valid YAML{where}: {problem}") from None
    if not isinstance(data, dict):
        raise SuiteError(f"{source}: a suite must be a mapping of keys ({_allowed_keys(Suite)})")
    try:
        return Suite.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors()
        first = _describe(errors[0])
        more = f" (and {len(errors) - 1} more problem{'s' if len(errors) > 2 else ''})" if len(errors) > 1 else ""
        raise SuiteError(f"{source}: {first}{more}") from None


def load_suite(path: str | Path) -> tuple[Suite, str]:
    """Read and validate a suite file; returns the suite and its exact text."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise SuiteError(f"{path}: cannot read the suite file ({exc.strerror})") from None
    return parse_suite(text, str(path)), text


def check_position_suite(suite: Suite, source: str, what: str) -> None:
    """The Table I protocol (and so ``eval``, ``finetune`` and ``sweep``) scores position goals:
    a pose suite is a one-line :class:`SuiteError`."""
    if suite.pose is not None:
        raise SuiteError(f"{source}: {what} needs a position suite; the Table I protocol does not score orientations, "
                         "so a pose suite's figures are its run's final evaluation (summary.json) or `bench sequential`'s")
