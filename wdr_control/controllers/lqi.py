"""LQI heading controller: the model-based linear baseline.

Designed from the linearisation of the wave-averaged model (:mod:`wdr_control.linear`)
at the straight-running trim in the study's *nominal* environment (waves, no current: the
controller does not know the current; its integral action on the float heading error
removes the offset the current causes).  Discrete LQR on the ZOH-sampled lateral model
augmented with the error integral, steady-state Kalman filter from psi_F, psi_G, r_F,
r_G; see :mod:`wdr_control.controllers.lqi_design`.  Rudder command clipped to the model's
limit; the estimator is fed the rudder the actuator will deliver (angle and rate limits).
SI units, radians.

Two-degree-of-freedom structure (docs/analysis.md, "Anti-windup and reference prefilter"):
the set point reaches the loop through a :class:`~.reference_filter.ReferenceFilter`
(critically damped, ``reference_bandwidth_rad_s``, turn rate <= ``reference_rate_max_deg_s``):
the state is regulated to the filtered heading and its turn rate (both bodies), and the
integral takes the error to the filtered heading in full inside ``integrator_band_deg``,
clipped to the band beyond it (``integrator_beyond_band``: "clip"; "hold" freezes it), and not
while the rudder saturates outward (:class:`~.antiwindup.ConditionalIntegrator`).  With a
study preview the preview feed-forward shapes the turn and the prefilter is off.

The controlled heading is the study's set-point target (``[setpoint] target``, "float" or
"glider"; the setting ``target`` overrides it): the error, its integral and the
``q_heading`` weight are on that body's heading.

Settings (``controllers/lqi.toml``): period_s, target, q_heading, q_difference, q_rate,
q_integral, r_rudder, meas_heading_std_deg, meas_rate_std_deg_s, process_std_deg,
integrator_band_deg (30), integrator_beyond_band ("clip"), reference_bandwidth_rad_s (0.1;
0 = off), reference_rate_max_deg_s (2).

Preview: with the study's ``[setpoint] preview_s`` > 0 the LQI adds the LQ-optimal
feed-forward of the set-point changes it can see within that time (``Setpoint.known``;
:meth:`~wdr_control.controllers.lqi_design.LQIDesign.preview_gains`), as the NMPC plans with
them; without preview (the default) nothing changes.

A bad compass, gyro or rudder-feedback sample
(:class:`~wdr_control.controllers.sensor_gate.SensorGate`) is a counted sensor fault and the
filter does not learn from it: its innovation is taken as zero (the filter's correction comes
from the valid channels; none valid: the estimate is the prediction), the integral is held
while the controlled heading's sample is bad, and the rudder's last valid feedback is used.

The LQI is also the NMPC's safe controller (:meth:`LQI.follow` keeps it ready to take
over without a bump while another controller's command is applied).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError
from ..linear.loops import loop_margins
from ..settings.toml_reader import TableReader
from .antiwindup import ConditionalIntegrator
from .base import ControlContext, Controller, Measurement, Setpoint, wrap_pi
from .lqi_design import LQIWeights, nominal_design
from .reference_filter import ReferenceFilter
from .sensor_gate import SensorGate

#: shipped defaults of the anti-windup band and the reference prefilter (docs/analysis.md)
INTEGRATOR_BAND_DEG = 30.0
REFERENCE_BANDWIDTH_RAD_S = 0.1
REFERENCE_RATE_MAX_DEG_S = 2.0
WAVE_YAW_STD_DEG = 1.0
WAVE_FILTER_DAMPING = 0.2


def _wave_filter_settings(r: TableReader) -> dict[str, float]:
    """``wave_filter`` (bool), ``wave_yaw_std_deg`` (deg, > 0), ``wave_filter_damping`` (zeta):
    the filter's wave yaw model (:mod:`~wdr_control.estimation.wave_model`); off: std 0."""
    on = r.boolean("wave_filter", False)
    std_deg = r.number("wave_yaw_std_deg", WAVE_YAW_STD_DEG, min=1e-3, max=45.0, unit="deg")
    damping = r.number("wave_filter_damping", WAVE_FILTER_DAMPING, min=0.01, max=2.0)
    return {"wave_yaw_std_rad": math.radians(std_deg) if on else 0.0, "wave_damping": damping}


class LQI(Controller):
    target = "float"

    def __init__(self, name: str, settings: dict, context: ControlContext):
        super().__init__(name, settings, context)
        r = TableReader(settings, context.source)
        self.period_s = r.number("period_s", 0.5, min=1e-3, max=10.0, unit="s")
        default_target = context.setpoint.target if context.setpoint else "float"
        self.target = r.string("target", default_target, choices=("float", "glider"))
        # weights within 12 decades of each other, standard deviations of a physical size: the
        # Riccati equations of the design stay solvable in double precision
        w = LQIWeights(
            q_heading=r.number("q_heading", 1.0, min=0.0, max=1e6, unit="1/rad^2"),
            q_difference=r.number("q_difference", 0.0, min=0.0, max=1e6, unit="1/rad^2"),
            q_rate=r.number("q_rate", 1.0, min=0.0, max=1e6, unit="s^2/rad^2"),
            q_integral=r.number("q_integral", 0.01, min=1e-6, max=1e6, unit="1/(rad s)^2"),
            r_rudder=r.number("r_rudder", 1.0, min=1e-6, max=1e6, unit="1/rad^2"),
            meas_heading_std_rad=math.radians(r.number("meas_heading_std_deg", 0.5, min=1e-4, max=90.0, unit="deg")),
            meas_rate_std_rads=math.radians(r.number("meas_rate_std_deg_s", 0.3, min=1e-4, max=90.0, unit="deg/s")),
            process_std=math.radians(r.number("process_std_deg", 0.5, min=1e-4, max=90.0, unit="deg")),
            **_wave_filter_settings(r),
        )
        self.antiwindup = ConditionalIntegrator.from_settings(r, INTEGRATOR_BAND_DEG)
        self.reference = ReferenceFilter.from_settings(
            r, self.period_s, REFERENCE_BANDWIDTH_RAD_S, REFERENCE_RATE_MAX_DEG_S
        )
        r.raw("description")
        r.finish()
        P = context.params
        controlled = "psi_F" if self.target == "float" else "psi_G"
        try:
            self.design = nominal_design(P, context.env_nominal, self.period_s, w, controlled)
        except (np.linalg.LinAlgError, ValueError, ArithmeticError) as exc:
            raise ConfigError(
                context.source, None, f"the LQI design has no solution for these weights and period ({exc})"
            ) from None
        self.limit = P.rudder_max
        self.rate_step = P.rudder_rate_max * self.period_s
        self.iF = self.design.states.index("psi_F")
        self.iG = self.design.states.index("psi_G")
        self.irF = self.design.states.index("r_F")
        self.irG = self.design.states.index("r_G")
        sp = context.setpoint
        #: how far ahead this controller uses the schedule (s): the study's preview
        self.preview_s = float(sp.preview_s) if sp is not None else 0.0
        steps = int(round(self.preview_s / self.period_s))
        #: feed-forward gains of the set-point changes 1 .. n periods ahead (rad/rad), up to the
        #: preview and no further than they matter (1e-4 of the largest: a long preview costs
        #: no more per sample than the closed loop's memory)
        gains = self.design.preview_gains(steps) if steps > 0 else np.zeros(0)
        big = np.nonzero(np.abs(gains) > 1e-4 * np.max(np.abs(gains), initial=0.0))[0]
        gains = gains[: big[-1] + 1] if len(big) else np.zeros(0)
        self.feedforward_gains = gains
        if len(gains):  # the schedule is seen ahead: the preview feed-forward shapes the turn instead
            self.reference = ReferenceFilter(0.0, self.reference.rate_max, self.period_s)
        #: the filter's measurements (in the order of ``design.C``) and the rudder feedback
        self._channels = ("psi_float", "psi_glider", "r_float", "r_glider")
        self._controlled = "psi_float" if self.target == "float" else "psi_glider"
        self.sensor_gate = SensorGate.for_context(context, (*self._channels, "rudder"))
        self.reset()

    def reset(self) -> None:
        self.x_pred = None
        self.z = 0.0
        self._x_hat = None
        self._u_free = 0.0
        self._rudder = 0.0  # rad, the rudder feedback of the last sample (its last valid value)
        self._ref = (0.0, 0.0)  # rad, rad/s: the state reference of the last sample
        self.reference.reset()
        self.sensor_gate.reset()

    def _heading(self, meas: Measurement) -> float:
        return meas.psi_float if self.target == "float" else meas.psi_glider

    def _unintegrated(self, x_hat: np.ndarray, ref: float, rate: float = 0.0) -> float:
        """The state-feedback part of the command (rad): everything but the integral term,
        on the state relative to the reference heading ``ref`` (rad, both bodies) turning at
        ``rate`` (rad/s, both bodies)."""
        d = self.design
        dx = x_hat.copy()
        dx[self.iF] -= ref
        dx[self.iG] -= ref
        dx[self.irF] -= rate
        dx[self.irG] -= rate
        n = d.n_lateral  # the gains are zero on any wave oscillators after the lateral states
        return float(-(d.Kx[:, :n] @ dx[:n])[0]) + d.trim.delta

    def feedback(self, x_named: dict[str, float], ref: float) -> float:
        """The LQI's law on a state given by name (rad, m/s; the design's lateral states),
        with the present integral: the NMPC's safe law for its cold-start roll-out."""
        x = np.array([x_named[n] for n in self.design.states])
        u = self._unintegrated(x, ref) - self.design.Kz * self.z
        return max(-self.limit, min(self.limit, u))

    def follow(self, meas: Measurement, applied: float) -> None:
        """After :meth:`step`, when ``applied`` (rad) was sent instead of this controller's
        command: predict with it and set the integral so that the law gives ``applied`` now
        (bumpless take-over).  The rudder feedback is the one :meth:`step` checked."""
        if self._x_hat is None:
            return
        if self.reference.active:  # the reference restarts from the vehicle's present turn
            psi = self._x_hat[self.iF if self.target == "float" else self.iG]
            rate = self._x_hat[self.irF if self.target == "float" else self.irG]
            self.reference.reset(psi, rate)
            self._u_free += self._unintegrated(self._x_hat, psi, rate) - self._unintegrated(self._x_hat, *self._ref)
            self._ref = (psi, rate)
        if abs(self.design.Kz) > 1e-12:
            self.z = (self._u_free - applied) / self.design.Kz
        self._predict(self._x_hat, self._rudder, applied)

    def margins(self):
        """Loop margins at the rudder of the design (:class:`~wdr_control.linear.LoopMargins`)."""
        return loop_margins(self.design.loop())

    def linear_loop(self, plant):
        """Discrete loop at the rudder on ``plant`` (ZOH-sampled) with this design."""
        return self.design.loop(plant)

    def step(self, meas: Measurement, setpoint: Setpoint | None) -> float:
        d = self.design
        checked = self.sensor_gate.check(meas)
        meas = checked.meas
        y = np.array([meas.psi_float, meas.psi_glider, meas.r_float, meas.r_glider])
        if self.x_pred is None:
            self.x_pred = np.zeros(d.Ad.shape[0])
            self.x_pred[self.iF], self.x_pred[self.iG] = y[0], y[1]
        bad = [i for i, c in enumerate(self._channels) if c in checked.invalid]
        if bad:  # a bad channel's innovation is zero: no correction from it
            y[bad] = (d.C @ self.x_pred)[bad]
        x_hat = self.x_pred + d.M @ (y - d.C @ self.x_pred)
        held = self._controlled in checked.invalid
        # the integral takes the measured heading: it averages the wave yaw out by itself and
        # stays offset-free; a wave filter acts on the state feedback (x_hat)
        psi = x_hat[self.iF if self.target == "float" else self.iG] if held else self._heading(meas)
        target = psi + wrap_pi(setpoint.at(meas.t_s) - psi)
        if self.reference.heading is None:  # the first sample: the reference starts at the vehicle
            self.reference.reset(psi, float(x_hat[self.irF if self.target == "float" else self.irG]))
        ref_f, rate_f = self.reference.step(target)
        ref = psi + wrap_pi(ref_f - psi)  # the filtered heading in the measurement's frame
        self._ref = (ref, rate_f)
        self._u_free = self._unintegrated(x_hat, ref, rate_f) + self._feedforward(setpoint, meas.t_s, target)
        u = self._u_free - d.Kz * self.z
        cmd = max(-self.limit, min(self.limit, u))
        if not held:  # held: no valid heading, nothing to integrate
            self.z = self.antiwindup.update(self.z, psi - ref, u, cmd, -d.Kz, self.period_s)
        self._x_hat = x_hat
        self._rudder = meas.rudder
        self._predict(x_hat, meas.rudder, cmd)
        return cmd

    def _feedforward(self, setpoint: Setpoint, t_s: float, ref: float) -> float:
        """The preview feed-forward (rad): the gains times the set-point changes ahead, the set
        points unwrapped from ``ref`` (0 without preview)."""
        n = len(self.feedforward_gains)
        if n == 0:
            return 0.0
        ahead = setpoint.known(t_s, t_s + self.period_s * np.arange(1, n + 1))
        r = ref + np.unwrap(np.concatenate([[0.0], wrap_pi(np.asarray(ahead, float) - ref)]))
        return float(self.feedforward_gains @ np.diff(r))

    def _predict(self, x_hat: np.ndarray, delta0: float, cmd: float) -> None:
        """Filter prediction with the rudder the actuator delivers over the next period
        (the average of its rate-limited ramp from ``delta0`` toward ``cmd``)."""
        d = self.design
        move = cmd - delta0
        if abs(move) <= self.rate_step:
            t_star = abs(move) / max(self.rate_step / self.period_s, 1e-12)
            applied = cmd - move * t_star / (2 * self.period_s)
        else:
            applied = delta0 + math.copysign(self.rate_step / 2, move)
        self.x_pred = d.Ad @ x_hat + d.Bd[:, 0] * (applied - d.trim.delta)

    def log(self) -> dict[str, float]:
        return {"lqi_integral": self.z}
