"""Cascade PID: a PI on the float heading sets the glider heading, a PD on the glider
heading steers the rudder.

The float follows the glider through the umbilical seconds late (the float lag, about 4.7 s
at low frequency in the paper case, docs/analysis.md): a loop closed from the rudder directly
on the float heading has that lag inside it and the paper's gains make it unstable.  The
glider's heading answers the rudder at once, so a fast inner loop on it is easy; the slow
outer loop then only has to move the glider's set point, with a bandwidth well below the
inner loop's and the float lag's phase limit:

    psi_G_set = psi_set + kp_o e_F + ki_o z,   e_F = psi_set - psi_F (wrapped),
    z' = e_F (anti-windup: :class:`~wdr_control.controllers.antiwindup.ConditionalIntegrator`),
    |psi_G_set - psi_set| <= glider_offset_max  (angle limit of the inner set point),
    |d psi_G_set / dt| <= glider_setpoint_rate_max  (its turn-rate limit),
    delta = kp_i wrap(psi_G_set - psi_G) - kd_i r_G,  |delta| <= rudder limit.

The set point feeds the glider set point directly (the glider is steered to it at once, the
PI corrects the float's remaining error and the current's offset ``psi_G - psi_F``).  The
rudder's rate limit is the actuator's; the integral stops while the inner set point or the
rudder saturates in the direction the integral pushes.  The gains are in degrees per degree
(the law is linear: the same numbers in rad/rad), the rates in deg/s.

Information used: the measured float and glider headings and the glider's yaw rate (as the
paper's PID); no model, no preview, no true state.

A bad compass or gyro sample (:class:`~wdr_control.controllers.sensor_gate.SensorGate`) is a
counted sensor fault: the gate's last valid sample is used and the integral is held while the
float heading's sample is bad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control

from ..linear.linearize import yaw_subsystem
from ..linear.loops import delay_approx
from ..settings.toml_reader import TableReader
from .antiwindup import ConditionalIntegrator
from .base import ControlContext, Controller, Measurement, Setpoint, wrap_pi
from .sensor_gate import SensorGate

#: default anti-windup band of the outer integral (deg): above the float-glider heading
#: difference a 0.3 m/s current needs, so the integral always takes a current's offset
INTEGRATOR_BAND_DEG = 30.0


@dataclass(frozen=True)
class CascadeGains:
    """SI gains (rad/rad, 1/s, s): outer PI ``kp_o``, ``ki_o``; inner PD ``kp_i``, ``kd_i``."""

    kp_o: float
    ki_o: float
    kp_i: float
    kd_i: float
    period_s: float


def cascade_loops(lin: control.StateSpace, g: CascadeGains) -> dict[str, control.StateSpace]:
    """Loop transfer functions of the cascade on the linear model ``lin`` (rudder -> outputs,
    :func:`~wdr_control.linear.lateral_model`), each with the half-sample delay of the
    zero-order hold (saturations ignored; negative-feedback convention):

    - ``inner``: broken at the rudder, the PD on the glider heading;
    - ``outer``: broken at the glider set point, the PI on the float heading around the
      closed inner loop.
    """
    labels = list(lin.output_labels)
    rows = [labels.index(o) for o in ("psi_glider", "r_glider", "psi_float")]
    G = control.series(delay_approx(g.period_s), yaw_subsystem(lin[rows, 0]))  # rudder -> 3 outputs
    K_in = control.ss([], [], [], [[g.kp_i, g.kd_i, 0.0]])
    inner = control.series(G, K_in)
    closed = control.feedback(G, K_in, sign=-1)  # rudder disturbance -> outputs, inner loop closed
    to_float = control.series(control.ss([], [], [], [[g.kp_i]]), closed[2, 0])  # psi_G_set -> psi_F
    pi = control.ss([[0.0]], [[1.0]], [[g.ki_o]], [[g.kp_o]])
    outer = control.series(to_float, pi)
    return {
        "inner": control.ss(inner.A, inner.B, inner.C, inner.D, name="L_cascade_inner"),
        "outer": control.ss(outer.A, outer.B, outer.C, outer.D, name="L_cascade_outer"),
    }


class CascadePID(Controller):
    """Cascade PID on the float heading (module docstring).

    Settings (``controllers/cascade_pid.toml``): ``outer_kp`` (deg glider set point per deg
    float error), ``outer_ki`` (deg per deg s), ``inner_kp`` (deg rudder per deg glider
    error), ``inner_kd`` (deg rudder per deg/s glider yaw rate), all required;
    ``glider_offset_max_deg`` (deg, default 45), ``glider_setpoint_rate_max_deg_s`` (deg/s,
    default 2), ``integrator_band_deg`` (deg, default 30;
    180 = no band), ``integrator_beyond_band`` ("clip" or "hold", default "clip"),
    ``period_s`` (s, default 0.5).
    """

    target = "float"

    def __init__(self, name: str, settings: dict, context: ControlContext):
        super().__init__(name, settings, context)
        r = TableReader(settings, context.source)
        kp_o = r.number("outer_kp", required=True, min=0.0, max=100.0, unit="deg glider set point per deg")
        ki_o = r.number("outer_ki", required=True, min=0.0, max=100.0, unit="deg per deg s")
        kp_i = r.number("inner_kp", required=True, min=0.0, max=100.0, unit="deg rudder per deg")
        kd_i = r.number("inner_kd", required=True, min=0.0, max=100.0, unit="deg rudder per deg/s")
        self.period_s = r.number("period_s", 0.5, min=1e-3, max=10.0, unit="s")
        self.offset_max = math.radians(r.number("glider_offset_max_deg", 45.0, min=1.0, max=180.0, unit="deg"))
        rate = r.number("glider_setpoint_rate_max_deg_s", 2.0, min=1e-3, max=90.0, unit="deg/s")
        self.setpoint_step = math.radians(rate) * self.period_s  # rad per sample
        self.antiwindup = ConditionalIntegrator.from_settings(r, INTEGRATOR_BAND_DEG)
        self.target = r.string("target", "float", choices=("float",))
        sp = context.setpoint
        #: the body the study's set point targets (the cascade controls the float whatever it is)
        self.study_target = sp.target if sp is not None else "float"
        r.raw("description")
        r.finish()
        self.gains = CascadeGains(kp_o, ki_o, kp_i, kd_i, self.period_s)
        self.limit = context.params.rudder_max
        self.sensor_gate = SensorGate.for_context(context, ("psi_float", "psi_glider", "r_glider"))
        self.reset()

    def reset(self) -> None:
        self.z = 0.0  # rad s, the integral of the float heading error
        self.glider_setpoint = None  # rad, the inner loop's set point of the last sample
        self.sensor_gate.reset()

    def linear_loop(self, plant):
        """The inner loop at the rudder (:func:`cascade_loops` has both)."""
        return cascade_loops(plant, self.gains)["inner"]

    def step(self, meas: Measurement, setpoint: Setpoint | None) -> float:
        g = self.gains
        checked = self.sensor_gate.check(meas)
        meas = checked.meas
        sp = setpoint.at(meas.t_s)
        e_F = wrap_pi(sp - meas.psi_float)
        v = g.kp_o * e_F + g.ki_o * self.z  # the glider set point's offset from the set point
        wanted = sp + max(-self.offset_max, min(self.offset_max, v))
        last = meas.psi_glider if self.glider_setpoint is None else self.glider_setpoint
        move = wrap_pi(wanted - last)
        self.glider_setpoint = last + max(-self.setpoint_step, min(self.setpoint_step, move))
        if "psi_float" not in checked.invalid:  # the angle and rate limits are the PI's saturation
            v_sat = wrap_pi(self.glider_setpoint - sp)  # the offset the limits let through
            self.z = self.antiwindup.update(self.z, e_F, v, v_sat, g.ki_o, self.period_s)
        u = g.kp_i * wrap_pi(self.glider_setpoint - meas.psi_glider) - g.kd_i * meas.r_glider
        return max(-self.limit, min(self.limit, u))

    def messages(self) -> list[str]:
        """A set point on the glider's heading: said, since the cascade steers the float's."""
        if self.study_target == self.target:
            return []
        return [
            f"{self.name}: the study's set point targets the {self.study_target} heading; the cascade PID "
            f"controls the {self.target} heading (its outer loop) and is judged on it"
        ]

    def log(self) -> dict[str, float]:
        gsp = 0.0 if self.glider_setpoint is None else self.glider_setpoint
        return {"cascade_glider_setpoint_deg": math.degrees(wrap_pi(gsp))}
