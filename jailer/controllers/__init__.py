"""Controllers behind one interface, by name: the learned policy and the paper's OSC baselines.

A controller has a ``control_mode`` ("velocity": it returns q̇_d for the joint PD loop of eq. 1;
"torque": it returns joint torques) and two calls, ``reset(state, goal)`` at the start of a trial
and ``command(state, goal, world)`` once per control period. Adding one is a class plus a line in
:data:`CONTROLLERS`.
"""

from __future__ import annotations

from jailer.controllers.base import Controller
from jailer.controllers.osc import OSCA, OSCV, OSCGains
from jailer.controllers.policy import PolicyController

CONTROLLERS: dict[str, type] = {
    "policy": PolicyController,
    "osc_v": OSCV,
    "osc_a": OSCA,
}


def make_controller(kind: str, **params) -> Controller:
    """Build a registered controller from its keyword parameters."""
    try:
        cls = CONTROLLERS[kind]
    except KeyError:
        raise KeyError(f"unknown controller {kind!r}; registered: {sorted(CONTROLLERS)}") from None
    return cls(**params)


__all__ = ["CONTROLLERS", "OSCA", "OSCV", "Controller", "OSCGains", "PolicyController", "make_controller"]
