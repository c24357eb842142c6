"""Robots as data: URDF source, controlled joints, limits, home pose, PD gains and link spheres.

A robot is a frozen :class:`Robot`; :func:`get_robot` looks one up by the name a suite uses.
Adding a robot is one module plus one line in :data:`ROBOTS`.
"""

from __future__ import annotations

from collections.abc import Callable

from jailer.robots.base import LinkSphere, Robot, chain_length, package_share_dir
from jailer.robots.baxter import baxter_right_arm
from jailer.robots.gen3 import kinova_gen3
from jailer.robots.jaco import jaco_j2s6s200

ROBOTS: dict[str, Callable[[], Robot]] = {
    "jaco": jaco_j2s6s200,
    "gen3": kinova_gen3,
    "baxter": baxter_right_arm,
}


def get_robot(name: str) -> Robot:
    """Return the registered robot called ``name``."""
    try:
        return ROBOTS[name]()
    except KeyError:
        raise KeyError(f"unknown robot {name!r}; registered: {sorted(ROBOTS)}") from None


__all__ = ["ROBOTS", "LinkSphere", "Robot", "chain_length", "get_robot", "package_share_dir"]
