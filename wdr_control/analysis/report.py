"""One-call analysis of a study's scenario (used by the CLI; no plotting here)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model import make_env
from .lag import FloatLag, float_lag
from .linearize import linearize
from .loops import PAPER_PID, PIDGains, critical_gain, loop_margins, pid_loop
from .lqi_design import LQIDesign, design_lqi
from .trim import Trim, trim


@dataclass
class Analysis:
    trim: Trim
    lin: object
    lag: FloatLag
    gains: PIDGains
    loops: dict            # name -> L
    margins: dict          # name -> LoopMargins
    critical: dict         # target -> (kp_lo, kp_hi)
    lqi: LQIDesign

    def as_dict(self) -> dict:
        def pair(v):
            return None if v is None else float(v)
        return {
            "trim": self.trim.as_dict(),
            "float_lag": self.lag.as_dict(),
            "pid_gains": {"kp": self.gains.kp, "ki": self.gains.ki, "kd": self.gains.kd,
                          "period_s": self.gains.period_s},
            "margins": {k: m.as_dict() for k, m in self.margins.items()},
            "closed_loop_poles": {k: [[float(p.real), float(p.imag)] for p in self.margins[k].closed_loop_poles]
                                  for k in ("pid_float", "pid_glider")},
            "stable_kp_range": {k: {"kp_min": pair(lo), "kp_max": pair(hi)} for k, (lo, hi) in self.critical.items()},
            "notes": ["linear analysis: rudder saturation and rate limit ignored",
                      "PID loops continuous-time with a 2nd-order Pade half-sample (T/2) delay for the sampling",
                      "LQI loop discrete (ZOH, T = period); its frequencies are in rad/s",
                      "LQI designed at the nominal trim (no current); margins at the study trim"],
        }


def scenario_env(study):
    """(P, env, heading_rad) from a study (waves, current, float set point)."""
    P = study.model
    env = make_env(P, study.waves, study.current)
    heading = 0.0
    if study.setpoint is not None and study.setpoint.target == "float":
        heading = study.setpoint.schedule[-1][1]
    return P, env, heading


def analyse(P, env, heading_rad: float = 0.0, gains: PIDGains = PAPER_PID, lqi_period_s: float = 0.5,
            lqi_weights=None, env_nominal=None) -> Analysis:
    """Trim at the float heading set point, linearise, float lag, PID loops on both
    headings, critical gains, LQI design (at the nominal, current-free trim) and margins."""
    T = trim(P, env, heading_rad)
    lin = linearize(T)
    lag = float_lag(lin)
    loops = {f"pid_{t}": pid_loop(lin, t, gains) for t in ("float", "glider")}
    margins = {k: loop_margins(L) for k, L in loops.items()}
    critical = {f"pid_{t}": critical_gain(lin, t, gains) for t in ("float", "glider")}
    env0 = env_nominal if env_nominal is not None else _no_current(env)
    from .lqi_design import LQIWeights
    D = design_lqi(trim(P, env0, 0.0), lqi_period_s, lqi_weights or LQIWeights())
    loops["lqi"] = D.loop(linearize(T))
    margins["lqi"] = loop_margins(loops["lqi"])
    return Analysis(T, lin, lag, gains, loops, margins, critical, D)


def _no_current(env):
    e = np.array(env, dtype=float)
    e[4] = 0.0
    return e
