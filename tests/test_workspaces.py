"""Containment, uniform-in-volume sampling and nesting of every workspace shape."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from jailer.workspaces import AnnularCylinder, Box, PartialTorus, check_nested

N = 200_000
TORUS = PartialTorus(major_radius=0.45, minor_radius=0.30, angle_deg=180, center=(0, 0, 0.2755))
ANNULUS = AnnularCylinder(inner_radius=0.45, outer_radius=0.85, height=0.5, angle_deg=120, center=(0, 0, 0.3))
BOX = Box(center=(0.6, 0.0, 0.2), size=(0.3, 0.4, 0.3))


def _tolerance(p: float) -> float:
    return 5 * math.sqrt(max(p * (1 - p), 1e-4) / N)


@pytest.mark.parametrize("shape", [TORUS, ANNULUS, BOX], ids=["torus", "annulus", "box"])
def test_samples_lie_inside(shape):
    points = shape.sample(np.random.default_rng(0), N)
    assert points.shape == (N, 3)
    assert shape.contains(points).all()


@pytest.mark.parametrize("shape", [TORUS, ANNULUS, BOX], ids=["torus", "annulus", "box"])
def test_points_outside_are_rejected(shape):
    points = shape.sample(np.random.default_rng(1), 1000)
    far = points + np.array([5.0, 0.0, 0.0])
    assert not shape.contains(far).any()


@pytest.mark.parametrize("shape", [TORUS, ANNULUS, BOX], ids=["torus", "annulus", "box"])
def test_sampling_is_uniform_in_volume(shape):
    """Monte-Carlo volume from the bounding box agrees with the analytic volume: with the samples
    inside, the fraction of a uniform box cloud that `contains` accepts is volume / box volume."""
    points = shape.sample(np.random.default_rng(2), N)
    lo, hi = points.min(axis=0), points.max(axis=0)
    cloud = np.random.default_rng(3).uniform(lo, hi, size=(N, 3))
    fraction = shape.contains(cloud).mean()
    expected = shape.volume() / np.prod(hi - lo)
    assert fraction == pytest.approx(expected, abs=_tolerance(expected))
    # Uniform in volume: the samples in any sub-box are in proportion to the volume that sub-box
    # shares with the shape, which the same box cloud measures.
    mid = (lo + hi) / 2
    sub_box = lambda p: np.all(p > mid - (hi - lo) * np.array([0.3, 0.2, 0.1]), axis=-1) & (p[:, 0] > mid[0])
    share_of_volume = (shape.contains(cloud) & sub_box(cloud)).sum() / shape.contains(cloud).sum()
    assert sub_box(points).mean() == pytest.approx(share_of_volume, abs=2 * _tolerance(share_of_volume))


def test_torus_outer_half_holds_more_volume():
    """Pappus: the outer half of the tube (ρ > R) holds (R + 4a/3π) / 2R of the volume; sampling the
    disc uniformly (ignoring the ρ weighting) would give 1/2."""
    points = TORUS.sample(np.random.default_rng(4), N)
    rho = np.hypot(points[:, 0], points[:, 1])
    r, a = TORUS.major_radius, TORUS.minor_radius
    expected = (r + 4 * a / (3 * math.pi)) / (2 * r)
    assert (rho > r).mean() == pytest.approx(expected, abs=_tolerance(expected))


def test_annulus_radial_distribution():
    points = ANNULUS.sample(np.random.default_rng(5), N)
    rho = np.hypot(points[:, 0], points[:, 1])
    mid = 0.65
    expected = (mid**2 - 0.45**2) / (0.85**2 - 0.45**2)
    assert (rho < mid).mean() == pytest.approx(expected, abs=_tolerance(expected))


def test_same_seed_same_goals():
    a = TORUS.sample(np.random.default_rng(9), 100)
    b = TORUS.sample(np.random.default_rng(9), 100)
    np.testing.assert_array_equal(a, b)


PAPER_REGIONS = [
    PartialTorus(major_radius=0.45, minor_radius=m, angle_deg=d, center=(0, 0, 0.2755))
    for m, d in [(0.15, 90), (0.20, 120), (0.30, 120), (0.30, 180)]
]


def test_paper_curriculum_is_nested_and_goals_inside_a_region_are_inside_its_superset():
    check_nested(PAPER_REGIONS)
    rng = np.random.default_rng(6)
    for small, big in itertools.pairwise(PAPER_REGIONS):
        assert big.contains(small.sample(rng, 20_000)).all()
        assert not small.contains(big.sample(rng, 20_000)).all()


@pytest.mark.parametrize(
    "regions",
    [
        PAPER_REGIONS[::-1],
        [PAPER_REGIONS[0], PAPER_REGIONS[0].model_copy(update={"heading_deg": 60})],
        [PAPER_REGIONS[0], BOX],
        [Box(center=(0, 0, 0), size=(1, 1, 1)), Box(center=(0.2, 0, 0), size=(1, 1, 1))],
        [ANNULUS, ANNULUS.model_copy(update={"height": 0.4})],
    ],
    ids=["reversed", "rotated", "mixed", "shifted-box", "shorter-annulus"],
)
def test_non_nested_curricula_are_refused(regions):
    with pytest.raises(ValueError, match="does not contain"):
        check_nested(regions)


def test_box_and_annulus_nesting_accepted():
    check_nested([Box(center=(0.6, 0, 0.2), size=(0.1, 0.2, 0.1)), BOX])
    check_nested([ANNULUS.model_copy(update={"angle_deg": 60, "outer_radius": 0.7}), ANNULUS])
