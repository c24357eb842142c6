"""Controllers behind one interface (:class:`Controller`): the learned policy, the paper's OSC
baselines and plug-ins from outside the package.

A controller is named by a spec: a registered name (:data:`CONTROLLERS`), the name of an entry point
of the group :data:`ENTRY_POINT_GROUP` (a distribution declares
``[project.entry-points."jailer_bench.controllers"] my_ctrl = "my_pkg.module:MyController"``), or
``package.module:Class`` directly. Adding one to this package is a class plus a line in
:data:`CONTROLLERS`.
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points

from jailer.controllers.avoid import AvoidanceGains, FilteredPolicy, RepulsiveRateControl
from jailer.controllers.base import Controller
from jailer.controllers.osc import OSCA, OSCV, OSCGains
from jailer.controllers.policy import PolicyController

CONTROLLERS: dict[str, type] = {
    "policy": PolicyController,
    "osc_v": OSCV,
    "osc_a": OSCA,
    "avoid": RepulsiveRateControl,
    "policy_filtered": FilteredPolicy,
}
ENTRY_POINT_GROUP = "jailer_bench.controllers"
CONTROL_MODES = ("velocity", "torque")


class ControllerSpecError(ValueError):
    """A controller spec that names no usable controller; the message is one line."""


def _load(spec: str) -> object:
    if spec in CONTROLLERS:
        return CONTROLLERS[spec]
    if ":" in spec:
        module_name, _, attribute = spec.partition(":")
        try:
            obj = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            raise ControllerSpecError(f"{spec!r}: no module named {exc.name!r} (is it installed, or on the "
                                      "Python path of the folder you run in?)") from None
        except Exception as exc:  # noqa: BLE001 - any error raised while importing the user's module
            raise ControllerSpecError(f"{spec!r}: importing {module_name} raised {type(exc).__name__}: "
                                      f"{str(exc).splitlines()[0] if str(exc) else ''}") from None
        for part in attribute.split("."):
            if not hasattr(obj, part):
                raise ControllerSpecError(f"{spec!r}: module {module_name} has no attribute {attribute!r}")
            obj = getattr(obj, part)
        return obj
    found = entry_points(group=ENTRY_POINT_GROUP, name=spec)
    if not found:
        plugins = sorted(ep.name for ep in entry_points(group=ENTRY_POINT_GROUP))
        raise ControllerSpecError(
            f"{spec!r}: not a registered controller ({', '.join(sorted(CONTROLLERS))}), nor an entry point of "
            f"{ENTRY_POINT_GROUP} ({', '.join(plugins) or 'none installed'}); a plug-in is package.module:Class")
    entry = next(iter(found))
    try:
        return entry.load()
    except Exception as exc:  # noqa: BLE001 - the entry point's module or attribute is missing or broken
        raise ControllerSpecError(f"{spec!r}: entry point {entry.value} of {ENTRY_POINT_GROUP} cannot be loaded "
                                  f"({type(exc).__name__}: {exc})") from None


def resolve_controller(spec: str) -> type:
    """The controller class a spec names, checked against :class:`Controller`: a class with a
    ``control_mode`` of :data:`CONTROL_MODES` and callable ``reset`` and ``command``."""
    obj = _load(spec)
    if not isinstance(obj, type):
        raise ControllerSpecError(f"{spec!r}: is a {type(obj).__name__}, not a controller class")
    mode = getattr(obj, "control_mode", None)
    if mode not in CONTROL_MODES:
        raise ControllerSpecError(f"{spec!r}: {obj.__name__} is not a controller: its control_mode must be "
                                  f"'velocity' or 'torque' (got {mode!r})")
    missing = [name for name in ("reset", "command") if not callable(getattr(obj, name, None))]
    if missing:
        raise ControllerSpecError(f"{spec!r}: {obj.__name__} is not a controller: it has no {' or '.join(missing)} "
                                  "method")
    return obj


def is_plugin(spec: str) -> bool:
    """Whether ``spec`` names a controller from outside :data:`CONTROLLERS`."""
    return spec not in CONTROLLERS


def make_controller(kind: str, **params) -> Controller:
    """Build the controller a spec names (see :func:`resolve_controller`) from its keyword parameters."""
    return resolve_controller(kind)(**params)


__all__ = [
    "CONTROLLERS",
    "CONTROL_MODES",
    "ENTRY_POINT_GROUP",
    "OSCA",
    "OSCV",
    "AvoidanceGains",
    "Controller",
    "ControllerSpecError",
    "FilteredPolicy",
    "OSCGains",
    "PolicyController",
    "RepulsiveRateControl",
    "is_plugin",
    "make_controller",
    "resolve_controller",
]
