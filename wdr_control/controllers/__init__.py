"""Heading controllers behind one interface (:class:`Controller`).

``from wdr_control.controllers import PID, NMPC, LQI`` works in a script; classes load lazily
so that importing the package does not build CasADi solvers.  A study selects a controller
by ``type`` (see :data:`CONTROLLER_TYPES`) or ``type = "python"`` with ``class = "module:Class"``.
"""
from __future__ import annotations

import importlib

from .base import ControlContext, Controller, Measurement, Setpoint, wrap_pi

#: study ``type`` -> "module:Class"
CONTROLLER_TYPES = {
    "pid": "wdr_control.controllers.pid:PID",
    "open-loop": "wdr_control.controllers.openloop:OpenLoop",
    "lqi": "wdr_control.controllers.lqi:LQI",
    "nmpc": "wdr_control.controllers.nmpc:NMPC",
}
_LAZY = {"PID": "pid", "OpenLoop": "open-loop", "LQI": "lqi", "NMPC": "nmpc"}


def load_class(spec: str):
    """Import ``"module:Class"``."""
    mod, _, cls = spec.partition(":")
    return getattr(importlib.import_module(mod), cls)


def __getattr__(name):
    if name in _LAZY:
        return load_class(CONTROLLER_TYPES[_LAZY[name]])
    raise AttributeError(name)


__all__ = ["Controller", "ControlContext", "Measurement", "Setpoint", "wrap_pi", "CONTROLLER_TYPES",
           "load_class", "PID", "OpenLoop", "LQI", "NMPC"]
