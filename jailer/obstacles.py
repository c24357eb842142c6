"""Spherical obstacles (paper, Sec. II-A and III-C): placement, the link-obstacle vectors d_i and
the obstacle penalty ψ_i of eq. 2.

Everything here is a pure function of batched arrays: one row per robot, ``K`` obstacle slots per
robot (``active`` marks the slots in use, so robots of one batch can have 1, 2 or 3 obstacles) and
``L`` link spheres per robot. Coordinates are metres in each robot's base frame.

Closest points of two spheres (link sphere: centre c, radius r_l; obstacle: centre o, radius r_o),
with u = (o − c)/‖o − c‖ and the signed gap g = ‖o − c‖ − r_l − r_o:

    l_i = c + r_l u,   p_i = o − r_o u,   d_i = p_i − l_i = g u.

For g > 0 this is eq. 3 exactly. When the spheres overlap (g < 0), d_i = g u points away from the
obstacle and its length is the penetration depth; the penalty uses the signed gap, so it keeps
growing inside an obstacle instead of falling back to zero (see :func:`obstacle_penalty`). Of a
robot's obstacles, each link sees the one with the smallest gap.

Clamping for the policy input: the network sees d_i with its length clamped to ``observe_clip``
(direction kept), so an obstacle across the workspace does not dominate the input; a robot with no
active obstacle at all sees every d_i as (0, 0, ``observe_clip``), the same as "far above".

Options beyond the paper (issue 14; every default leaves the paper's setting as it was):

* ``blocking_share``: that share of the obstacles is placed across the straight start–goal
  segment (:func:`blocking_candidates`) instead of uniformly, still under the clearance rule; most
  uniform obstacles never block the path from start to goal.
* ``penetration_penalty`` and ``end_rollout_on_penetration``: what happens in training when a link
  sphere enters an obstacle (see :class:`jailer.env.ReachingEnv`).
* ``observe_centers``: each link also sees its nearest obstacle's centre relative to the link
  sphere's centre and its radius (:func:`observed_centers`), as the RMP2 peer's policy does.
* ``observe_spheres``: every link sphere, not only each link's nearest to an obstacle, sees its
  nearest obstacle (d, and the centre and radius with ``observe_centers``): 15 instead of 6 for the
  Jaco, the quantities from which the avoidance controller (the distillation's teacher) computes
  its repulsion, so the student is not asked to fit labels that depend on what it cannot see.
* ``observation: proximity``: instead of the clipped d_i each link sees the proximity vector
  (:func:`proximity_vectors`), ψ-shaped like the penalty and exactly zero when no obstacle is within
  ``proximity_range``: weights on it change nothing where no obstacle is near, so a transferred
  reaching policy can learn them without moving what it does elsewhere.
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from jailer.workspaces import Region

FAR_DIRECTION = np.array([0.0, 0.0, 1.0])
PROXIMITY_CAP = 2.0
"""Largest length of a proximity vector (:func:`proximity_vectors`), reached 1·ρ inside an obstacle."""


class ObstaclePlacementError(RuntimeError):
    """The clearance constraints could not be met within the allowed attempts."""


class ObstacleConfig(BaseModel):
    """Obstacle settings of a suite (paper, Sec. III-C: 1–3 spheres of 8 cm, ≥ 5 cm from start and
    goal; eq. 2: λ_obs = 0.1, d_max = 5 cm)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    count_min: int = Field(1, ge=0)
    count_max: int = Field(3, ge=1, le=64, description="obstacle slots per robot")
    radius: float = Field(0.08, gt=0, le=2, description="m")
    clearance: float = Field(0.05, ge=0, description="m, from the obstacle surface to the start and goal points "
                                                     "and to every link sphere of the start configuration")
    lambda_obs: float = Field(0.1, ge=0)
    d_max: float = Field(0.05, gt=0, description="m, the distance below which the penalty ψ_i starts")
    observe_clip: float = Field(0.3, gt=0, description="m, longest d_i the policy sees")
    friction: float = Field(1.0, ge=0, description="lateral friction of the obstacle bodies in evaluation")
    max_attempts: int = Field(200, ge=1, le=100_000, description="placement rounds before giving up")
    placement: Region | None = Field(None, description="where obstacle centres are drawn; default: the workspace")
    blocking_share: float = Field(0.0, ge=0, le=1, description="share of the obstacles placed across the "
                                  "straight start-goal segment (0: the paper's uniform placement)")
    blocking_t: tuple[float, float] = Field((0.25, 0.75), description="range of the fraction t of the "
                                            "segment at which a blocking centre is drawn")
    blocking_offset: float = Field(0.04, ge=0, description="m, largest distance of a blocking centre from "
                                   "the segment; below radius, so the sphere crosses it")
    blocking_tries: int = Field(8, ge=1, le=1000, description="blocking candidates per obstacle before it "
                                "falls back to uniform placement")
    penetration_penalty: float = Field(0.0, ge=0, description="one-off penalty on the step a link sphere "
                                       "enters an obstacle (training)")
    end_rollout_on_penetration: bool = Field(False, description="a link sphere entering an obstacle ends "
                                             "the training rollout (a termination)")
    observe_centers: bool = Field(False, description="the policy also sees, per link sphere, the nearest "
                                  "obstacle's centre relative to it and its radius")
    observe_spheres: bool = Field(False, description="every link sphere, not only each link's nearest to an "
                                  "obstacle, sees its nearest obstacle (d, and with observe_centers the centre "
                                  "and radius): the inputs of the avoidance controller's repulsion")
    observation: Literal["vectors", "proximity"] = Field(
        "vectors", description="what each link sees of its nearest obstacle: the paper's clipped d_i "
        "('vectors'), or the proximity vector min(2, max(0, 1 - g / proximity_range)) u, zero when nothing "
        "is near")
    proximity_range: float = Field(0.15, gt=0, le=2, description="m, gap at which the proximity vector "
                                   "starts (observation: proximity)")

    @model_validator(mode="after")
    def _counts(self) -> ObstacleConfig:
        if self.count_min > self.count_max:
            raise ValueError(f"count_min ({self.count_min}) must not exceed count_max ({self.count_max})")
        low, high = self.blocking_t
        if not 0.0 <= low <= high <= 1.0:
            raise ValueError(f"blocking_t must be a range within [0, 1] (got {list(self.blocking_t)})")
        if self.blocking_offset >= self.radius:
            raise ValueError(f"blocking_offset ({self.blocking_offset:g} m) must be below radius "
                             f"({self.radius:g} m), or a blocking sphere could miss the segment")
        return self


def sample_counts(rng: np.random.Generator, cfg: ObstacleConfig, n: int) -> np.ndarray:
    """Obstacles per robot, uniform in [count_min, count_max]."""
    return rng.integers(cfg.count_min, cfg.count_max + 1, size=n)


def clearance_ok(
    centers: np.ndarray,
    radius: float,
    clearance: float,
    start_points: np.ndarray,
    goals: np.ndarray,
    start_spheres: np.ndarray | None = None,
    sphere_radii: np.ndarray | None = None,
) -> np.ndarray:
    """Whether each candidate centre (N, K, 3) keeps ``clearance`` from its robot's start point and
    goal (N, 3) and from the link spheres of its start configuration (N, L, 3); (N, K) bool."""
    reach = radius + clearance
    ok = np.linalg.norm(centers - start_points[:, None], axis=-1) >= reach
    ok &= np.linalg.norm(centers - goals[:, None], axis=-1) >= reach
    if start_spheres is not None and start_spheres.shape[1]:
        gap = np.linalg.norm(centers[:, :, None] - start_spheres[:, None], axis=-1) - np.asarray(sphere_radii)
        ok &= np.all(gap >= reach, axis=-1)
    return ok


def segment_distance(points: np.ndarray, starts: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """Distance of points (N, K, 3) from their robot's straight start–goal segment (N, 3); (N, K)."""
    a, b = starts[:, None], goals[:, None]
    ab = b - a
    length2 = np.sum(ab * ab, axis=-1)
    t = np.clip(np.sum((points - a) * ab, axis=-1) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[..., None] * ab), axis=-1)


def crosses_segment(centers: np.ndarray, radius: float, starts: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """Whether each sphere (N, K, 3) of ``radius`` meets its robot's start–goal segment; (N, K)."""
    return segment_distance(centers, starts, goals) < radius


def blocking_candidates(
    rng: np.random.Generator, cfg: ObstacleConfig, starts: np.ndarray, goals: np.ndarray, slots: int
) -> np.ndarray:
    """``cfg.blocking_tries`` candidate centres (N, slots, tries, 3) across each start–goal segment:
    the point at a fraction t of the segment, t uniform in ``cfg.blocking_t``, moved perpendicular to
    the segment by a distance uniform over the disc of radius ``cfg.blocking_offset`` (< the obstacle
    radius, so every candidate sphere crosses the segment). The draws do not depend on the geometry."""
    n, tries = len(goals), cfg.blocking_tries
    low, high = cfg.blocking_t
    t = rng.uniform(low, high, size=(n, slots, tries))
    direction = rng.normal(size=(n, slots, tries, 3))
    distance = cfg.blocking_offset * np.sqrt(rng.random((n, slots, tries)))
    axis = goals - starts
    length = np.linalg.norm(axis, axis=-1, keepdims=True)
    unit = (axis / np.where(length > 1e-12, length, 1.0))[:, None, None]
    across = direction - np.sum(direction * unit, axis=-1, keepdims=True) * unit
    norm = np.linalg.norm(across, axis=-1, keepdims=True)
    across = np.where(norm > 1e-12, across / np.where(norm > 1e-12, norm, 1.0), 0.0)
    return starts[:, None, None] + t[..., None] * axis[:, None, None] + distance[..., None] * across


def place_obstacles(
    rng: np.random.Generator,
    cfg: ObstacleConfig,
    region: Region,
    counts: np.ndarray,
    start_points: np.ndarray,
    goals: np.ndarray,
    start_spheres: np.ndarray | None = None,
    sphere_radii: np.ndarray | None = None,
    blocking: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Obstacle centres (N, count_max, 3) uniform in ``region``, each slot resampled until it keeps
    the clearance (see :func:`clearance_ok`); returns the centres and the active mask (N, count_max).

    Blocking slots (``blocking``, (N, count_max) bool; by default each active slot with probability
    ``cfg.blocking_share``) take the first of their :func:`blocking_candidates` that keeps the
    clearance, so they cross the straight start–goal segment; a slot none of whose candidates does
    (a short segment, an arm lying along it) falls back to the uniform draw. The uniform draws come
    first, so with no blocking slot the generator is used exactly as by the paper's placement.

    Inactive slots hold the centre of the region's first sample (they are never used). Raises
    :class:`ObstaclePlacementError` when some slot still fails after ``cfg.max_attempts`` rounds.
    """
    n, k = len(goals), cfg.count_max
    active = np.arange(k)[None, :] < np.asarray(counts)[:, None]
    centers = region.sample(rng, n * k).reshape(n, k, 3)
    if blocking is None and cfg.blocking_share > 0:
        blocking = rng.random((n, k)) < cfg.blocking_share
    if blocking is not None and (blocking & active).any():
        candidates = blocking_candidates(rng, cfg, start_points, goals, k)
        tries = cfg.blocking_tries
        flat = candidates.reshape(n, k * tries, 3)
        ok = clearance_ok(flat, cfg.radius, cfg.clearance, start_points, goals, start_spheres,
                          sphere_radii).reshape(n, k, tries)
        placed = blocking & active & ok.any(axis=-1)
        first = np.argmax(ok, axis=-1)
        centers[placed] = np.take_along_axis(candidates, first[..., None, None], axis=2)[:, :, 0][placed]
    for _ in range(cfg.max_attempts):
        bad = active & ~clearance_ok(centers, cfg.radius, cfg.clearance, start_points, goals, start_spheres,
                                     sphere_radii)
        if not bad.any():
            return centers, active
        centers[bad] = region.sample(rng, int(bad.sum()))
    raise ObstaclePlacementError(
        f"could not place {int(bad.sum())} obstacle(s) of radius {cfg.radius} m with clearance {cfg.clearance} m "
        f"from start, goal and arm in {cfg.max_attempts} rounds; lower obstacles.radius or obstacles.clearance, "
        f"or enlarge obstacles.placement"
    )


def link_obstacle_vectors(
    sphere_centers: np.ndarray,
    sphere_radii: np.ndarray,
    obstacle_centers: np.ndarray,
    obstacle_radius: float,
    active: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """d_i = p_i − l_i (eq. 3, sphere form) from each link sphere (N, L, 3) to the nearest active
    obstacle (N, K, 3); returns d (N, L, 3) and the signed gap (N, L), +inf without obstacles."""
    d, gap, _ = nearest_obstacles(sphere_centers, sphere_radii, obstacle_centers, obstacle_radius, active)
    return d, gap


class NearestObstacles(NamedTuple):
    """What each link sphere sees of its nearest obstacle: d_i (N, L, 3), the signed gap (N, L) and
    the offset o − c (N, L, 3) from the link sphere's centre to that obstacle's."""

    d: np.ndarray
    gap: np.ndarray
    offset: np.ndarray

    def rows(self, index: np.ndarray) -> NearestObstacles:
        """What the link spheres of robots ``index`` only see."""
        return NearestObstacles(self.d[index], self.gap[index], self.offset[index])


def nearest_obstacles(
    sphere_centers: np.ndarray,
    sphere_radii: np.ndarray,
    obstacle_centers: np.ndarray,
    obstacle_radius: float | np.ndarray,
    active: np.ndarray,
) -> NearestObstacles:
    """:func:`link_obstacle_vectors` and, per link sphere, the offset o − c (N, L, 3) from its
    centre to the centre of the obstacle it sees (zero without obstacles). ``obstacle_radius`` is
    one radius or one per obstacle, (N, 1, K)."""
    n, links = sphere_centers.shape[:2]
    if obstacle_centers.shape[1] == 0:
        return NearestObstacles(np.zeros((n, links, 3)), np.full((n, links), np.inf), np.zeros((n, links, 3)))
    offset = obstacle_centers[:, None, :, :] - sphere_centers[:, :, None, :]
    distance = np.linalg.norm(offset, axis=-1)
    gap = distance - np.asarray(sphere_radii)[None, :, None] - obstacle_radius
    gap = np.where(active[:, None, :], gap, np.inf)
    nearest = np.argmin(gap, axis=-1)
    pick = np.take_along_axis
    gap_min = pick(gap, nearest[..., None], axis=-1)[..., 0]
    offset_min = pick(offset, nearest[..., None, None], axis=2)[:, :, 0]
    distance_min = pick(distance, nearest[..., None], axis=-1)[..., 0]
    safe = np.where(distance_min > 1e-9, distance_min, 1.0)
    direction = np.where((distance_min > 1e-9)[..., None], offset_min / safe[..., None], FAR_DIRECTION)
    d = np.where(np.isfinite(gap_min), gap_min, 0.0)[..., None] * direction
    return NearestObstacles(d, gap_min, np.where(np.isfinite(gap_min)[..., None], offset_min, 0.0))


def per_link(nearest: NearestObstacles, link_index: np.ndarray, links: int) -> tuple[NearestObstacles, np.ndarray]:
    """What each link sees, the paper's d_i from its point set L_i (Sec. II-A): of the link's spheres
    (``link_index``, per sphere, into ``links`` links; :attr:`jailer.robots.Robot.sphere_link_index`)
    the one nearest to an obstacle. Returns the per-link (N, links, ·) view of ``nearest`` and the
    index (N, links) of the sphere chosen; without obstacles a link's first sphere."""
    if len(link_index) == links:
        return nearest, np.broadcast_to(np.arange(links), nearest.gap.shape)
    member = _members(link_index, links)
    finite_gap = np.where(np.isfinite(nearest.gap), nearest.gap, np.finfo(float).max)
    choice = np.argmin(np.where(member[None], finite_gap[:, None, :], np.inf), axis=-1)     # (N, links)
    pick = np.take_along_axis
    return NearestObstacles(pick(nearest.d, choice[..., None], axis=1), pick(nearest.gap, choice, axis=1),
                            pick(nearest.offset, choice[..., None], axis=1)), choice


def per_link_gap(gap: np.ndarray, link_index: np.ndarray, links: int) -> np.ndarray:
    """The signed gap (N, links) of each link's point set: the smallest of its spheres' gaps (N, S)."""
    if len(link_index) == links:
        return gap
    return np.where(_members(link_index, links)[None], gap[:, None, :], np.inf).min(axis=-1)


def _members(link_index: np.ndarray, links: int) -> np.ndarray:
    """(links, S): whether sphere s belongs to link l."""
    return np.asarray(link_index)[None, :] == np.arange(links)[:, None]


def observed_vectors(d: np.ndarray, gap: np.ndarray, clip: float) -> np.ndarray:
    """The policy's view of d_i (N, L, 3): length clamped to ``clip`` with its direction kept, and
    (0, 0, clip) where a robot has no obstacle (see the module docstring)."""
    length = np.linalg.norm(d, axis=-1, keepdims=True)
    scale = np.where(length > clip, clip / np.maximum(length, 1e-12), 1.0)
    clamped = d * scale
    return np.where(np.isfinite(gap)[..., None], clamped, clip * FAR_DIRECTION)


def proximity_vectors(offset: np.ndarray, gap: np.ndarray, proximity_range: float) -> np.ndarray:
    """Per link sphere (N, L, 3) the proximity vector min(2, max(0, 1 − g/ρ)) u, with u the unit
    vector from the link sphere's centre towards its nearest obstacle's and ρ = ``proximity_range``:
    zero beyond ρ and without obstacles, 1 at contact, up to 2 inside an obstacle (the shape of the
    penalty ψ_i of eq. 2 with d_max = ρ)."""
    distance = np.linalg.norm(offset, axis=-1, keepdims=True)
    direction = np.where(distance > 1e-9, offset / np.maximum(distance, 1e-12), FAR_DIRECTION)
    size = np.clip(1.0 - gap / proximity_range, 0.0, PROXIMITY_CAP)         # a robot without obstacles: g = inf, 0
    return size[..., None] * direction


def observed_centers(
    offset: np.ndarray, gap: np.ndarray, sphere_radii: np.ndarray, obstacle_radius: float, clip: float
) -> np.ndarray:
    """The policy's view of the nearest obstacle per link sphere (N, L, 4): the offset o − c from
    the link sphere's centre to the obstacle's centre and the obstacle's radius (``sphere_radii``:
    (L,) or per arm (N, L)). The offset is
    clamped like d_i: to the length r_l + r_o + ``clip`` (direction kept), the distance at which d_i
    reaches its own clamp; without an obstacle it is (0, 0, r_l + r_o + clip), "far above"."""
    reach = np.broadcast_to(np.asarray(sphere_radii, dtype=float), gap.shape)[..., None] + obstacle_radius + clip
    length = np.linalg.norm(offset, axis=-1, keepdims=True)
    clamped = offset * np.where(length > reach, reach / np.maximum(length, 1e-12), 1.0)
    seen = np.where(np.isfinite(gap)[..., None], clamped, reach * FAR_DIRECTION)
    return np.concatenate([seen, np.full(gap.shape + (1,), float(obstacle_radius))], axis=-1)


def with_radii(centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Spheres as (N, K, 4): centre xyz and radius, from centres (N, K, 3) and radii (K,) or (N, K)."""
    radii = np.broadcast_to(np.asarray(radii, dtype=float), centers.shape[:2])
    return np.concatenate([centers, radii[..., None]], axis=-1)


def obstacle_penalty(gap: np.ndarray, d_max: float) -> np.ndarray:
    """ψ_i = max(0, 1 − g_i / d_max) per link (eq. 2); with the signed gap g_i it equals the paper's
    max(0, 1 − ‖d_i‖/d_max) outside the obstacle and exceeds 1 inside it."""
    return np.maximum(0.0, 1.0 - gap / d_max)
