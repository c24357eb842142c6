"""Workspaces and curriculum regions: partial torus, box and annular cylinder.

Each shape is a frozen pydantic model (so a suite file can name it) with two pure functions:
``contains(points)`` and ``sample(rng, n)``, the latter uniform in volume. Coordinates are metres
in the robot's base frame; azimuth angles are measured about +z from the shape's ``heading``.
A curriculum is a list of regions R_1 ⊂ R_2 ⊂ … ⊂ R_k (the paper, Sec. II-C);
:func:`check_nested` enforces the inclusion when a suite is loaded.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

MAX_EXTENT_M = 10.0
"""Largest coordinate, radius or edge a region may have (m): far beyond any arm's reach."""
Coordinate = Annotated[float, Field(ge=-MAX_EXTENT_M, le=MAX_EXTENT_M)]
Length = Annotated[float, Field(gt=0, le=MAX_EXTENT_M)]
Vec3 = tuple[Coordinate, Coordinate, Coordinate]


class _Shape(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    def contains(self, points: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def volume(self) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    def within(self, other: Region) -> bool:  # pragma: no cover - abstract
        raise NotImplementedError


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def _azimuth(rel: np.ndarray, heading_deg: float) -> np.ndarray:
    """Azimuth of points (relative to the shape's centre) measured from the shape's heading."""
    return _wrap(np.arctan2(rel[..., 1], rel[..., 0]) - math.radians(heading_deg))


def _sector_within(angle_deg: float, heading_deg: float, other_angle_deg: float, other_heading_deg: float) -> bool:
    """Whether an azimuth sector lies inside another (both centred on their headings)."""
    gap = math.degrees(abs(float(_wrap(np.radians(heading_deg - other_heading_deg)))))
    return other_angle_deg >= 360 or gap <= (other_angle_deg - angle_deg) / 2 + 1e-9


class PartialTorus(_Shape):
    """Solid of revolution of a disc of radius ``minor_radius`` whose centre is ``major_radius``
    from the z axis through ``center``, swept over ``angle_deg`` of azimuth centred on ``heading_deg``.
    """

    shape: Literal["partial_torus"] = "partial_torus"
    major_radius: Length
    minor_radius: Length
    angle_deg: float = Field(gt=0, le=360)
    center: Vec3 = (0.0, 0.0, 0.0)
    heading_deg: float = 0.0

    @model_validator(mode="after")
    def _ring(self) -> PartialTorus:
        if self.minor_radius > self.major_radius:
            raise ValueError("minor_radius must not exceed major_radius (the tube would cross the axis)")
        return self

    def _cylindrical(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rel = np.asarray(points, dtype=float) - np.asarray(self.center)
        return np.hypot(rel[..., 0], rel[..., 1]), _azimuth(rel, self.heading_deg), rel[..., 2]

    def contains(self, points: np.ndarray) -> np.ndarray:
        rho, phi, z = self._cylindrical(points)
        in_tube = (rho - self.major_radius) ** 2 + z**2 <= self.minor_radius**2 + 1e-12
        return in_tube & (np.abs(phi) <= math.radians(self.angle_deg) / 2 + 1e-12)

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Uniform in volume: a uniform point of the disc is kept with probability ρ/(R+a)
        (Pappus: the volume element is ρ dρ dz dφ), the azimuth is uniform."""
        big_r, a = self.major_radius, self.minor_radius
        out = np.empty((0, 3))
        while len(out) < n:
            m = 2 * (n - len(out)) + 16
            s = a * np.sqrt(rng.random(m))
            theta = rng.uniform(-np.pi, np.pi, m)
            rho = big_r + s * np.cos(theta)
            keep = rng.random(m) * (big_r + a) <= rho
            rho, z = rho[keep], (s * np.sin(theta))[keep]
            phi = rng.uniform(-0.5, 0.5, len(rho)) * math.radians(self.angle_deg) + math.radians(self.heading_deg)
            pts = np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=-1) + np.asarray(self.center)
            out = np.concatenate([out, pts])
        return out[:n]

    def volume(self) -> float:
        return math.pi * self.minor_radius**2 * self.major_radius * math.radians(self.angle_deg)

    def within(self, other: Region) -> bool:
        if not isinstance(other, PartialTorus):
            return False
        same_axis = np.allclose(self.center, other.center) and math.isclose(self.major_radius, other.major_radius)
        return (
            same_axis
            and self.minor_radius <= other.minor_radius + 1e-12
            and _sector_within(self.angle_deg, self.heading_deg, other.angle_deg, other.heading_deg)
        )


class Box(_Shape):
    """Axis-aligned box given by its centre and edge lengths."""

    shape: Literal["box"] = "box"
    center: Vec3
    size: tuple[Length, Length, Length]

    @model_validator(mode="after")
    def _positive(self) -> Box:
        if min(self.size) <= 0:
            raise ValueError("every edge of size must be positive")
        return self

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        c, h = np.asarray(self.center), np.asarray(self.size) / 2
        return c - h, c + h

    def contains(self, points: np.ndarray) -> np.ndarray:
        lo, hi = self._bounds()
        p = np.asarray(points, dtype=float)
        return np.all((p >= lo - 1e-12) & (p <= hi + 1e-12), axis=-1)

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        lo, hi = self._bounds()
        return rng.uniform(lo, hi, size=(n, 3))

    def volume(self) -> float:
        return float(np.prod(self.size))

    def within(self, other: Region) -> bool:
        if not isinstance(other, Box):
            return False
        lo, hi = self._bounds()
        olo, ohi = other._bounds()
        return bool(np.all(lo >= olo - 1e-12) and np.all(hi <= ohi + 1e-12))


class AnnularCylinder(_Shape):
    """Sector of a thick-walled cylinder: radii in [inner, outer], ``height`` centred on
    ``center``'s z, ``angle_deg`` of azimuth centred on ``heading_deg``."""

    shape: Literal["annular_cylinder"] = "annular_cylinder"
    inner_radius: float = Field(ge=0, le=MAX_EXTENT_M)
    outer_radius: Length
    height: Length
    angle_deg: float = Field(gt=0, le=360)
    center: Vec3 = (0.0, 0.0, 0.0)
    heading_deg: float = 0.0

    @model_validator(mode="after")
    def _radii(self) -> AnnularCylinder:
        if self.inner_radius >= self.outer_radius:
            raise ValueError("inner_radius must be smaller than outer_radius")
        return self

    def contains(self, points: np.ndarray) -> np.ndarray:
        rel = np.asarray(points, dtype=float) - np.asarray(self.center)
        rho = np.hypot(rel[..., 0], rel[..., 1])
        phi = _azimuth(rel, self.heading_deg)
        return (
            (rho >= self.inner_radius - 1e-12)
            & (rho <= self.outer_radius + 1e-12)
            & (np.abs(rel[..., 2]) <= self.height / 2 + 1e-12)
            & (np.abs(phi) <= math.radians(self.angle_deg) / 2 + 1e-12)
        )

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Uniform in volume: ρ² is uniform between the squared radii."""
        ri2, ro2 = self.inner_radius**2, self.outer_radius**2
        rho = np.sqrt(rng.uniform(ri2, ro2, n))
        phi = rng.uniform(-0.5, 0.5, n) * math.radians(self.angle_deg) + math.radians(self.heading_deg)
        z = rng.uniform(-0.5, 0.5, n) * self.height
        return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=-1) + np.asarray(self.center)

    def volume(self) -> float:
        return 0.5 * (self.outer_radius**2 - self.inner_radius**2) * math.radians(self.angle_deg) * self.height

    def within(self, other: Region) -> bool:
        if not isinstance(other, AnnularCylinder):
            return False
        return (
            np.allclose(self.center[:2], other.center[:2])
            and self.inner_radius >= other.inner_radius - 1e-12
            and self.outer_radius <= other.outer_radius + 1e-12
            and self.center[2] - self.height / 2 >= other.center[2] - other.height / 2 - 1e-12
            and self.center[2] + self.height / 2 <= other.center[2] + other.height / 2 + 1e-12
            and _sector_within(self.angle_deg, self.heading_deg, other.angle_deg, other.heading_deg)
        )


Region = Annotated[PartialTorus | Box | AnnularCylinder, Field(discriminator="shape")]


def check_nested(regions: list[Region] | tuple[Region, ...]) -> None:
    """Raise ``ValueError`` naming the first region that does not contain its predecessor."""
    for i in range(1, len(regions)):
        if not regions[i - 1].within(regions[i]):
            raise ValueError(
                f"curriculum region {i + 1} does not contain region {i}: each region must be a superset of the one "
                "before (same shape and axis, no smaller radius, size or angle)"
            )


__all__ = ["AnnularCylinder", "Box", "PartialTorus", "Region", "check_nested"]
