"""Reaching a position and an orientation (paper, Sec. II-B): the three-point pose distance.

"When the network is trying to reach a specific position and orientation, δx in eq. 2 is the sum of
three Euclidean distances, using three points defined along orthogonal axes from the goal" (after
Molchanov et al. 2019). Our reading, written down because the paper gives no figures:

* The points sit ``point_offset_m`` (L) along the x, y and z axes of a frame: p_k = o + L·R·e_k. For
  the goal frame (o_g, R_g) and the hand frame (o_h, R_h), δp_k = p_k(goal) − p_k(hand), and the
  paper's δx for eq. 2 is ‖δx‖ := Σ_k ‖δp_k‖ (zero only when position and orientation both match).
* The policy sees the hand-origin error o_g − o_h (the position task's δx, so a reaching policy can
  be widened into a pose policy) followed by the nine entries of δp_1, δp_2, δp_3.
* The curriculum and success@1cm use the mean point distance Σ_k ‖δp_k‖ / 3: it equals the position
  error when the orientation matches; a pure turn by θ about one of the frame's axes moves the other
  two points by 2L·sin(θ/2) each, a mean of 0.58 cm for θ = 5° and L = 10 cm.
* Goal orientations: the hand's orientation at home, turned about the base's z axis by the goal's
  azimuth relative to the home hand position (the arm "faces" the goal as it does at home), then
  turned by a random rotation: axis uniform on the sphere, angle uniform in [0, ``max_angle_deg``].

Quaternions are pybullet's (x, y, z, w).
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field


class PoseConfig(BaseModel):
    """The orientation variant's constants (see the module docstring for what each means)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    point_offset_m: float = Field(0.10, gt=0, le=0.5, description="L: the three points' distance from the frame origin")
    max_angle_deg: float = Field(30.0, ge=0, le=180, description="largest random turn of a goal orientation away "
                                                                 "from the azimuth-turned home orientation")


def rotate(quaternions: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """Rotate ``vectors`` (..., 3) by unit quaternions (..., 4)."""
    xyz, w = quaternions[..., :3], quaternions[..., 3:]
    t = 2.0 * _cross(xyz, vectors)
    return vectors + w * t + _cross(xyz, t)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of 3-vectors (..., 3), the same products and differences in the same order (so
    the same bits), without its argument handling, which dominated the simulator's state reads."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def quaternion_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b (rotate by b, then by a)."""
    av, aw = a[..., :3], a[..., 3:]
    bv, bw = b[..., :3], b[..., 3:]
    return np.concatenate([aw * bv + bw * av + np.cross(av, bv), aw * bw - np.sum(av * bv, axis=-1, keepdims=True)],
                          axis=-1)


def quaternion_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw, R = Rz(yaw) Ry(pitch) Rx(roll), as x y z w."""
    qx = np.array([math.sin(roll / 2), 0.0, 0.0, math.cos(roll / 2)])
    qy = np.array([0.0, math.sin(pitch / 2), 0.0, math.cos(pitch / 2)])
    qz = np.array([0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])
    return quaternion_multiply(quaternion_multiply(qz, qy), qx)


def rotation_matrix(quaternion: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) x y z w."""
    x, y, z, w = np.moveaxis(quaternion, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def quaternion_from_rotation_vector(v: np.ndarray) -> np.ndarray:
    """The unit quaternion of a turn by ‖v‖ radians about v/‖v‖."""
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    axis = np.divide(v, angle, out=np.zeros_like(v), where=angle > 0)
    return np.concatenate([axis * np.sin(angle / 2), np.cos(angle / 2)], axis=-1)


def orientation_error_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (degrees) of the rotation taking orientation ``b`` to ``a``: 2·acos|⟨a, b⟩|."""
    dot = np.abs(np.sum(a * b, axis=-1)) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(2.0 * np.arccos(np.clip(dot, 0.0, 1.0)))


def pose_points(position: np.ndarray, orientation: np.ndarray, offset: float) -> np.ndarray:
    """The three points p_k = o + L·R·e_k (N, 3, 3) of frames (N, 3) and (N, 4)."""
    axes = np.broadcast_to(offset * np.eye(3), (*position.shape[:-1], 3, 3))
    return position[..., None, :] + rotate(np.broadcast_to(orientation[..., None, :], axes.shape[:-1] + (4,)), axes)


def three_point_delta(
    goal: np.ndarray, goal_orientation: np.ndarray, hand: np.ndarray, hand_orientation: np.ndarray, offset: float
) -> np.ndarray:
    """δp_k = p_k(goal) − p_k(hand), (N, 3, 3): row k is the point on the frames' k-th axis."""
    return pose_points(goal, goal_orientation, offset) - pose_points(hand, hand_orientation, offset)


def pose_distance(delta: np.ndarray) -> np.ndarray:
    """The paper's pose δx for eq. 2: Σ_k ‖δp_k‖ (N,)."""
    return np.linalg.norm(delta, axis=-1).sum(axis=-1)


def sample_goal_orientations(
    rng: np.random.Generator,
    goals: np.ndarray,
    home_position: np.ndarray,
    home_orientation: np.ndarray,
    max_angle_deg: float,
) -> np.ndarray:
    """Goal orientations (N, 4) for goal positions (N, 3): the home hand orientation turned about z
    by the goal's azimuth relative to ``home_position``, then by a random turn (axis uniform on the
    sphere, angle uniform in [0, max_angle_deg])."""
    n = len(goals)
    azimuth = np.arctan2(goals[:, 1], goals[:, 0]) - np.arctan2(home_position[1], home_position[0])
    facing = quaternion_from_rotation_vector(azimuth[:, None] * np.array([0.0, 0.0, 1.0]))
    nominal = quaternion_multiply(facing, np.broadcast_to(home_orientation, (n, 4)))
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = rng.uniform(0.0, np.radians(max_angle_deg), size=(n, 1))
    return quaternion_multiply(quaternion_from_rotation_vector(axis * angle), nominal)
