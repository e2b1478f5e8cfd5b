"""The linear analysis of one study (``wdr-control bode`` / ``rlocus``): trim, linearisation,
float lag, the PID loops on both headings, their stable gain ranges and the LQI loop.

The PID and the LQI analysed are built from the same settings as the ones ``run``
simulates: the study's ``pid`` and ``lqi`` entries (or the one named), else the shipped
``controllers/pid_paper.toml`` and ``controllers/lqi.toml``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .controllers.lqi import LQI
from .controllers.pid import PID
from .errors import ConfigError
from .linear import (
    FloatLag,
    PIDGains,
    Trim,
    critical_gain,
    float_lag,
    linearize,
    loop_margins,
    pid_loop,
    study_env,
    study_heading,
    trim,
)
from .settings import ControllerSpec, Study, read_toml, shipped_file
from .simulation import make_controller


@dataclass
class Analysis:
    """Everything the analysis commands report (SI units, rad; JSON in degrees)."""

    trim: Trim
    lin: Any  #: control.StateSpace of the linearised WDR
    lag: FloatLag
    gains: PIDGains  #: the PID analysed
    loops: dict  #: name -> loop transfer function at the rudder
    margins: dict  #: name -> LoopMargins
    critical: dict  #: "pid_float"/"pid_glider" -> (kp_lo, kp_hi)
    lqi: Any  #: the LQI controller analysed
    pid: Any = None  #: the PID controller analysed (its name and ``context.source`` say which)

    def as_dict(self) -> dict:
        def pair(v):
            return None if v is None else float(v)

        return {
            "trim": self.trim.as_dict(),
            "float_lag": self.lag.as_dict(),
            "pid_gains": {
                "kp": self.gains.kp,
                "ki": self.gains.ki,
                "kd": self.gains.kd,
                "period_s": self.gains.period_s,
            },
            "margins": {k: m.as_dict() for k, m in self.margins.items()},
            "closed_loop_poles": {
                k: [[float(p.real), float(p.imag)] for p in self.margins[k].closed_loop_poles]
                for k in ("pid_float", "pid_glider")
            },
            "stable_kp_range": {k: {"kp_min": pair(lo), "kp_max": pair(hi)} for k, (lo, hi) in self.critical.items()},
            "closed_loop_pole_count": {k: len(m.closed_loop_poles) for k, m in self.margins.items()},
            "plant_states": int(self.lin.nstates),
            "trim_rudder_deg": math.degrees(self.trim.delta),
            "notes": [
                "linear analysis: rudder saturation and rate limit ignored",
                "PID loops continuous-time with a 2nd-order Pade half-sample (T/2) delay for the sampling",
                "LQI loop discrete (ZOH, T = period); its frequencies are in rad/s",
                "LQI designed at the nominal trim (no current); margins at the study trim",
            ],
        }


def _shipped_spec(kind: str, config: str) -> ControllerSpec:
    path = shipped_file("controllers", config)
    settings = read_toml(path)
    settings.pop("type", None)
    return ControllerSpec(name=config, type=kind, settings=settings, source=str(path))


def study_controller(study: Study, kind: str, name: str | None = None) -> Any:
    """The controller of type ``kind`` ("pid" | "lqi") of a study, built as ``run`` builds it.

    Parameters
    ----------
    study : Study
    kind : str
        Controller type.
    name : str, optional
        The ``[[controllers]]`` entry to use; default: the first entry of that type, else
        the shipped file (``pid_paper`` / ``lqi``).

    Raises
    ------
    ConfigError
        When ``name`` is not an entry of the study, or is of another type.
    """
    if name is not None:
        for spec in study.controllers:
            if spec.name == name:
                if spec.type != kind:
                    raise ConfigError(
                        study.path,
                        "controllers",
                        f"controller {name!r} is of type {spec.type!r}; this analysis needs a {kind!r} controller",
                    )
                return make_controller(spec, study)
        names = ", ".join(c.name for c in study.controllers) or "none"
        raise ConfigError(study.path, "controllers", f"no controller named {name!r} (the study has: {names})")
    spec = next((s for s in study.controllers if s.type == kind), None)
    if spec is None:
        spec = _shipped_spec(kind, "pid_paper" if kind == "pid" else "lqi")
    return make_controller(spec, study)


def analyse_study(study: Study, pid: str | None = None, lqi: str | None = None) -> Analysis:
    """Trim at the float heading set point, linearise, float lag, the PID on both headings
    (margins, stable kp range) and the LQI loop (margins at the study trim).

    Parameters
    ----------
    study : Study
    pid, lqi : str, optional
        Names of the study's controller entries to analyse (see :func:`study_controller`).

    Returns
    -------
    Analysis

    Raises
    ------
    TrimError
        When the study's scenario has no steady straight running.
    """
    T = trim(study.model, study_env(study), study_heading(study))
    lin = linearize(T)
    lag = float_lag(lin)
    pid_ctl: PID = study_controller(study, "pid", pid)
    lqi_ctl: LQI = study_controller(study, "lqi", lqi)
    loops = {f"pid_{t}": pid_loop(lin, t, pid_ctl.gains) for t in ("float", "glider")}
    critical = {f"pid_{t}": critical_gain(lin, t, pid_ctl.gains) for t in ("float", "glider")}
    loops["lqi"] = lqi_ctl.linear_loop(lin)
    margins = {k: loop_margins(L) for k, L in loops.items()}
    return Analysis(T, lin, lag, pid_ctl.gains, loops, margins, critical, lqi_ctl, pid_ctl)
