"""Open-loop rudder schedule: piecewise-constant rudder steps ``rudder_deg = [[t_s, deg], ...]``."""

from __future__ import annotations

import math

from ..settings.toml_reader import TableReader
from .base import ControlContext, Controller, Measurement, Setpoint


class OpenLoop(Controller):
    """Applies a rudder schedule (degrees in the file, rad inside); no feedback."""

    target = None

    def __init__(self, name: str, settings: dict, context: ControlContext):
        super().__init__(name, settings, context)
        r = TableReader(settings, context.source)
        sched = r.pairs("rudder_deg", required=True, unit=("s", "deg"))
        lim = math.degrees(context.params.rudder_max)
        for _, d in sched:
            if abs(d) > lim + 1e-9:
                raise r.error("rudder_deg", f"rudder {d:g} deg exceeds the model's limit of +-{lim:g} deg")
        # sample at 0.1 s, or at the plant step when that does not divide 0.1 s
        dt = context.dt_s
        default = dt * max(1, round(0.1 / dt)) if abs(round(0.1 / dt) * dt - 0.1) < 1e-9 else dt
        self.period_s = r.number("period_s", default, positive=True, unit="s")
        r.raw("description")
        r.finish()
        self.schedule = [(t, math.radians(d)) for t, d in sched]

    def step(self, meas: Measurement, setpoint: Setpoint | None) -> float:
        value = 0.0
        for t0, d in self.schedule:
            if meas.t_s + 1e-9 >= t0:
                value = d
        return value
