"""Controller types a study can name (``type = "..."``) and the loading of a user's class."""

from __future__ import annotations

import importlib

#: study ``type`` -> "module:Class"
CONTROLLER_TYPES = {
    "pid": "wdr_control.controllers.pid:PID",
    "open-loop": "wdr_control.controllers.openloop:OpenLoop",
    "lqi": "wdr_control.controllers.lqi:LQI",
    "cascade_pid": "wdr_control.controllers.cascade_pid:CascadePID",
    "nmpc": "wdr_control.controllers.nmpc:NMPC",
}


def load_class(spec: str) -> type:
    """Import ``"module:Class"`` and return the class."""
    mod, _, cls = spec.partition(":")
    if not mod or not cls:
        raise ValueError(f"expected 'module:Class', got {spec!r}")
    return getattr(importlib.import_module(mod), cls)


def stats_fields() -> tuple:
    """The run statistics of every registered controller type (:meth:`Controller.stats_fields`),
    each once, in the order the types and their records give them."""
    out, seen = [], set()
    for spec in CONTROLLER_TYPES.values():
        for f in load_class(spec).stats_fields():
            if f.name not in seen:
                seen.add(f.name)
                out.append(f)
    return tuple(out)
