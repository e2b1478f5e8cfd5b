"""The paper's PID heading controller (Sec. 4.3: kp = 3, ki = 0.0001, kd = 0.5).

The paper does not state units or structure (docs/model.md, "Choices").  Chosen here:
heading error e in degrees, wrapped to +-180 deg, rudder command in degrees,

    delta_deg = kp * e + ki * integral(e dt) - kd * r_deg_s

with the derivative taken on the measured yaw rate of the controlled body ("measurement",
no derivative kick at set-point steps; ``derivative = "error"`` differentiates the error
instead), the integral frozen while the command saturates (anti-windup), sampled every
``period_s`` (default 0.5 s).  Since the law is linear, the same numbers hold in rad/rad.

A bad compass or gyro sample (:class:`~wdr_control.controllers.sensor_gate.SensorGate`) is a
counted sensor fault and nothing is learnt from it: with a bad compass sample the heading is
the last one used advanced by the gyro over the period (dead reckoning; the last one used when
the gyro is bad too) and the integral is held; with a bad gyro sample (``derivative =
"measurement"``) or a bad compass sample (``"error"``) the derivative term is held.
"""

from __future__ import annotations

import math

from ..linear.loops import PIDGains, pid_loop
from ..settings.toml_reader import TableReader
from .base import ControlContext, Controller, Measurement, Setpoint, wrap_pi
from .sensor_gate import SensorGate


class PID(Controller):
    """PID on the float or the glider heading.

    Settings (the paper's values are in ``controllers/pid_paper.toml``): ``kp`` (deg rudder
    per deg error), ``ki`` (deg per deg s), ``kd`` (deg per deg/s), all required;
    ``period_s`` (s, default 0.5), ``target`` ("float" | "glider", default: the study's),
    ``derivative`` ("measurement" | "error").
    """

    def __init__(self, name: str, settings: dict, context: ControlContext):
        super().__init__(name, settings, context)
        r = TableReader(settings, context.source)
        self.kp = r.number("kp", required=True, nonnegative=True, unit="deg rudder per deg error")
        self.ki = r.number("ki", required=True, nonnegative=True, unit="deg rudder per deg s")
        self.kd = r.number("kd", required=True, nonnegative=True, unit="deg rudder per deg/s")
        self.period_s = r.number("period_s", 0.5, positive=True, max=10.0, unit="s")
        default_target = context.setpoint.target if context.setpoint else "float"
        self.target = r.string("target", default_target, choices=("float", "glider"))
        self.derivative = r.string("derivative", "measurement", choices=("measurement", "error"))
        r.raw("description")
        r.finish()
        self.limit_deg = math.degrees(context.params.rudder_max)
        #: the gains in SI for the linear analysis (the law is linear: same numbers in rad/rad)
        self.gains = PIDGains(self.kp, self.ki, self.kd, self.period_s)
        body = "float" if self.target == "float" else "glider"
        self._psi_channel, self._rate_channel = f"psi_{body}", f"r_{body}"
        self.sensor_gate = SensorGate.for_context(context, (self._psi_channel, self._rate_channel))
        self.reset()

    def linear_loop(self, plant):
        """Continuous loop at the rudder with a half-sample delay (:func:`pid_loop`)."""
        return pid_loop(plant, self.target, self.gains)

    def reset(self) -> None:
        self.integral = 0.0
        self.prev_error = None
        self.prev_d = 0.0
        self._psi = None  # rad, the heading used at the previous sample
        self.sensor_gate.reset()

    def step(self, meas: Measurement, setpoint: Setpoint | None) -> float:
        checked = self.sensor_gate.check(meas)
        meas = checked.meas
        psi_ok = self._psi_channel not in checked.invalid
        rate_ok = self._rate_channel not in checked.invalid
        rate = meas.r_float if self.target == "float" else meas.r_glider
        if psi_ok:
            psi = meas.psi_float if self.target == "float" else meas.psi_glider
        elif rate_ok and self._psi is not None:  # a bad compass sample: dead reckoning on the gyro
            psi = self._psi + rate * self.period_s
        else:  # nothing better: the last heading used (the gate's last valid sample at the start)
            psi = self._psi if self._psi is not None else getattr(meas, self._psi_channel)
        self._psi = psi
        e = math.degrees(wrap_pi(setpoint.at(meas.t_s) - psi))
        if self.derivative == "measurement":
            d = -math.degrees(rate) if rate_ok else self.prev_d
        elif not psi_ok or self.prev_error is None:  # no valid difference: held (0 at the start)
            d = self.prev_d
        else:
            d = math.degrees(wrap_pi(math.radians(e - self.prev_error))) / self.period_s
        self.prev_d = d
        self.prev_error = e if psi_ok else None
        u = self.kp * e + self.ki * self.integral + self.kd * d
        if psi_ok and (abs(u) < self.limit_deg or (u > 0) != (e > 0)):
            self.integral += e * self.period_s  # conditional integration (anti-windup)
        return math.radians(max(-self.limit_deg, min(self.limit_deg, u)))
