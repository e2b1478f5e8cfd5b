"""Heading controllers behind one interface (:class:`Controller`).

``from wdr_control.controllers import PID, NMPC, LQI`` works in a script; the classes load
lazily so that importing the package does not build CasADi solvers.  A study selects a
controller by ``type`` (see :data:`CONTROLLER_TYPES`) or by ``type = "python"`` with
``class = "module:Class"``.
"""

from __future__ import annotations

from .base import ControlContext, Controller, Measurement, Setpoint, wrap_pi
from .registry import CONTROLLER_TYPES, load_class

_LAZY = {"PID": "pid", "OpenLoop": "open-loop", "LQI": "lqi", "NMPC": "nmpc"}


def __getattr__(name: str):
    if name in _LAZY:
        return load_class(CONTROLLER_TYPES[_LAZY[name]])
    raise AttributeError(name)


__all__ = [
    "Controller",
    "ControlContext",
    "Measurement",
    "Setpoint",
    "wrap_pi",
    "CONTROLLER_TYPES",
    "load_class",
    "PID",
    "OpenLoop",
    "LQI",
    "NMPC",
]
